"""The stress suite (issue 6): ``sph2p stress [--quick|--full] [-o DIR]``.

One row per scenario: stable, or the time and cause of the failure (step, time, particle, phase and
quantity of the :class:`~sph2p.errors.SolverError`), plus what measures the quality of a stable run.
Every scenario is a bundled case with overrides (:meth:`Case.set`):

=================  =========================================================================
group              scenarios
=================  =========================================================================
still_water        the still two-phase tank for 20 s (spurious speed per phase, drift of the
                   top water layer, mixing, hydrostatic pressure error over time)
dam_break_wall     the dam break against the wall to T = t sqrt(g H) = 10 (H = 1 m)
cfl                still tank, cfl 0.05 .. 0.5
density_ratio      still tank, rho0_air = 1000, 100, 10, 1 (ratio 1 .. 1000)
sigma              still tank, sigma = 0, 0.072, 0.72 N/m (0 .. 10x water's)
dx                 still tank, dx down to 0.005 m (--full)
c0_factor          still tank, c0_factor = 5, 10, 20
c0_air_factor      still tank, c0_air_factor = 2, 3, 4, 5, 8, 14.1
interface_model    still tank, none / grenier / surface_tension / both
=================  =========================================================================

Measures of a still tank (water below H_w, air above; H_w from the initial state):

- spurious speed: the largest particle speed of each phase (m/s), over the run and at its end;
- drift: change of the mean height of the initial top water row (m);
- mixing: fraction of fluid particles on the wrong side, water above H_w + 2 dx or air below
  H_w - 2 dx (largest over the run);
- pressure error: mean over water of |p - p_exact| / (rho_w g H_w) against the two-layer
  hydrostatic solution (:func:`sph2p.analytic.hydrostatic_pressure`), over time; and the
  pressure offset, the signed mean of (p - p_exact) / (rho_w g H_w) (a uniform drift of the
  tank's pressure level, e.g. from a creeping density, shows there).

A stable still tank is flagged ``mixed`` when more than :data:`MIXING_LIMIT` of its particles are
on the wrong side, ``noisy water`` / ``noisy air`` when the spurious speed of that phase in the
second half of the run exceeds :data:`SPEED_LIMIT` sqrt(g H_w). The
levels: ``--quick`` (coarse dx, short runs: a few minutes on 2 cores), the default, and
``--full`` (the real durations: hours). Scenarios run in ``--jobs`` processes, one thread each;
identical cases (e.g. the default of each sweep) run once.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bench import (
    Timeout,
    _outdir,
    _pyplot,
    advance_to,
    hydrostatic_deviation,
    run_pool,
    still_water_geometry,
    write_table,
)
from .case import Case
from .errors import CaseError, SolverError, Sph2pError

__all__ = [
    "LEVELS",
    "MIXING_LIMIT",
    "SPEED_LIMIT",
    "Scenario",
    "register",
    "run_scenario",
    "scenarios",
    "stable_region",
]

MIXING_LIMIT = 0.01
"""Fraction of fluid particles on the wrong side above which a stable run is flagged 'mixed'."""

SPEED_LIMIT = 0.1
"""Spurious speed, in units of sqrt(g H_w), above which a stable still tank is flagged 'noisy'."""

GROUPS = (
    "still_water",
    "dam_break_wall",
    "cfl",
    "density_ratio",
    "sigma",
    "dx",
    "c0_factor",
    "c0_air_factor",
    "interface_model",
)

LEVELS: dict[str, dict[str, Any]] = {
    "quick": {
        "dx": 0.05,  # still tank: 400 fluid particles
        "t_sweep": 1.0,
        "t_still": 5.0,
        "dam_dx": 0.1,
        "dx_list": (0.05, 0.04),
        "sample": 0.05,
        "max_wall": 600.0,
    },
    "default": {
        "dx": 0.04,
        "t_sweep": 2.0,
        "t_still": 20.0,
        "dam_dx": 0.05,
        "dx_list": (0.05, 0.04, 0.03, 0.02),
        "sample": 0.1,
        "max_wall": 3600.0,
    },
    "full": {
        "dx": 0.02,
        "t_sweep": 2.0,
        "t_still": 20.0,
        "dam_dx": 0.02,
        "dx_list": (0.04, 0.02, 0.01, 0.005),
        "sample": 0.1,
        "max_wall": 0.0,  # no limit
    },
}
"""Settings of each level: base dx of the still tank, durations (s), dam-break dx, the dx sweep,
sampling interval (s) of the time series and the wall-clock budget per scenario (s, 0 = none)."""

T_DAM = 10.0
"""Dimensionless end time T = t sqrt(g H) of the dam break against the wall."""


@dataclass
class Scenario:
    """One stress scenario: the parameter group it belongs to, its value, the case to run (a
    bundled case with overrides), what to measure (``kind``: 'still' or 'dam') and the interval
    (s) at which the measures are sampled."""

    group: str
    value: str
    case: Case
    kind: str = "still"
    sample: float = 0.1
    max_wall: float = 0.0
    also: list[tuple[str, str]] = field(default_factory=list)
    """Other (group, value) pairs whose case is identical (run once, reported in each)."""
    orders: list[int] = field(default_factory=list)
    """Position of (group, value) and of each ``also`` pair in the suite (table order)."""

    @property
    def name(self) -> str:
        return f"{self.group}={self.value}"


def scenarios(level: str = "quick", groups: list[str] | None = None) -> list[Scenario]:
    """The scenarios of a level (``quick``, ``default``, ``full``), identical cases merged."""
    if level not in LEVELS:
        raise CaseError(f"stress level {level!r}: expected one of {', '.join(LEVELS)}")
    cfg = LEVELS[level]
    want = set(groups) if groups else set(GROUPS)
    unknown = want - set(GROUPS)
    if unknown:
        raise CaseError(
            f"--only {','.join(sorted(unknown))}: unknown group; expected some of "
            + ", ".join(GROUPS)
        )
    out: list[Scenario] = []

    def still(group: str, value: str, t_end: float | None = None, **over: Any) -> None:
        if group not in want:
            return
        params = {"dx": cfg["dx"], "t_end": t_end or cfg["t_sweep"], **over}
        case = Case.load("still_water").set(**params)
        out.append(Scenario(group, value, case, "still", cfg["sample"], cfg["max_wall"]))

    still("still_water", f"t_end {cfg['t_still']:g} s", t_end=cfg["t_still"])
    if "dam_break_wall" in want:
        t_end = T_DAM / math.sqrt(9.81 * 1.0)  # H = 1 m water column
        case = Case.load("dam_break_wall").set(dx=cfg["dam_dx"], t_end=round(t_end, 4))
        out.append(Scenario("dam_break_wall", f"T = {T_DAM:g}", case, "dam", 0.05, cfg["max_wall"]))
    for cfl in (0.05, 0.1, 0.2, 0.3, 0.4, 0.5):
        still("cfl", f"{cfl:g}", cfl=cfl)
    for rho_air in (1000.0, 100.0, 10.0, 1.0):
        still("density_ratio", f"{1000.0 / rho_air:g}", rho0_air=rho_air)
    for sigma in (0.0, 0.072, 0.72):
        still("sigma", f"{sigma:g}", sigma=sigma)
    for dx in cfg["dx_list"]:
        still("dx", f"{dx:g}", dx=dx)
    for f in (5.0, 10.0, 20.0):
        still("c0_factor", f"{f:g}", c0_factor=f)
    for f in (2.0, 3.0, 4.0, 5.0, 8.0, 14.1):
        still("c0_air_factor", f"{f:g}", c0_air_factor=f)
    for model in ("none", "grenier", "surface_tension", "both"):
        still("interface_model", model, interface_model=model)
    merged: list[Scenario] = []
    for k, sc in enumerate(out):
        twin = next((m for m in merged if m.kind == sc.kind and m.case == sc.case), None)
        if twin is None:
            sc.orders = [k]
            merged.append(sc)
        else:
            twin.also.append((sc.group, sc.value))
            twin.orders.append(k)
    return merged


# ----------------------------------------------------------------------------- one scenario


def _speeds(sim: Any, ph: int) -> float:
    m = sim.phase == ph
    if not np.any(m):
        return float("nan")
    return float(np.sqrt(sim.u[m] ** 2 + sim.v[m] ** 2).max())


def run_scenario(sc: Scenario, threads: int = 1) -> dict[str, Any]:
    """Run one scenario to its ``t_end``, sampling the measures every ``sc.sample`` s.

    Returns a row: ``status`` ('stable', 'failed', 'timeout' or 'invalid'), the failure's
    ``fail_*`` fields, the measures and ``series`` (a list of sample dicts). Never raises for a
    solver failure.
    """
    from .driver import Simulation

    row: dict[str, Any] = {"group": sc.group, "value": sc.value, "kind": sc.kind}
    row["dx"] = float(sc.case["dx"])
    t_end = float(sc.case["t_end"])
    row["t_end"] = t_end
    series: list[dict[str, float]] = []
    t0 = time.perf_counter()
    deadline = t0 + sc.max_wall if sc.max_wall and sc.max_wall > 0 else None
    dt_min = [math.inf]
    try:
        sim = Simulation(sc.case)
    except Sph2pError as e:
        row.update(status="invalid", message=str(e), wall_s=time.perf_counter() - t0, series=[])
        return row
    with sim:
        params = sim.resolved
        row.update(n=sim.n, n_fluid=sim.n_fluid)
        geom = still_water_geometry(sim.phase, sim.y, params)
        g = float(params["gravity"])
        water, air = sim.phase == 1, sim.phase == 2
        top = water & (sim.y > geom["h_water"] - geom["dx"])
        y_top0 = float(sim.y[top].mean()) if np.any(top) else float("nan")
        n_fluid = max(1, sim.n_fluid)

        def sample() -> None:
            s = {"t": sim.t, "step": sim.step, "v_water": _speeds(sim, 1), "v_air": _speeds(sim, 2)}
            s["max_density_error"] = sim.last_info.get("max_density_error", float("nan"))
            if sc.kind == "still":
                hw, d = geom["h_water"], geom["dx"]
                wrong = np.count_nonzero(water & (sim.y > hw + 2 * d))
                wrong += np.count_nonzero(air & (sim.y < hw - 2 * d))
                s["mixing"] = wrong / n_fluid
                s["drift"] = float(sim.y[top].mean()) - y_top0
                dev = hydrostatic_deviation(sim.y, sim.p, sim.phase, params, geom)
                s["p_error"] = float(np.mean(np.abs(dev))) if dev.size else float("nan")
                s["p_offset"] = float(np.mean(dev)) if dev.size else float("nan")
            else:
                s["kinetic_energy"] = sim.last_info.get("kinetic_energy", float("nan"))
            series.append(s)

        sample()
        k = 0
        try:
            while sim.t < t_end * (1 - 1e-14):
                k += 1
                t_stop = min(t_end, k * sc.sample)
                advance_to(sim, t_stop, threads, deadline=deadline, dt_min=dt_min)
                sample()
                if deadline is not None and time.perf_counter() > deadline and sim.t < t_end:
                    raise Timeout(f"wall-clock budget spent at t = {sim.t:.6g} s")
            row["status"] = "stable"
        except SolverError as e:
            if sim.t > series[-1]["t"]:
                sample()  # the last good state, just before the failing step
            row.update(
                status="failed",
                fail_step=e.step,
                fail_time=e.time,
                fail_particle=e.particle,
                fail_phase=e.phase,
                fail_quantity=e.quantity,
                message=e.message,
            )
        except Timeout as e:
            if sim.t > series[-1]["t"]:
                sample()
            row.update(status="timeout", message=str(e))
        row["t_reached"] = sim.t
        row["steps"] = sim.step
    row["wall_s"] = time.perf_counter() - t0
    row["dt_min"] = dt_min[0] if math.isfinite(dt_min[0]) else None
    _summarise(row, series, geom, g)
    row["series"] = series
    return row


def _summarise(row: dict, series: list[dict], geom: dict, g: float) -> None:
    """Fill the measures of a row from its samples, and the quality flags."""
    if not series:
        return

    def col(key: str) -> np.ndarray:
        return np.array([s.get(key, np.nan) for s in series], dtype=float)

    def nanmax(a: np.ndarray) -> float | None:
        a = a[np.isfinite(a)]
        return float(a.max()) if a.size else None

    last = series[-1]
    row["v_water_max"] = nanmax(col("v_water"))
    row["v_air_max"] = nanmax(col("v_air"))
    row["v_water_end"] = last.get("v_water")
    row["v_air_end"] = last.get("v_air")
    row["density_error_max"] = nanmax(col("max_density_error"))
    flags = []
    if row["kind"] == "still":
        row["mixing_max"] = nanmax(col("mixing"))
        row["drift_end"] = last.get("drift")
        drift = col("drift")
        row["drift_max_abs"] = nanmax(np.abs(drift))
        row["p_error_end"] = last.get("p_error")
        row["p_error_max"] = nanmax(col("p_error"))
        row["p_offset_end"] = last.get("p_offset")
        ref = SPEED_LIMIT * math.sqrt(g * max(geom["h_water"], 1e-12))
        t = col("t")
        late = t >= 0.5 * t[-1]  # the second half: after the start-up transient
        row["v_water_late"] = nanmax(col("v_water")[late])
        row["v_air_late"] = nanmax(col("v_air")[late])
        if row.get("status") == "stable":
            if (row["mixing_max"] or 0) > MIXING_LIMIT:
                flags.append("mixed")
            if (row["v_water_late"] or 0) > ref:
                flags.append("noisy water")
            if (row["v_air_late"] or 0) > ref:
                flags.append("noisy air")
    else:
        row["kinetic_energy_end"] = last.get("kinetic_energy")
    row["flags"] = ",".join(flags)


# ----------------------------------------------------------------------------- tables


def _cause(r: dict) -> str:
    """One short text: the failure's cause, or the flags of a stable run."""
    st = r.get("status")
    if st == "failed":
        what = r.get("fail_quantity") or "solver"
        who = f" of {r['fail_phase']} particle {r['fail_particle']}" if r.get("fail_phase") else ""
        return f"{what}{who} at step {r.get('fail_step')}"
    if st in ("timeout", "invalid", "crashed"):
        return (r.get("message") or st)[:80]
    return r.get("flags") or ""


STRESS_COLUMNS = [
    ("group", "parameter", None),
    ("value", "value", None),
    ("n", "particles", None),
    ("status", "status", None),
    ("t_reached", "t (s)", ".4g"),
    ("cause", "cause / flags", None),
    ("v_water_max", "max v water (m/s)", ".3g"),
    ("v_air_max", "max v air (m/s)", ".3g"),
    ("v_water_late", "v water 2nd half (m/s)", ".3g"),
    ("v_air_late", "v air 2nd half (m/s)", ".3g"),
    ("drift_end", "drift (m)", ".2g"),
    ("mixing_pct", "mixing (%)", ".3g"),
    ("p_error_pct", "p error end (%)", ".3g"),
    ("p_offset_pct", "p offset end (%)", ".3g"),
    ("density_error_max", "max abs(rho/rho0 - 1)", ".2g"),
    ("dt_min", "dt min (s)", ".3g"),
    ("wall_s", "wall (s)", ".3g"),
]


def _expand(results: list[dict], scs: list[Scenario]) -> list[dict]:
    """One table row per (group, value), a merged twin's result repeated under its own name."""
    rows = []
    sc_order = {}
    for sc in scs:
        for k, key in enumerate([(sc.group, sc.value), *sc.also]):
            sc_order[key] = sc.orders[k] if k < len(sc.orders) else 0
    for sc, r in zip(scs, results, strict=True):
        if not r:
            continue
        for group, value in [(sc.group, sc.value), *sc.also]:
            rr = {k: v for k, v in r.items() if k != "series"}
            rr.update(group=group, value=value, kind=sc.kind)
            rr["cause"] = _cause(rr)
            if rr.get("mixing_max") is not None:
                rr["mixing_pct"] = 100 * rr["mixing_max"]
            if rr.get("status") == "stable":  # a failed run has no meaningful end state
                if rr.get("p_error_end") is not None:
                    rr["p_error_pct"] = 100 * rr["p_error_end"]
                if rr.get("p_offset_end") is not None:
                    rr["p_offset_pct"] = 100 * rr["p_offset_end"]
            rr["_order"] = sc_order.get((group, value), 0)
            rows.append(rr)
    order = {g: i for i, g in enumerate(GROUPS)}
    rows.sort(key=lambda r: (order.get(r["group"], 99), r["_order"]))
    return rows


def stable_region(rows: list[dict]) -> dict[str, str]:
    """Per parameter group, one line: the values that ran stable (and clean), flagged, failed."""
    out = {}
    for group in GROUPS:
        rs = [r for r in rows if r["group"] == group]
        if not rs:
            continue
        clean = [r["value"] for r in rs if r.get("status") == "stable" and not r.get("flags")]
        flagged = [
            f"{r['value']} ({r['flags']})" for r in rs if r.get("status") == "stable" and r["flags"]
        ]
        bad = []
        for r in rs:
            if r.get("status") == "failed":
                t = r.get("fail_time")
                bad.append(f"{r['value']} (t = {t:.3g} s, {r['cause']})" if t is not None else
                           f"{r['value']} ({r['cause']})")  # fmt: skip
            elif r.get("status") in ("timeout", "invalid", "crashed"):
                bad.append(f"{r['value']} ({r['status']})")
        parts = []
        if clean:
            parts.append("stable: " + ", ".join(clean))
        if flagged:
            parts.append("stable but " + ", ".join(flagged))
        if bad:
            parts.append("fails: " + "; ".join(bad))
        out[group] = "; ".join(parts)
    return out


def _write_series(results: list[dict], scs: list[Scenario], folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for sc, r in zip(scs, results, strict=True):
        series = (r or {}).get("series")
        if not series:
            continue
        keys = list(dict.fromkeys(k for s in series for k in s))
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in sc.name)
        with open(folder / f"{safe}.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(series)


def _plot_still(r: dict, path: Path) -> None:
    """Time series of the long still tank: pressure error, spurious speeds, drift, mixing."""
    series = r.get("series") or []
    if len(series) < 2:
        return
    plt = _pyplot()
    t = np.array([s["t"] for s in series])
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    axes[0, 0].plot(t, [100 * s["p_error"] for s in series], label="mean |p - p_exact|")
    axes[0, 0].plot(t, [100 * s["p_offset"] for s in series], label="mean (p - p_exact)")
    axes[0, 0].set_ylabel("pressure error / (rho_w g H_w) (%)")
    axes[0, 0].legend()
    axes[0, 1].semilogy(t, [s["v_water"] for s in series], label="water")
    axes[0, 1].semilogy(t, [s["v_air"] for s in series], label="air")
    axes[0, 1].set_ylabel("max speed (m/s)")
    axes[0, 1].legend()
    axes[1, 0].plot(t, [1000 * s["drift"] for s in series])
    axes[1, 0].set_ylabel("drift of top water row (mm)")
    axes[1, 1].plot(t, [100 * s["mixing"] for s in series])
    axes[1, 1].set_ylabel("mixing (% of fluid)")
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"still_water, dx = {r['dx']:g} m: {r['status']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _run_one(args: tuple[Scenario, int]) -> dict:
    sc, threads = args
    return run_scenario(sc, threads)


def _cmd_stress(args: argparse.Namespace) -> int:
    level = "full" if args.full else "quick" if args.quick else "default"
    groups = [g.strip() for g in args.only.split(",") if g.strip()] if args.only else None
    scs = scenarios(level, groups)
    if args.max_wall is not None:
        for sc in scs:
            sc.max_wall = args.max_wall
    out = _outdir(args.output)
    jobs = max(1, args.jobs if args.jobs else min(2, os.cpu_count() or 1))
    t_start = time.perf_counter()
    print(
        f"stress ({level}): {len(scs)} runs, {jobs} at a time, {args.threads} thread(s) each",
        file=sys.stderr,
    )
    results: list[dict] = [{} for _ in scs]
    title = f"sph2p stress ({level})"

    def done(k: int, r: dict) -> None:
        sc = scs[k]
        r.setdefault("group", sc.group)
        r.setdefault("value", sc.value)
        r.setdefault("kind", sc.kind)
        results[k] = r
        t = r.get("t_reached")
        t = float("nan") if t is None else t
        print(
            f"  {sc.name:<32} {r.get('status', '?'):<8} t = {t:.4g} s"
            f"  {_cause(r):<40} ({r.get('wall_s', 0):.0f} s)",
            file=sys.stderr,
        )
        rows = _expand(results, scs)
        write_table(rows, STRESS_COLUMNS, out / "stress.csv", out / "stress.md", title=title)

    run_pool(_run_one, [(sc, args.threads) for sc in scs], jobs, on_result=done,
             threads=args.threads)  # fmt: skip
    rows = _expand(results, scs)
    region = stable_region(rows)
    notes = ["## Stable region", ""] + [f"- **{g}**: {line}" for g, line in region.items()]
    base = (
        f"Base: still_water at dx = {LEVELS[level]['dx']:g} m, t_end = "
        f"{LEVELS[level]['t_sweep']:g} s unless the row says otherwise. 'mixed': more than "
        f"{100 * MIXING_LIMIT:g} % of fluid particles on the wrong side (2 dx from the "
        f"interface); 'noisy water/air': a spurious speed of that phase above "
        f"{SPEED_LIMIT:g} sqrt(g H_w) in the second half of the run."
    )
    notes += ["", base]
    table = write_table(
        rows, STRESS_COLUMNS, out / "stress.csv", out / "stress.md", title=title,
        notes=["\n".join(notes)],
    )  # fmt: skip
    _write_series(results, scs, out / "timeseries")
    long_still = next((r for sc, r in zip(scs, results, strict=True)
                       if sc.group == "still_water" and r), None)  # fmt: skip
    if long_still:
        _plot_still(long_still, out / "stress_still_water.png")
    print(table)
    print("\nstable region:")
    for g, line in region.items():
        print(f"  {g}: {line}")
    print(
        f"\nwrote {out}/stress.{{csv,md}} and timeseries/ in {time.perf_counter() - t_start:.0f} s"
    )
    return 0


def register(subparsers: Any) -> None:
    """Add ``sph2p stress`` (called by :mod:`sph2p.cli`)."""
    p = subparsers.add_parser("stress", help="stress suite: stable or time and cause of failure")
    lv = p.add_mutually_exclusive_group()
    lv.add_argument("--quick", action="store_true", help="coarse dx, short runs (minutes)")
    lv.add_argument(
        "--full", action="store_true", help="the real durations and dx to 0.005 (hours)"
    )
    p.add_argument(
        "--only", default=None, metavar="G1,G2", help=f"only groups: {', '.join(GROUPS)}"
    )
    p.add_argument("--jobs", type=int, default=0, metavar="J",
                   help="scenarios at a time (default: min(2, cores))")  # fmt: skip
    p.add_argument("--threads", type=int, default=1, metavar="N", help="threads per scenario")
    p.add_argument(
        "--max-wall",
        type=float,
        default=None,
        metavar="S",
        help="wall-clock budget per scenario in s (0 = none; default by level)",
    )
    p.add_argument("-o", "--output", default="stress_out", metavar="DIR", help="output folder")
    p.set_defaults(func=_cmd_stress)
