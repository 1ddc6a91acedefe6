"""Benchmarks (commands, not tests): ``sph2p bench throughput`` and ``sph2p bench accuracy``.

``throughput``
    Particle-steps per second (all particles, fluid and walls, times steps, divided by the wall
    seconds of the core's ``advance`` calls only; one predictor-corrector step is one step) for
    ``dam_break`` single phase at ~5k and ~50k fluid particles, ``still_water`` (two-phase, every
    interface term) and ``rising_bubble`` (every term plus concentration), at each thread count of
    ``--threads-list``. Each measurement starts from a fresh initial state, takes a short warm-up
    and then a fixed number of steps; it is repeated ``--repeat`` times and the table quotes
    medians, with the targets of issue 5 and the ratio measured / target. ``--scale`` adds a
    tank of ~1e4 and ~1e6 particles (each in its own subprocess so each has its own peak memory).

``accuracy``
    Run time against error: ``still_water`` (hydrostatic pressure error at t = 2 s) over dx,
    ``c0_air_factor`` and ``cfl``; ``dam_break`` (RMS relative surge-front error against
    Koshizuka & Oka for T <= 3) over dx; ``rising_bubble`` (relative L2 concentration error
    against the Gaussian translated along the measured air-centroid path) over dx. Plots error
    against wall time and reports the cheapest setting that beats the paper's Table 1.

Both write CSV, Markdown and PNG files to ``-o DIR`` (default ``bench_out``). Helpers used by
``sph2p.stress`` live here too (:func:`advance_to`, :func:`run_pool`, :func:`write_table`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .case import Case
from .driver import PROFILE_PARTS
from .errors import CaseError, SolverError, Sph2pError

__all__ = [
    "L_DAM",
    "TARGETS",
    "AccuracyRun",
    "ThroughputCase",
    "accuracy_runs",
    "advance_to",
    "conc_error",
    "dam_break_dx",
    "front_error",
    "hydrostatic_deviation",
    "hydrostatic_error",
    "measure_throughput",
    "register",
    "run_accuracy",
    "run_pool",
    "still_water_geometry",
    "throughput_cases",
    "write_table",
]

L_DAM = 0.146
"""Width L (m) of the Koshizuka & Oka dam-break column (L x 2L)."""

TARGETS = {
    "single": 1.4e6,  # 3x SPHysics2D's 4.6e5 particle-steps/s on its own dam break
    "two-phase": 6.6e5,  # 2x PySPH's ratio-1000 surface-tension example (3.3e5)
    "speedup": 1.7,  # 2-thread speed-up on this 2-core machine kind
}
"""Issue 5's targets on this machine kind (2 cores): particle-steps/s on one thread, speed-up."""

PROFILE_NAMES = PROFILE_PARTS
"""Names of the core's ``prof(8)`` entries (the driver's :data:`sph2p.driver.PROFILE_PARTS`)."""

FAR = 1.0e30
"""A ``t_stop`` the runs never reach: the step count alone ends the call."""


class Timeout(Sph2pError):
    """A run passed its wall-clock budget (stress runs whose time step collapsed)."""


# ----------------------------------------------------------------------------- running helpers


def advance_to(
    sim: Any,
    t_stop: float,
    threads: int = 1,
    *,
    chunk: int | None = None,
    deadline: float | None = None,
    dt_min: list[float] | None = None,
) -> float:
    """Advance ``sim`` (a :class:`~sph2p.driver.Simulation`) to ``t_stop`` (s); return the wall
    seconds spent inside the core's ``advance`` calls.

    ``deadline`` is a ``time.perf_counter()`` value after which :class:`Timeout` is raised (the
    arrays hold the state reached). ``dt_min`` (a one-element list) is lowered to the smallest
    largest step of a call: the step size the stability limit allows, leaving out the last step
    of a call, which the core shortens to land on ``t_stop``. Raises :class:`SolverError` as the
    core does.
    """
    from .driver import default_chunk

    chunk = int(chunk or default_chunk(sim.n))
    wall = 0.0
    while sim.t < t_stop * (1 - 1e-14):
        t0 = time.perf_counter()
        try:
            out = sim.advance(t_stop, chunk, threads)
        except SolverError:
            info = getattr(sim, "last_info", None) or {}
            if dt_min is not None and info.get("steps", 0) > 0:
                dt_min[0] = min(dt_min[0], info["dt_max"])
            raise
        wall += time.perf_counter() - t0
        if dt_min is not None and out["taken"] > 0:
            dt_min[0] = min(dt_min[0], out["info"]["dt_max"])
        if out["taken"] <= 0 and sim.t < t_stop:
            raise SolverError(
                f"step {sim.step + 1}, t = {sim.t:.6g} s: no progress towards t = {t_stop:.6g} s",
                step=sim.step + 1,
                time=sim.t,
            )
        if deadline is not None and time.perf_counter() > deadline and sim.t < t_stop:
            raise Timeout(f"wall-clock budget spent at t = {sim.t:.6g} s (step {sim.step})")
    return wall


def _init_worker(threads: int) -> None:
    """Pool initialiser: each worker process uses ``threads`` OpenMP threads."""
    os.environ["OMP_NUM_THREADS"] = str(max(1, threads))


def run_pool(
    fn: Callable[[Any], dict],
    items: Sequence[Any],
    jobs: int = 1,
    *,
    on_result: Callable[[int, dict], None] | None = None,
    threads: int = 1,
) -> list[dict]:
    """``[fn(item) for item in items]``, in ``jobs`` worker processes when ``jobs > 1``.

    ``fn`` must be a module-level function returning a dict; ``on_result(index, result)`` is
    called as each result arrives (e.g. to rewrite a table). A worker that dies (a crash of the
    core) is recorded as ``{'status': 'crashed', 'message': ...}``, never raised.
    """
    results: list[dict | None] = [None] * len(items)
    if jobs <= 1 or len(items) <= 1:
        for k, item in enumerate(items):
            results[k] = fn(item)
            if on_result:
                on_result(k, results[k])
        return results  # type: ignore[return-value]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")  # no fork of a process that holds OpenMP threads
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_init_worker, initargs=(threads,)
    ) as ex:
        futs = {ex.submit(fn, item): k for k, item in enumerate(items)}
        for fut in as_completed(futs):
            k = futs[fut]
            try:
                results[k] = fut.result()
            except Exception as e:  # noqa: BLE001 - a dead worker: BrokenProcessPool and friends
                results[k] = {"status": "crashed", "message": f"{type(e).__name__}: {e}"}
            if on_result:
                on_result(k, results[k])
    return results  # type: ignore[return-value]


def _fmt(v: Any, spec: str | None = None) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        if not math.isfinite(v):
            return "" if math.isnan(v) else str(v)
        return format(v, spec or ".4g")
    return str(v)


def write_table(
    rows: Sequence[dict],
    columns: Sequence[tuple[str, str, str | None]],
    csv_path: str | os.PathLike | None = None,
    md_path: str | os.PathLike | None = None,
    *,
    title: str | None = None,
    notes: Iterable[str] = (),
) -> str:
    """Write ``rows`` as CSV (every key, full precision) and Markdown (``columns``: key, header,
    format spec); return the Markdown table text."""
    if csv_path is not None:
        keys: list[str] = []
        for r in rows:
            keys += [k for k in r if k not in keys and not k.startswith("_")]
        with open(csv_path, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    head = "| " + " | ".join(h for _, h, _ in columns) + " |"
    sep = "|" + "|".join("---" for _ in columns) + "|"
    lines = [head, sep]
    for r in rows:
        cells = [_fmt(r.get(k), spec).replace("|", "/") for k, _, spec in columns]
        lines.append("| " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    if md_path is not None:
        text = (f"# {title}\n\n" if title else "") + table + "\n"
        for n in notes:
            text += f"\n{n}\n"
        Path(md_path).write_text(text, encoding="utf-8")
    return table


def _outdir(path: str | os.PathLike) -> Path:
    d = Path(path)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        from .errors import OutputError

        raise OutputError(f"-o {path}: cannot create the output folder ({e.strerror})") from None
    return d


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------- error measures


def still_water_geometry(phase: np.ndarray, y: np.ndarray, params: dict) -> dict[str, float]:
    """Layer depths of a still tank from its initial state: ``h_water`` (top water particle +
    dx/2, the depth the core initialises with), ``h_air`` (up to ``tank_height``), dx."""
    dx = float(params["dx"])
    water = phase == 1
    h_water = float(y[water].max()) + 0.5 * dx if np.any(water) else 0.0
    h_air = max(0.0, float(params["tank_height"]) - h_water) if np.any(phase == 2) else 0.0
    return {"h_water": h_water, "h_air": h_air, "dx": dx}


def hydrostatic_deviation(
    y: np.ndarray, p: np.ndarray, phase: np.ndarray, params: dict, geom: dict[str, float]
) -> np.ndarray:
    """``(p - p_exact) / (rho_w g H_w)`` of each water particle (the two-layer hydrostatic
    solution :func:`sph2p.analytic.hydrostatic_pressure` at the particles' current heights, with
    the layer depths ``geom`` of :func:`still_water_geometry`)."""
    from .analytic import hydrostatic_pressure

    water = phase == 1
    rho_w, rho_a = float(params["rho0_water"]), float(params["rho0_air"])
    g = float(params["gravity"])
    pex = hydrostatic_pressure(
        y[water], geom["h_water"], geom["h_air"], rho_water=rho_w, rho_air=rho_a, g=g
    )
    scale = rho_w * g * geom["h_water"]
    return (p[water] - pex) / scale if scale > 0 else np.full(pex.shape, np.nan)


def hydrostatic_error(
    y: np.ndarray, p: np.ndarray, phase: np.ndarray, params: dict, geom: dict[str, float]
) -> float:
    """Mean over water particles of ``|p - p_exact| / (rho_w g H_w)`` (a fraction, not %); see
    :func:`hydrostatic_deviation`."""
    dev = hydrostatic_deviation(y, p, phase, params, geom)
    return float(np.mean(np.abs(dev))) if dev.size else float("nan")


def dam_break_dx(n_fluid: int, L: float = L_DAM) -> float:
    """Spacing dx (m) putting ~``n_fluid`` particles in the L x 2L column (L/dx a whole number)."""
    m = max(2, round(math.sqrt(n_fluid / 2.0)))
    return L / m


def front_error(fronts: dict[float, float], L: float = L_DAM) -> tuple[float, list[dict]]:
    """RMS relative error of surge fronts ``{T: front (m)}`` against Koshizuka & Oka (1996).

    T = t sqrt(2 g / L); the data are Z = z / L; points with T = 0 (Z = 1 by construction) are
    left out. Returns (rms, per-point rows).
    """
    from .analytic import koshizuka_oka_front

    ref = koshizuka_oka_front()
    rows = []
    for T, Zx in zip(ref["T"], ref["Z"], strict=True):
        if T <= 0 or T not in fronts:
            continue
        Z = fronts[T] / L
        rows.append({"T": float(T), "Z": Z, "Z_exp": float(Zx), "rel": (Z - Zx) / Zx})
    rel = np.array([r["rel"] for r in rows])
    rms = float(np.sqrt(np.mean(rel**2))) if rel.size else float("nan")
    return rms, rows


def conc_error(
    x: np.ndarray,
    y: np.ndarray,
    conc: np.ndarray,
    phase: np.ndarray,
    t: float,
    params: dict,
    shift: tuple[float, float],
) -> float:
    """Relative L2 error of C over fluid particles against the Gaussian puff of the case
    (:func:`sph2p.analytic.gaussian_puff`, diffusivity of water) translated by ``shift`` (m),
    the displacement of the air centroid: ``sqrt(sum (C - C_ex)^2 / sum C_ex^2)``."""
    from .analytic import gaussian_puff

    fl = phase > 0
    cex = gaussian_puff(
        x[fl],
        y[fl],
        t,
        c0=float(params["conc_c0"]),
        sigma0=float(params["conc_sigma0"]),
        x0=float(params["conc_x0"]) + shift[0],
        y0=float(params["conc_y0"]) + shift[1],
        diffusivity=float(params["diffusivity"]),
    )
    den = float(np.sum(cex**2))
    return float(np.sqrt(np.sum((conc[fl] - cex) ** 2) / den)) if den > 0 else float("nan")


def _centroid(sim: Any, ph: int = 2) -> tuple[float, float]:
    m = sim.phase == ph
    return float(sim.x[m].mean()), float(sim.y[m].mean())


# ----------------------------------------------------------------------------- throughput


@dataclass
class ThroughputCase:
    """One throughput measurement setting: a label, the case, its kind and the steps to time."""

    label: str
    case: Case
    kind: str  # 'single' or 'two-phase' (the target that applies)
    steps: int = 200
    warmup: int = 10
    n: int = 0  # total particles (filled by throughput_cases)
    n_fluid: int = 0


def _steps_for(n: int, quick: bool) -> tuple[int, int]:
    """Timed and warm-up steps for n particles: ~1e7 particle-steps (200..1000 steps); quick
    ~1.5e6 (20..300)."""
    if quick:
        return int(min(300, max(20, round(1.5e6 / n)))), 5
    return int(min(1000, max(200, round(1.0e7 / n)))), 10


def throughput_cases(
    quick: bool = False, names: Sequence[str] | None = None, steps: int | None = None
) -> list[ThroughputCase]:
    """The benchmark settings of issue 5 (``names`` picks by label or case name)."""
    out = []
    for label, name, over, kind in (
        ("dam_break 5k", "dam_break", {"dx": dam_break_dx(5000)}, "single"),
        ("dam_break 50k", "dam_break", {"dx": dam_break_dx(50000)}, "single"),
        ("still_water", "still_water", {}, "two-phase"),
        ("rising_bubble", "rising_bubble", {}, "two-phase"),
    ):
        if names and label not in names and name not in names:
            continue
        case = Case.load(name)
        if over:
            case.set(**over)
        est = case.estimate()
        n_steps, warm = _steps_for(est["total"], quick)
        if steps:
            n_steps = int(steps)
            warm = min(warm, max(1, n_steps // 10))
        out.append(ThroughputCase(label, case, kind, n_steps, warm, est["total"], est["fluid"]))
    return out


def measure_throughput(tc: ThroughputCase, threads: int) -> dict[str, Any]:
    """One timed measurement: fresh state, ``warmup`` steps, then ``steps`` steps in one core call.

    Returns ``n``, ``steps``, ``wall_s`` (of the timed call), ``ps_per_s``, ``prof`` (seconds per
    part of the timed call) and ``dt`` (last step, s).
    """
    from .driver import Simulation

    with Simulation(tc.case) as sim:
        if tc.warmup:
            sim.advance(FAR, tc.warmup, threads)
        t0 = time.perf_counter()
        out = sim.advance(FAR, tc.steps, threads)
        wall = time.perf_counter() - t0
        taken = out["taken"]
        return {
            "n": sim.n,
            "n_fluid": sim.n_fluid,
            "steps": taken,
            "wall_s": wall,
            "ps_per_s": sim.n * taken / wall if wall > 0 else float("nan"),
            "prof": [float(v) for v in out["prof"][: len(PROFILE_NAMES)]],
            "dt": out["info"]["dt_last"],
        }


def run_throughput(
    cases: Sequence[ThroughputCase],
    threads_list: Sequence[int],
    repeat: int = 3,
    *,
    log: Callable[[str], None] | None = print,
) -> tuple[list[dict], dict[str, dict[int, list[float]]]]:
    """Measure every case at every thread count ``repeat`` times (alternating thread counts so a
    slow spell of the machine hits both). Returns table rows and per-case summed profiles."""
    raw: dict[tuple[str, int], list[dict]] = {}
    for tc in cases:
        for rep in range(repeat):
            for th in threads_list:
                r = measure_throughput(tc, th)
                raw.setdefault((tc.label, th), []).append(r)
                if log:
                    log(
                        f"  {tc.label:<14} threads {th}  run {rep + 1}/{repeat}: "
                        f"{r['ps_per_s']:.3g} particle-steps/s ({r['steps']} steps, "
                        f"{r['wall_s']:.2f} s; load average {_load1():.2f})"
                    )
    rows = []
    profiles: dict[str, dict[int, list[float]]] = {}
    for tc in cases:
        base = None
        for th in threads_list:
            rs = raw[(tc.label, th)]
            vals = [r["ps_per_s"] for r in rs]
            med = statistics.median(vals)
            if th == min(threads_list):
                base = med
            target = TARGETS[tc.kind] if th == 1 else None
            speedup = med / base if base and th != min(threads_list) else None
            prof = np.sum([r["prof"] for r in rs], axis=0)
            profiles.setdefault(tc.label, {})[th] = [*prof.tolist(), sum(r["wall_s"] for r in rs)]
            rows.append(
                {
                    "case": tc.label,
                    "kind": tc.kind,
                    "dx": float(tc.case["dx"]),
                    "n": rs[0]["n"],
                    "n_fluid": rs[0]["n_fluid"],
                    "threads": th,
                    "steps": rs[0]["steps"],
                    "repeats": len(rs),
                    "median_ps_per_s": med,
                    "min_ps_per_s": min(vals),
                    "max_ps_per_s": max(vals),
                    "median_wall_s": statistics.median(r["wall_s"] for r in rs),
                    "target": target,
                    "ratio": med / target if target else None,
                    "speedup": speedup,
                    "speedup_target": TARGETS["speedup"] if speedup is not None else None,
                    "speedup_ratio": speedup / TARGETS["speedup"] if speedup is not None else None,
                }
            )
    return rows, profiles


THROUGHPUT_COLUMNS = [
    ("case", "case", None),
    ("n", "particles", None),
    ("threads", "threads", None),
    ("steps", "steps", None),
    ("median_ps_per_s", "particle-steps/s (median)", ".3g"),
    ("min_ps_per_s", "min", ".3g"),
    ("max_ps_per_s", "max", ".3g"),
    ("target", "target", ".3g"),
    ("ratio", "measured/target", ".2f"),
    ("speedup", "speed-up", ".2f"),
    ("speedup_ratio", "speed-up/1.7", ".2f"),
]


def profile_table(prof: Sequence[float]) -> list[dict]:
    """Rows ``part, seconds, percent`` of a summed profile (8 parts + the wall seconds last);
    'other' is the wall time outside the parts (calls, copies, the OpenMP fork)."""
    *parts, wall = prof
    wall = max(wall, 1e-300)
    rows = [
        {"part": name, "seconds": s, "percent": 100 * s / wall}
        for name, s in zip(PROFILE_NAMES, parts, strict=True)
        if name != "spare" or s > 0
    ]
    rest = max(0.0, wall - sum(parts))
    rows.append({"part": "other", "seconds": rest, "percent": 100 * rest / wall})
    rows.append({"part": "total (advance wall)", "seconds": wall, "percent": 100.0})
    return rows


def _plot_throughput(rows: list[dict], path: Path) -> None:
    plt = _pyplot()
    labels = list(dict.fromkeys(r["case"] for r in rows))
    threads = sorted({r["threads"] for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.8 / max(1, len(threads))
    for j, th in enumerate(threads):
        xs, ys, lo, hi = [], [], [], []
        for i, lab in enumerate(labels):
            r = next((r for r in rows if r["case"] == lab and r["threads"] == th), None)
            if r is None:
                continue
            xs.append(i + (j - (len(threads) - 1) / 2) * width)
            ys.append(r["median_ps_per_s"])
            lo.append(r["median_ps_per_s"] - r["min_ps_per_s"])
            hi.append(r["max_ps_per_s"] - r["median_ps_per_s"])
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=f"{th} thread{'s' * (th > 1)}")
    for i, lab in enumerate(labels):
        r = next(r for r in rows if r["case"] == lab)
        t = TARGETS[r["kind"]]
        ax.plot([i - 0.45, i + 0.45], [t, t], "k--", lw=1)
    ax.plot([], [], "k--", lw=1, label="target (1 thread)")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel("particle-steps / s")
    ax.set_title("sph2p throughput (median of repeats, min-max bars)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# --- scale (one subprocess per size)


def _scale_worker(spec_json: str) -> None:
    """Subprocess body of ``--scale``: run the hydrostatic tank, print one JSON line."""
    import resource

    from .driver import Simulation

    spec = json.loads(spec_json)
    case = Case.load("hydrostatic").set(dx=spec["dx"])
    t0 = time.perf_counter()
    with Simulation(case) as sim:
        t_init = time.perf_counter() - t0
        sim.advance(FAR, spec["warmup"], spec["threads"])
        t1 = time.perf_counter()
        out = sim.advance(FAR, spec["steps"], spec["threads"])
        wall = time.perf_counter() - t1
        res = {"n": sim.n, "n_fluid": sim.n_fluid, "steps": out["taken"], "wall_s": wall}
        res["ps_per_s"] = sim.n * out["taken"] / wall if wall > 0 else float("nan")
        res["init_s"] = t_init
    res["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                res["vmhwm_mb"] = float(line.split()[1]) / 1024.0
    print("SPH2P_SCALE " + json.dumps(res))


def run_scale(
    sizes: Sequence[int], threads: int = 1, *, log: Callable[[str], None] | None = print
) -> list[dict]:
    """Throughput and peak memory of the hydrostatic tank at ~``sizes`` fluid particles."""
    rows = []
    for n_target in sizes:
        dx = math.sqrt(0.5 / n_target)  # water 1 m x 0.5 m
        n_est = Case.load("hydrostatic").set(dx=dx).estimate()["total"]
        steps = int(min(200, max(5, round(5.0e6 / n_est))))
        spec = {"dx": dx, "warmup": 2, "steps": steps, "threads": threads}
        code = f"from sph2p.bench import _scale_worker; _scale_worker({json.dumps(spec)!r})"
        env = dict(os.environ, OMP_NUM_THREADS=str(max(1, threads)))
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
        )
        line = next((ln for ln in r.stdout.splitlines() if ln.startswith("SPH2P_SCALE ")), None)
        if r.returncode != 0 or line is None:
            msg = (r.stderr.strip().splitlines() or ["no output"])[-1]
            row = {"n_target": n_target, "dx": dx, "status": f"failed: {msg}"}
        else:
            row = {"n_target": n_target, "dx": dx, "status": "ok", **json.loads(line[12:])}
        row["subprocess_s"] = time.perf_counter() - t0
        rows.append(row)
        if log and row["status"] == "ok":
            log(
                f"  scale n = {row['n']}: {row['ps_per_s']:.3g} particle-steps/s, peak "
                f"{row['maxrss_mb']:.0f} MB ({row['steps']} steps)"
            )
        elif log:
            log(f"  scale n ~ {n_target}: {row['status']}")
    ok = [r for r in rows if r["status"] == "ok"]
    if len(ok) >= 2:
        for r in ok:
            r["ratio_to_smallest"] = r["ps_per_s"] / ok[0]["ps_per_s"]
    return rows


# --- optional PySPH comparison


def _pysph_compare(threads: int, log: Callable[[str], None] = print) -> dict | None:
    """PySPH's ``dam_break_2d`` against sph2p's dam break at the same particle count, when
    PySPH is importable; None otherwise. The difference of a short and a longer run removes
    PySPH's set-up and code-generation time."""
    try:
        import pysph  # noqa: F401
        from pysph.examples.dam_break_2d import DamBreak2D  # type: ignore[import-not-found]
    except Exception:  # noqa: BLE001 - any import failure means no comparison
        log("PySPH: not importable here, comparison skipped")
        return None
    try:
        walls, n_pysph = [], 0
        for steps in (5, 55):
            with tempfile.TemporaryDirectory() as d:
                app = DamBreak2D(fname="db", output_dir=d)
                t0 = time.perf_counter()
                app.run(["--max-steps", str(steps), "--disable-output", "-q", "-d", d])
                walls.append(time.perf_counter() - t0)
                n_pysph = sum(pa.get_number_of_particles() for pa in app.particles)
        ps_pysph = n_pysph * 50 / max(walls[1] - walls[0], 1e-9)
        tc = ThroughputCase("dam_break (PySPH size)", Case.load("dam_break"), "single")
        tc.case.set(dx=dam_break_dx(int(n_pysph * 0.8)))
        tc.steps, tc.warmup = _steps_for(n_pysph, True)
        ours = measure_throughput(tc, threads)["ps_per_s"]
        log(
            f"PySPH dam_break_2d: {n_pysph} particles, {ps_pysph:.3g} particle-steps/s; sph2p "
            f"dam_break at a similar count: {ours:.3g}; ratio sph2p/PySPH = {ours / ps_pysph:.2f}"
        )
        return {"n_pysph": n_pysph, "pysph_ps_per_s": ps_pysph, "sph2p_ps_per_s": ours}
    except Exception as e:  # noqa: BLE001 - an optional comparison never fails the benchmark
        log(f"PySPH: comparison failed ({type(e).__name__}: {e}); skipped")
        return None


def _load1() -> float:
    """The 1-minute load average (nan where the system has none)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def _load_warning() -> str | None:
    """A warning when other processes keep the cores busy (timings, and above all the parallel
    speed-up, then measure the machine's load rather than sph2p)."""
    load1 = _load1()
    if not load1 >= 0.5:
        return None
    msg = (
        f"warning: load average {load1:.2f} on {os.cpu_count()} cores before the benchmark; "
        "other processes compete for the cores, so the timings (and the speed-up above all) "
        "are low"
    )
    print(msg, file=sys.stderr)
    return msg


def _parse_threads(text: str) -> list[int]:
    try:
        vals = [int(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        vals = []
    if not vals or any(v < 1 for v in vals):
        raise CaseError(f"--threads-list {text!r}: expected positive integers, e.g. 1,2")
    return sorted(set(vals))


def _cmd_throughput(args: argparse.Namespace) -> int:
    out = _outdir(args.output)
    threads_list = _parse_threads(args.threads_list)
    names = [s.strip() for s in args.cases.split(",")] if args.cases else None
    cases = throughput_cases(args.quick, names, args.steps)
    if not cases:
        raise CaseError(f"--cases {args.cases!r}: none of dam_break, still_water, rising_bubble")
    repeat = args.repeat if args.repeat is not None else 3
    if repeat < 1:
        raise CaseError(f"--repeat {repeat}: expected >= 1")
    t_start = time.perf_counter()
    print(f"throughput: {len(cases)} cases x threads {threads_list} x {repeat} repeats")
    load = _load_warning()
    rows, profiles = run_throughput(cases, threads_list, repeat)
    table = write_table(
        rows,
        THROUGHPUT_COLUMNS,
        out / "throughput.csv",
        None,
    )
    print()
    print(table)
    note = (
        "Particle-steps/s = all particles (fluid + walls) x steps / wall seconds of the timed "
        "advance call; medians of the repeats. Targets (issue 5, one thread): single phase "
        f"{TARGETS['single']:.3g}, two-phase with surface tension {TARGETS['two-phase']:.3g}; "
        f"2-thread speed-up {TARGETS['speedup']}."
    )
    md = ["# sph2p bench throughput", "", table, "", note, ""]
    if load:
        md += [load, ""]
    for label in ("still_water", "rising_bubble"):
        if label not in profiles:
            continue
        th = min(threads_list)
        prows = profile_table(profiles[label][th])
        ptab = write_table(
            prows,
            [
                ("part", "part", None),
                ("seconds", "seconds", ".3f"),
                ("percent", "% of step", ".1f"),
            ],
            out / f"profile_{label}.csv",
            None,
        )
        head = f"Profile of a two-phase step: {label}, {th} thread(s), sum over {repeat} runs"
        print(f"\n{head}\n{ptab}")
        md += [f"## {head}", "", ptab, ""]
    if args.scale:
        sizes = (1e4, 2.5e5) if args.quick else (1e4, 1e6)
        print(f"\nscale: hydrostatic tank at ~{', '.join(f'{s:.0e}' for s in sizes)} particles")
        srows = run_scale([int(s) for s in sizes], threads=min(threads_list))
        stab = write_table(
            srows,
            [
                ("n", "particles", None),
                ("dx", "dx (m)", ".3g"),
                ("steps", "steps", None),
                ("ps_per_s", "particle-steps/s", ".3g"),
                ("ratio_to_smallest", "ratio to smallest", ".2f"),
                ("maxrss_mb", "peak RSS (MB)", ".0f"),
                ("init_s", "init (s)", ".2f"),
                ("status", "status", None),
            ],
            out / "scale.csv",
            None,
        )
        print(stab)
        print("(target: 1e6 particles well under 2 GB; throughput within 25 % of that at 1e4)")
        md += ["## Scale (hydrostatic tank, one subprocess per size)", "", stab, ""]
    if args.pysph:
        res = _pysph_compare(min(threads_list))
        if res:
            md += [f"PySPH comparison: {json.dumps(res)}", ""]
    (out / "throughput.md").write_text("\n".join(md), encoding="utf-8")
    _plot_throughput(rows, out / "throughput.png")
    print(f"\nwrote {out}/throughput.{{csv,md,png}} in {time.perf_counter() - t_start:.0f} s")
    return 0


# ----------------------------------------------------------------------------- accuracy


@dataclass
class AccuracyRun:
    """One accuracy run: the study ('still_water', 'dam_break', 'rising_bubble'), the setting's
    label, and the case with its overrides."""

    study: str
    label: str
    case: Case
    settings: dict[str, Any] = field(default_factory=dict)
    threads: int = 1


def accuracy_runs(
    quick: bool = False,
    studies: Sequence[str] | None = None,
    dx_list: dict[str, Sequence[float]] | None = None,
) -> list[AccuracyRun]:
    """The settings swept by ``sph2p bench accuracy`` (``dx_list`` overrides a study's dx)."""
    dx_list = dict(dx_list or {})
    runs: list[AccuracyRun] = []
    want = set(studies) if studies else {"still_water", "dam_break", "rising_bubble"}

    def add(study: str, name: str, **over: Any) -> None:
        case = Case.load(name).set(**over)
        label = ", ".join(
            f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
            for k, v in over.items()
            if k != "t_end"
        )
        runs.append(AccuracyRun(study, label, case, dict(over)))

    if "still_water" in want:
        dxs = dx_list.get("still_water") or ((0.05, 0.04, 0.03, 0.02) if quick else
                                             (0.04, 0.03, 0.02, 0.01))  # fmt: skip
        vary_at = dxs if not quick else dxs[:1]  # quick: the speed settings at the coarsest
        for dx in dxs:
            add("still_water", "still_water", dx=dx, t_end=2.0, c0_air_factor=5.0, cfl=0.2)
            if dx not in vary_at:
                continue
            for caf in (4.0, 8.0):
                add("still_water", "still_water", dx=dx, t_end=2.0, c0_air_factor=caf, cfl=0.2)
            for cfl in (0.1, 0.3):
                add("still_water", "still_water", dx=dx, t_end=2.0, c0_air_factor=5.0, cfl=cfl)
            add("still_water", "still_water", dx=dx, t_end=2.0, c0_air_factor=4.0, cfl=0.3)
    if "dam_break" in want:
        ms = (20, 30, 40) if quick else (20, 40, 60, 80)
        dxs = dx_list.get("dam_break") or [L_DAM / m for m in ms]
        for dx in dxs:
            add("dam_break", "dam_break", dx=dx)
    if "rising_bubble" in want:
        dxs = dx_list.get("rising_bubble") or ((0.06, 0.05) if quick else (0.05, 0.04, 0.03, 0.02))
        for dx in dxs:
            add("rising_bubble", "rising_bubble", dx=dx)
    return runs


def run_accuracy(run: AccuracyRun) -> dict[str, Any]:
    """Run one accuracy setting; a SolverError is recorded as ``status = 'unstable'``."""
    from .driver import Simulation

    row: dict[str, Any] = {"study": run.study, "label": run.label, **run.settings}
    row["dx"] = float(run.case["dx"])
    wall = 0.0
    t_wall0 = time.perf_counter()
    try:
        with Simulation(run.case) as sim:
            params = sim.resolved
            row.update(n=sim.n, n_fluid=sim.n_fluid)
            if run.study == "still_water":
                geom = still_water_geometry(sim.phase, sim.y, params)
                wall += advance_to(sim, float(run.case["t_end"]), run.threads)
                row["error"] = hydrostatic_error(sim.y, sim.p, sim.phase, params, geom)
                row["error_measure"] = "mean |p - p_exact| / (rho_w g H_w) at t = 2 s"
            elif run.study == "dam_break":
                from .analytic import dam_break_front, koshizuka_oka_front

                ref = koshizuka_oka_front()
                g = float(params["gravity"])
                scale = math.sqrt(2 * g / L_DAM)
                fronts = {}
                for T in ref["T"]:
                    if 0 < T <= 3.0 + 1e-9:
                        wall += advance_to(sim, float(T) / scale, run.threads)
                        frame = {"x": sim.x, "y": sim.y, "phase": sim.phase}
                        fronts[float(T)] = dam_break_front(frame, row["dx"])
                row["error"], _ = front_error(fronts)
                row["error_measure"] = "RMS relative surge-front error, T <= 3 (Koshizuka & Oka)"
            elif run.study == "rising_bubble":
                c0 = _centroid(sim)
                t_end = float(run.case["t_end"])
                wall += advance_to(sim, t_end, run.threads)
                c1 = _centroid(sim)
                shift = (c1[0] - c0[0], c1[1] - c0[1])
                row["error"] = conc_error(sim.x, sim.y, sim.conc, sim.phase, sim.t, params, shift)
                row["centroid_rise_m"] = shift[1]
                row["error_measure"] = f"relative L2 concentration error at t = {t_end:g} s"
            else:  # pragma: no cover
                raise CaseError(f"unknown study {run.study!r}")
            row["steps"] = sim.step
            row["status"] = "ok"
    except SolverError as e:
        row.update(status="unstable", error=None, fail_time=e.time, message=e.message)
    except Sph2pError as e:
        row.update(status="error", error=None, message=str(e))
    row["wall_s"] = wall if wall > 0 else time.perf_counter() - t_wall0
    return row


ACCURACY_COLUMNS = [
    ("study", "case", None),
    ("label", "setting", None),
    ("n", "particles", None),
    ("steps", "steps", None),
    ("wall_s", "wall (s)", ".3g"),
    ("error_pct", "error (%)", ".3g"),
    ("status", "status", None),
]


def paper_comparison(rows: Sequence[dict]) -> list[dict]:
    """For each dx of the paper's Table 1: the cheapest still_water run at that dx with a lower
    error, and the cheapest run at any dx with a lower error (None if there is none)."""
    from .analytic import paper_table1

    ref = paper_table1()
    ok = [r for r in rows if r["study"] == "still_water" and r.get("error") is not None]
    out = []
    for dx, pct in zip(ref["dx"], ref["mean_error_percent"], strict=True):
        same = [r for r in ok if abs(r["dx"] - dx) < 1e-9 and 100 * r["error"] < pct]
        anyd = [r for r in ok if 100 * r["error"] < pct]
        ran = [r for r in ok if abs(r["dx"] - dx) < 1e-9]
        best_same = min(same, key=lambda r: r["wall_s"]) if same else None
        best_any = min(anyd, key=lambda r: r["wall_s"]) if anyd else None
        out.append(
            {
                "dx": float(dx),
                "paper_pct": float(pct),
                "runs_at_dx": len(ran),
                "best_at_dx_pct": min((100 * r["error"] for r in ran), default=None),
                "cheapest_at_dx": best_same["label"]
                if best_same
                else ("none" if ran else "not run"),
                "cheapest_at_dx_wall_s": best_same["wall_s"] if best_same else None,
                "cheapest_at_dx_pct": 100 * best_same["error"] if best_same else None,
                "cheapest_any": best_any["label"] if best_any else "none",
                "cheapest_any_wall_s": best_any["wall_s"] if best_any else None,
                "cheapest_any_pct": 100 * best_any["error"] if best_any else None,
            }
        )
    return out


def _plot_accuracy(rows: Sequence[dict], path: Path) -> None:
    plt = _pyplot()
    studies = list(dict.fromkeys(r["study"] for r in rows))
    fig, axes = plt.subplots(1, len(studies), figsize=(5.2 * len(studies), 4.3), squeeze=False)
    for ax, study in zip(axes[0], studies, strict=True):
        rs = [r for r in rows if r["study"] == study and r.get("error") is not None]
        if study == "still_water":
            markers = {0.1: "v", 0.2: "o", 0.3: "^"}
            for caf in sorted({r.get("c0_air_factor") for r in rs}):
                sub = [r for r in rs if r.get("c0_air_factor") == caf]
                for cfl in sorted({r.get("cfl") for r in sub}):
                    s2 = [r for r in sub if r.get("cfl") == cfl]
                    ax.loglog(
                        [r["wall_s"] for r in s2],
                        [100 * r["error"] for r in s2],
                        markers.get(cfl, "s"),
                        color=f"C{[4.0, 5.0, 8.0].index(caf) if caf in (4.0, 5.0, 8.0) else 3}",
                        label=f"c0_air_factor {caf:g}, cfl {cfl:g}",
                    )
            base = sorted(
                (r for r in rs if r.get("c0_air_factor") == 5.0 and r.get("cfl") == 0.2),
                key=lambda r: r["wall_s"],
            )
            ax.loglog([r["wall_s"] for r in base], [100 * r["error"] for r in base], "C1-", lw=0.8)
            from .analytic import paper_table1

            ref = paper_table1()
            for dx, pct in zip(ref["dx"], ref["mean_error_percent"], strict=True):
                ax.axhline(pct, color="0.6", ls=":", lw=0.8)
                ax.annotate(f"paper dx {dx:g}", (1.0, pct), xycoords=("axes fraction", "data"),
                            ha="right", va="bottom", fontsize=7, color="0.4")  # fmt: skip
            ax.set_ylabel("hydrostatic error at t = 2 s (%)")
        else:
            rs = sorted(rs, key=lambda r: r["wall_s"])
            ax.loglog([r["wall_s"] for r in rs], [100 * r["error"] for r in rs], "o-")
            ax.set_ylabel(
                "RMS front error, T <= 3 (%)" if study == "dam_break" else "L2 error of C (%)"
            )
        for r in rs:
            ax.annotate(f"{r['dx']:.3g}", (r["wall_s"], 100 * r["error"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")  # fmt: skip
        ax.set_xlabel("wall time (s)")
        ax.set_title(f"{study} (labels: dx in m)")
        ax.grid(True, which="both", alpha=0.3)
        if study == "still_water" and rs:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _parse_dx(text: str | None) -> list[float] | None:
    if not text:
        return None
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        vals = []
    if not vals or any(v <= 0 for v in vals):
        raise CaseError(f"--dx {text!r}: expected positive spacings in m, e.g. 0.05,0.04")
    return vals


def _cmd_accuracy(args: argparse.Namespace) -> int:
    out = _outdir(args.output)
    studies = [s.strip() for s in args.cases.split(",")] if args.cases else None
    known = {"still_water", "dam_break", "rising_bubble"}
    if studies and not set(studies) <= known:
        raise CaseError(f"--cases {args.cases!r}: expected some of {', '.join(sorted(known))}")
    dx = _parse_dx(args.dx)
    dx_list = {s: dx for s in (studies or known)} if dx else None
    runs = accuracy_runs(args.quick, studies, dx_list)
    t_start = time.perf_counter()
    print(f"accuracy: {len(runs)} runs, {args.jobs} at a time, 1 thread each")
    rows: list[dict] = [{} for _ in runs]

    def done(k: int, r: dict) -> None:
        r.setdefault("study", runs[k].study)
        r.setdefault("label", runs[k].label)
        if r.get("error") is not None:
            r["error_pct"] = 100 * r["error"]
        rows[k] = r
        err = f"{r['error_pct']:.3g} %" if r.get("error_pct") is not None else r.get("status")
        print(f"  {r['study']:<13} {r['label']:<45} {r.get('wall_s', 0):8.1f} s  {err}")

    run_pool(run_accuracy, runs, args.jobs, on_result=done)
    table = write_table(rows, ACCURACY_COLUMNS, out / "accuracy.csv", None)
    cmp_rows = paper_comparison(rows)
    cmp_cols = [
        ("dx", "dx (m)", "g"),
        ("paper_pct", "paper (%)", ".3g"),
        ("best_at_dx_pct", "best here at dx (%)", ".3g"),
        ("cheapest_at_dx", "cheapest setting at dx that beats it", None),
        ("cheapest_at_dx_wall_s", "wall (s)", ".3g"),
        ("cheapest_any", "cheapest setting at any dx", None),
        ("cheapest_any_wall_s", "wall (s)", ".3g"),
        ("cheapest_any_pct", "error (%)", ".3g"),
    ]
    ctab = write_table(cmp_rows, cmp_cols, out / "accuracy_vs_paper.csv", None)
    note = (
        "The paper's Table 1 does not give the normaliser of its eq. (26); here the error is the "
        "mean over water particles of |p - p_exact| / (rho_w g H_w) at t = 2 s."
    )
    print()
    print(table)
    print("\nstill_water against the paper's Table 1:")
    print(ctab)
    print(note)
    md = ["# sph2p bench accuracy", "", table, "", "## still_water against the paper's Table 1",
          "", ctab, "", note, ""]  # fmt: skip
    (out / "accuracy.md").write_text("\n".join(md), encoding="utf-8")
    if any(r.get("error") is not None for r in rows):
        _plot_accuracy(rows, out / "accuracy.png")
    print(f"\nwrote {out}/accuracy.{{csv,md,png}} in {time.perf_counter() - t_start:.0f} s")
    return 0


# ----------------------------------------------------------------------------- command line


def register(subparsers: Any) -> None:
    """Add ``sph2p bench {throughput,accuracy}`` (called by :mod:`sph2p.cli`)."""
    p = subparsers.add_parser("bench", help="benchmarks: throughput, run time against error")
    sub = p.add_subparsers(dest="bench_command", metavar="BENCH")

    def _help(args: argparse.Namespace) -> int:
        p.print_help(sys.stderr)
        return 2

    p.set_defaults(func=_help)

    t = sub.add_parser("throughput", help="particle-steps/s at 1 and 2 threads against targets")
    t.add_argument("--repeat", type=int, default=None, metavar="K", help="repeats (default 3)")
    t.add_argument("--threads-list", default="1,2", metavar="1,2", help="thread counts")
    t.add_argument("--quick", action="store_true", help="fewer timed steps (~1.5e6 per run)")
    t.add_argument("--steps", type=int, default=None, metavar="N", help="timed steps per run")
    t.add_argument(
        "--cases",
        default=None,
        metavar="A,B",
        help="only these (dam_break, 'dam_break 5k', still_water, rising_bubble)",
    )
    t.add_argument("--scale", action="store_true", help="also a ~1e4 and ~1e6 particle tank")
    t.add_argument("--pysph", action=argparse.BooleanOptionalAction, default=True,
                   help="compare with PySPH's dam_break_2d when PySPH is importable")  # fmt: skip
    t.add_argument("-o", "--output", default="bench_out", metavar="DIR", help="output folder")
    t.set_defaults(func=_cmd_throughput)

    a = sub.add_parser("accuracy", help="run time against error (still tank, dam break, bubble)")
    a.add_argument("--quick", action="store_true", help="coarse spacings only (minutes)")
    a.add_argument("--cases", default=None, metavar="A,B",
                   help="only these studies (still_water, dam_break, rising_bubble)")  # fmt: skip
    a.add_argument("--dx", default=None, metavar="D1,D2", help="spacings (m) instead of the sweep")
    a.add_argument("--jobs", type=int, default=1, metavar="J",
                   help="runs at a time, 1 thread each (default 1: clean timings)")  # fmt: skip
    a.add_argument("-o", "--output", default="bench_out", metavar="DIR", help="output folder")
    a.set_defaults(func=_cmd_accuracy)
