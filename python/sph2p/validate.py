"""Validation of sph2p against analytic solutions, experiments and the paper's tables.

``sph2p validate CASE [--quick | --full] [-o DIR] [--threads N] [--set NAME=VALUE ...]`` runs the
validation of one bundled case and writes into ``DIR/CASE/``: a CSV and a Markdown table per result
(``results.md`` collects them), PNG figures, and the HDF5 outputs of the runs (``runs/``). The
tables are also printed. ``--quick`` (the default) uses coarse resolutions; ``--full`` the paper's.
``--set`` overrides parameters of every run of the validation (after the validation's own
choices, so ``--set dx=0.1`` collapses a resolution sweep to one run).

Validations (``CASE``):

- ``hydrostatic``: single-phase water layer at rest; pressure at t = 1 s against rho g (H - y).
- ``still_water``: the paper's still air-water tank: Table 1 (error against dx at t = 2 s), Table 2
  (the three interface models at t = 0.5 .. 2 s), Fig. 5 (pressure profiles), spurious speeds,
  the interface gap and phase crossings, the error against time.
- ``dam_break``: open-bed dam break, single phase and two-phase: the surge front against
  Koshizuka & Oka (1996) and Martin & Moyce (1952), with and without a best-fit time shift; the
  residual column height.
- ``dam_break_wall``: dam break on a wall (Colagrossi & Landrini 2003 geometry), paper Fig. 11.
- ``rising_bubble``: rising air bubble carrying a diffusing concentration, for D = 1e-2, 1e-3,
  1e-4 m^2/s: rise velocity against Davies & Taylor, concentration against the translating and
  spreading Gaussian, scalar conservation and bounds.

Only post-processing happens here: the physics is the core's. The metric functions
(:func:`hydrostatic_errors`, :func:`interface_check`, :func:`compare_series`, :func:`best_shift`,
:func:`relative_l2`, ...) work on plain arrays and are tested on synthetic data.

Every error measure is defined where it is computed (and in the tables' notes):

- ``E_mean`` = mean over water particles of ``|p - p_exact| / (rho_w g H_w)``.
- ``E_rel`` = mean over water particles with ``p_exact > 0.1 rho_w g H_w`` of
  ``|p - p_exact| / p_exact``.
- ``E_band``, ``E_band_rel``: the same two over the water particles within 3h of the initial
  interface (``E_band_rel`` without the 0.1 threshold: there p_exact >= rho_w g dx/2 > 0).
- ``L_inf`` = max over water particles of ``|p - p_exact| / (rho_w g H_w)``.
- ``bias`` = mean over water particles of ``(p - p_exact) / (rho_w g H_w)``.
- ``E_air`` = mean over air particles of ``|p - p_exact| / (rho_w g H_w)``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time as _time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaseError, SolverError, Sph2pError

__all__ = [
    "CASES",
    "Report",
    "RunRecord",
    "Runner",
    "Table",
    "best_shift",
    "centroid",
    "compare_series",
    "frame_at",
    "hydrostatic_errors",
    "interface_check",
    "layer_depths",
    "lid_gap",
    "main_validate",
    "register",
    "relative_l2",
    "rise_velocity",
    "spurious_speeds",
    "validate",
]

G = 9.81
MODES = ("quick", "full")

# ============================================================================ metrics (pure)


def hydrostatic_errors(
    y: np.ndarray,
    p: np.ndarray,
    phase: np.ndarray,
    *,
    h_water: float,
    h_air: float = 0.0,
    rho_water: float = 1000.0,
    rho_air: float = 1.0,
    g: float = G,
    h: float | None = None,
    band: float = 3.0,
) -> dict[str, float]:
    """Errors of the pressure ``p`` (Pa) at heights ``y`` (m) against the two-layer hydrostatic
    solution (:func:`sph2p.analytic.hydrostatic_pressure`), as fractions (not %).

    ``phase``: 1 water, 2 air (walls, 0, are ignored). ``h``: smoothing length (m) for the
    interface band (water particles with ``h_water - y < band * h``); without it the band entries
    are NaN. Returns ``E_mean``, ``E_rel``, ``L_inf``, ``bias``, ``E_band``, ``E_band_rel``,
    ``L_inf_band``, ``E_air``, ``n_water``, ``n_band``, ``n_air`` (definitions in the module
    docstring).
    """
    from .analytic import hydrostatic_pressure

    y = np.asarray(y, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    phase = np.asarray(phase)
    scale = rho_water * g * h_water
    pe = hydrostatic_pressure(
        y, h_water, h_air, rho_water=rho_water, rho_air=rho_air, g=g, p_top=0.0
    )
    w = phase == 1
    a = phase == 2
    err = np.abs(p - pe)
    out: dict[str, float] = {}
    nan = float("nan")

    def mean(mask: np.ndarray, vals: np.ndarray) -> float:
        return float(np.mean(vals[mask])) if np.any(mask) else nan

    out["E_mean"] = mean(w, err / scale)
    out["L_inf"] = float(np.max(err[w]) / scale) if np.any(w) else nan
    out["bias"] = mean(w, (p - pe) / scale)
    deep = w & (pe > 0.1 * scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = err / np.where(pe > 0, pe, np.nan)
    out["E_rel"] = mean(deep, rel)
    if h is not None and h > 0:
        bmask = w & (h_water - y < band * h)
        out["E_band"] = mean(bmask, err / scale)
        out["E_band_rel"] = mean(bmask & (pe > 0), rel)
        out["L_inf_band"] = float(np.max(err[bmask]) / scale) if np.any(bmask) else nan
        out["n_band"] = int(np.count_nonzero(bmask))
    else:
        out["E_band"] = out["E_band_rel"] = out["L_inf_band"] = nan
        out["n_band"] = 0
    out["E_air"] = mean(a, err / scale)
    out["n_water"] = int(np.count_nonzero(w))
    out["n_air"] = int(np.count_nonzero(a))
    return out


def spurious_speeds(u: np.ndarray, v: np.ndarray, phase: np.ndarray) -> dict[str, float]:
    """Largest speed (m/s) per phase: ``{'water': ..., 'air': ...}`` (NaN for an absent phase)."""
    s = np.hypot(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    phase = np.asarray(phase)
    out = {}
    for name, k in (("water", 1), ("air", 2)):
        m = phase == k
        out[name] = float(s[m].max()) if np.any(m) else float("nan")
    return out


def interface_check(
    y: np.ndarray, phase: np.ndarray, *, y_interface: float, dx: float, margin: float = 2.0
) -> dict[str, float]:
    """Gap at a flat interface and phase crossings.

    ``gap`` = min y of air - max y of water (m; negative when the phases overlap in height),
    ``gap_dx`` = gap / dx, ``water_above`` = water particles above ``y_interface + margin dx``,
    ``air_below`` = air particles below ``y_interface - margin dx``.
    """
    y = np.asarray(y, dtype=np.float64)
    phase = np.asarray(phase)
    yw, ya = y[phase == 1], y[phase == 2]
    gap = float(ya.min() - yw.max()) if yw.size and ya.size else float("nan")
    return {
        "gap": gap,
        "gap_dx": gap / dx,
        "water_above": int(np.count_nonzero(yw > y_interface + margin * dx)),
        "air_below": int(np.count_nonzero(ya < y_interface - margin * dx)),
    }


def lid_gap(
    x: np.ndarray, y: np.ndarray, phase: np.ndarray, *, top: float, dx: float, width: float = 2.0
) -> float:
    """Largest empty height under a lid at ``top`` (in dx): the fluid is binned in columns
    ``width * dx`` wide (between its leftmost and rightmost particle; columns with less than half
    the median particle count, e.g. a few particles in a slot by a wall, are left out) and the
    largest ``(top - max y of the fluid in a column) / dx`` is returned.

    About 0.5 on the initial lattice; growing means the fluid (air) has pulled away from the lid
    somewhere, leaving a void the walls cannot fill.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    fl = np.asarray(phase) > 0
    if not np.any(fl):
        return float("nan")
    xf, yf = x[fl], y[fl]
    w = width * dx
    k = np.floor((xf - xf.min()) / w).astype(np.int64)
    ymax = np.full(int(k.max()) + 1, -np.inf)
    np.maximum.at(ymax, k, yf)
    count = np.bincount(k, minlength=ymax.size)
    full = count >= 0.5 * np.median(count[count > 0])  # leave out thin edge columns
    return float((top - ymax[full].min()) / dx)


def centroid(
    x: np.ndarray, y: np.ndarray, phase: np.ndarray, which: int = 2
) -> tuple[float, float]:
    """Mean position of the particles of one phase (default air: the bubble's centroid), m.

    Every fluid particle carries the same nominal volume dx^2, so the mean is the area centroid.
    """
    m = np.asarray(phase) == which
    if not np.any(m):
        return float("nan"), float("nan")
    return float(np.mean(np.asarray(x)[m])), float(np.mean(np.asarray(y)[m]))


def rise_velocity(t: np.ndarray, yc: np.ndarray, t_min: float = 0.1) -> float:
    """Mean rise velocity (m/s): slope of the least-squares line through ``yc(t)`` for t >= t_min
    (the start-up acceleration, about w/g, is left out). NaN with fewer than two points."""
    t = np.asarray(t, dtype=np.float64)
    yc = np.asarray(yc, dtype=np.float64)
    m = (t >= t_min - 1e-9) & np.isfinite(yc)
    if np.count_nonzero(m) < 2:
        return float("nan")
    return float(np.polyfit(t[m], yc[m], 1)[0])


def relative_l2(c: np.ndarray, c_ref: np.ndarray) -> float:
    """Relative L2 error ``sqrt(sum (c - c_ref)^2 / sum c_ref^2)`` (NaN if c_ref is all zero)."""
    c = np.asarray(c, dtype=np.float64)
    c_ref = np.asarray(c_ref, dtype=np.float64)
    den = float(np.sum(c_ref**2))
    return math.sqrt(float(np.sum((c - c_ref) ** 2)) / den) if den > 0 else float("nan")


def _interp_shifted(
    t_sim: np.ndarray, z_sim: np.ndarray, t_query: np.ndarray, shift: float
) -> np.ndarray:
    """``z_sim`` at ``t_query - shift``: z_sim[0] before the start, NaN past the end."""
    tq = np.asarray(t_query, dtype=np.float64) - shift
    z = np.interp(tq, t_sim, z_sim)
    z = np.where(tq < t_sim[0], z_sim[0], z)
    return np.where(tq > t_sim[-1] * (1 + 1e-9) + 1e-12, np.nan, z)


def compare_series(
    t_sim: np.ndarray,
    z_sim: np.ndarray,
    t_exp: np.ndarray,
    z_exp: np.ndarray,
    *,
    t_max: float | None = None,
    shift: float = 0.0,
) -> dict[str, Any]:
    """Compare a simulated series with measured points.

    The simulation is read at ``t_exp - shift`` (linear interpolation; ``shift > 0`` delays the
    simulation, as a gate-opening delay of the experiment would). Points with ``t_exp <= 0``, past
    ``t_max`` or past the simulation's end are left out of the statistics. Returns the per-point
    arrays ``t``, ``exp``, ``sim``, ``diff`` (= sim - exp), ``rel`` (= diff / exp), ``used``
    (bool) and the statistics over the used points: ``n``, ``rms_rel``, ``max_rel`` (largest
    |rel|), ``rms_abs`` (as fractions of the measured values / in the data's units).
    """
    t_sim = np.asarray(t_sim, dtype=np.float64)
    z_sim = np.asarray(z_sim, dtype=np.float64)
    te = np.asarray(t_exp, dtype=np.float64)
    ze = np.asarray(z_exp, dtype=np.float64)
    ok = np.isfinite(z_sim)
    sim = (
        _interp_shifted(t_sim[ok], z_sim[ok], te, shift) if np.any(ok) else np.full_like(te, np.nan)
    )
    diff = sim - ze
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = diff / ze
    used = (te > 0) & np.isfinite(sim)
    if t_max is not None:
        used &= te <= t_max + 1e-12
    n = int(np.count_nonzero(used))
    nan = float("nan")
    return {
        "t": te,
        "exp": ze,
        "sim": sim,
        "diff": diff,
        "rel": rel,
        "used": used,
        "n": n,
        "rms_rel": float(np.sqrt(np.mean(rel[used] ** 2))) if n else nan,
        "max_rel": float(np.max(np.abs(rel[used]))) if n else nan,
        "rms_abs": float(np.sqrt(np.mean(diff[used] ** 2))) if n else nan,
        "shift": float(shift),
    }


def best_shift(
    t_sim: np.ndarray,
    z_sim: np.ndarray,
    t_exp: np.ndarray,
    z_exp: np.ndarray,
    *,
    t_max: float | None = None,
    bounds: tuple[float, float] = (-0.5, 1.0),
    step: float = 0.002,
) -> float:
    """The time shift (in the units of t) that minimises the RMS relative difference of
    :func:`compare_series`, searched on a grid of ``step`` within ``bounds``. A shift must keep
    every point that is compared without a shift (so the fit cannot improve by dropping points); NaN
    when no point is compared."""
    want = compare_series(t_sim, z_sim, t_exp, z_exp, t_max=t_max)["used"]
    if not np.any(want):
        return float("nan")
    best, best_val = 0.0, math.inf
    for s in np.arange(bounds[0], bounds[1] + 0.5 * step, step):
        r = compare_series(t_sim, z_sim, t_exp, z_exp, t_max=t_max, shift=float(s))
        if r["n"] == 0 or np.any(want & ~r["used"]):
            continue
        if r["rms_rel"] < best_val - 1e-15:
            best, best_val = float(s), r["rms_rel"]
    return round(best, 6)


def frame_at(times: np.ndarray, t: float, tol: float) -> int | None:
    """Index of the frame nearest time ``t`` if it lies within ``tol``, else None."""
    times = np.asarray(times)
    if times.size == 0:
        return None
    k = int(np.argmin(np.abs(times - t)))
    return k if abs(times[k] - t) <= tol else None


# ============================================================================ tables and reports


def _fmt(v: Any, digits: int = 4) -> str:
    """A table cell: floats to ``digits`` significant digits, NaN/None as an em dash."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return "—"
        if abs(v) < 1e-10:
            return "0"
        if 1e-3 <= abs(v) < 1e5:
            s = f"{v:.{digits}g}"
        else:
            s = f"{v:.{max(digits - 1, 1)}e}"
        return s
    return str(v)


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(float(v)) else ""
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


@dataclass
class Table:
    """A result table: ``name`` (file stem), ``title``, ``columns``, ``rows``, ``note``."""

    name: str
    title: str
    columns: list[str]
    rows: list[list[Any]] = field(default_factory=list)
    note: str = ""

    def add(self, *row: Any) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"table {self.name}: {len(row)} cells for {len(self.columns)} columns")
        self.rows.append(list(row))

    def markdown(self) -> str:
        """The table as GitHub Markdown (title in bold, note below)."""
        lines = [f"**{self.title}**", ""]
        lines.append("| " + " | ".join(self.columns) + " |")
        lines.append("|" + "|".join("---" for _ in self.columns) + "|")
        for r in self.rows:
            lines.append("| " + " | ".join(_fmt(v) for v in r) + " |")
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines)

    def write_csv(self, path: Path) -> Path:
        with open(path, "w", newline="", encoding="utf-8") as f:
            wr = csv.writer(f)
            wr.writerow(self.columns)
            for r in self.rows:
                wr.writerow([_csv_cell(v) for v in r])
        return path

    def column(self, name: str) -> list[Any]:
        k = self.columns.index(name)
        return [r[k] for r in self.rows]


@dataclass
class RunRecord:
    """One simulation of a validation."""

    label: str
    case: str
    params: dict[str, Any]
    """The parameters this run changed from the bundled case."""
    n_particles: int = 0
    n_fluid: int = 0
    n_steps: int = 0
    wall_s: float = 0.0
    t_end: float = 0.0
    t_reached: float = 0.0
    output: str = ""
    reused: bool = False
    failed: str | None = None

    @property
    def particle_steps_per_s(self) -> float:
        return self.n_particles * self.n_steps / self.wall_s if self.wall_s > 0 else float("nan")


@dataclass
class Comparison:
    """One result next to its reference, for the report's summary."""

    quantity: str
    sph2p: str
    reference: str
    verdict: str


@dataclass
class Report:
    """What one validation produced (tables, figures, notes, comparisons, runs)."""

    case: str
    mode: str
    outdir: Path
    title: str = ""
    intro: str = ""
    tables: list[Table] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    """(file name inside outdir, caption)."""
    notes: list[str] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    runs: list[RunRecord] = field(default_factory=list)
    wall_s: float = 0.0
    error: str | None = None
    """Set when the validation itself stopped (a run failed beyond use, a bug)."""

    @property
    def failures(self) -> list[RunRecord]:
        return [r for r in self.runs if r.failed]

    def table(self, name: str) -> Table:
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    def compare(self, quantity: str, sph2p: str, reference: str, verdict: str) -> None:
        self.comparisons.append(Comparison(quantity, sph2p, reference, verdict))

    def markdown(self, fig_prefix: str = "", level: int = 1) -> str:
        """The report as Markdown; figure links are ``fig_prefix + file``."""
        h = "#" * level
        out = [f"{h} {self.title or self.case} ({self.mode})", ""]
        if self.intro:
            out += [self.intro, ""]
        if self.error:
            out += [f"**The validation stopped: {self.error}**", ""]
        for r in self.failures:
            out += [f"**Run {r.label} failed at t = {r.t_reached:.4g} s: {r.failed}**", ""]
        if self.comparisons:
            out += [f"{h}# Against the references", ""]
            out += ["| quantity | sph2p | reference | verdict |", "|---|---|---|---|"]
            for c in self.comparisons:
                out.append(f"| {c.quantity} | {c.sph2p} | {c.reference} | {c.verdict} |")
            out.append("")
        for t in self.tables:
            out += [t.markdown(), ""]
        for fname, caption in self.figures:
            out += [f"![{caption}]({fig_prefix}{fname})", "", f"*{caption}*", ""]
        if self.notes:
            out += [f"{h}# Notes", ""]
            out += [f"- {n}" for n in self.notes]
            out.append("")
        if self.runs:
            out += [f"{h}# Runs", "", _runs_table(self.runs).markdown(), ""]
        return "\n".join(out)

    def write(self) -> Path:
        """Write every table as CSV and Markdown, and ``results.md``; returns its path."""
        self.outdir.mkdir(parents=True, exist_ok=True)
        for t in self.tables:
            t.write_csv(self.outdir / f"{t.name}.csv")
            (self.outdir / f"{t.name}.md").write_text(t.markdown() + "\n", encoding="utf-8")
        _runs_table(self.runs).write_csv(self.outdir / "runs.csv")
        path = self.outdir / "results.md"
        path.write_text(self.markdown(), encoding="utf-8")
        return path


def _runs_table(runs: Sequence[RunRecord]) -> Table:
    t = Table(
        "runs",
        "Runs",
        [
            "run",
            "changed parameters",
            "particles",
            "steps",
            "t reached (s)",
            "wall (s)",
            "particle-steps/s",
            "status",
        ],
    )
    for r in runs:
        changed = ", ".join(f"{k}={_fmt(v)}" for k, v in r.params.items() if k != "name")
        status = "failed" if r.failed else ("reused" if r.reused else "ok")
        t.add(
            r.label,
            changed,
            r.n_particles,
            r.n_steps,
            r.t_reached,
            r.wall_s,
            r.particle_steps_per_s,
            status,
        )
    return t


# ============================================================================ running


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class Runner:
    """Runs the simulations of a validation: output files in ``outdir/runs/LABEL.h5``.

    ``overrides`` (``'NAME=VALUE'`` strings) are applied to every case after the validation's own
    parameters. Two runs with the same parameters are made once. With ``reuse`` an existing
    complete output of the same parameters (and the same build of the core) is read instead of
    running again. A run that fails keeps its frames up to the failure; the failure is recorded
    and the validation goes on with what there is.
    """

    def __init__(
        self,
        outdir: str | os.PathLike,
        *,
        threads: int = 0,
        progress: bool | None = None,
        overrides: Sequence[str] = (),
        reuse: bool = False,
        quiet: bool = False,
    ):
        self.outdir = Path(outdir)
        self.threads = int(threads)
        self.progress = sys.stderr.isatty() if progress is None else bool(progress)
        self.overrides = list(overrides)
        self.reuse = reuse
        self.quiet = quiet
        self.records: list[RunRecord] = []
        self._done: dict[str, tuple[RunRecord, Any]] = {}

    def case(self, name: str, **params: Any):
        """The bundled case ``name`` with ``params`` and then the overrides applied."""
        from .case import Case

        case = Case.load(name)
        if params:
            case.set(**params)
        if self.overrides:
            case.set(*self.overrides)
        return case

    @staticmethod
    def key(case) -> str:
        p = case.params
        p.pop("name", None)
        return json.dumps(p, sort_keys=True)

    @staticmethod
    def core_id() -> str:
        """Identity of the compiled core (file size and modification time): ``--reuse`` only
        reads outputs made by the same build."""
        try:
            from . import _core  # type: ignore[attr-defined]

            st = os.stat(_core.__file__)
            return f"{st.st_size}-{st.st_mtime_ns}"
        except (ImportError, OSError, AttributeError, TypeError):
            return "unknown"

    def run(self, case, label: str):
        """Run ``case`` (or reuse it); returns ``(record, result)`` (result None if no frame)."""
        from .driver import Simulation
        from .io import open_result

        key = self.key(case)
        if key in self._done:
            return self._done[key]
        rundir = self.outdir / "runs"
        rundir.mkdir(parents=True, exist_ok=True)
        path = rundir / f"{label}.h5"
        side = rundir / f"{label}.case.json"
        changed = {k: v for k, v in case.overrides.items()}
        rec = RunRecord(
            label=label,
            case=case.name,
            params=changed,
            output=str(path),
            t_end=float(case["t_end"]),
        )
        result = None
        if self.reuse and path.is_file() and side.is_file():
            try:
                stored = json.loads(side.read_text(encoding="utf-8"))
                if stored.get("key") == key and stored.get("core") == self.core_id():
                    result = open_result(path)
                    if result.failed or not len(result) or result.times[-1] < case["t_end"] - 1e-9:
                        result = None
                    else:
                        rec.reused = True
                        rec.n_particles = result.n_particles
                        rec.n_steps = int(stored.get("steps", result.steps[-1]))
                        rec.wall_s = float(stored.get("wall_s", 0.0))
                        rec.n_fluid = int(stored.get("n_fluid", 0))
                        rec.t_reached = float(result.times[-1])
            except (Sph2pError, ValueError, OSError):
                result = None
        if result is None:
            for p in (path, path.with_suffix(".xmf"), side):
                if p.exists():
                    p.unlink()
            case = case.copy().set(name=label[:64])
            t0 = _time.perf_counter()
            with Simulation(case) as sim:
                rec.n_particles, rec.n_fluid = sim.n, sim.n_fluid
                if not self.quiet:
                    what = ", ".join(f"{k}={_fmt(v)}" for k, v in changed.items() if k != "name")
                    _log(
                        f"  run {label}: {sim.n} particles ({sim.n_fluid} fluid), "
                        f"t_end = {case['t_end']:g} s" + (f"  [{what}]" if what else "")
                    )
                try:
                    stats = sim.run(path, progress=self.progress, threads=self.threads)
                    rec.n_steps, rec.wall_s, rec.t_reached = (
                        stats.n_steps,
                        stats.wall_s,
                        stats.t_end,
                    )
                except SolverError as e:
                    rec.failed = e.message if hasattr(e, "message") else str(e)
                    rec.n_steps = sim.step
                    rec.t_reached = sim.t
                    rec.wall_s = _time.perf_counter() - t0
                    _log(f"  run {label} FAILED at t = {sim.t:.4g} s: {rec.failed}")
            if not rec.failed:
                side.write_text(
                    json.dumps(
                        {
                            "key": key,
                            "core": self.core_id(),
                            "steps": rec.n_steps,
                            "wall_s": rec.wall_s,
                            "n_fluid": rec.n_fluid,
                        }
                    ),
                    encoding="utf-8",
                )
                if not self.quiet:
                    _log(f"  run {label}: done, {rec.n_steps} steps in {rec.wall_s:.1f} s")
            try:
                result = open_result(path) if path.is_file() else None
                if result is not None and not len(result):
                    result = None
            except Sph2pError:
                result = None
        self.records.append(rec)
        self._done[key] = (rec, result)
        return rec, result


# ============================================================================ helpers


def _fig(figsize=(7.0, 5.0)):
    from .plots import _figure

    return _figure(figsize)


def _save(fig, report: Report, fname: str, caption: str) -> None:
    from .plots import save

    report.outdir.mkdir(parents=True, exist_ok=True)
    save(fig, report.outdir / fname)
    report.figures.append((fname, caption))


def _field_panel(
    ax,
    frame,
    dx: float,
    window: tuple[float, float, float, float],
    *,
    field: str = "phase",
    vmin: float | None = None,
    vmax: float | None = None,
    cmap: str = "viridis",
    title: str = "",
):
    """Particles inside ``window`` = (x0, x1, y0, y1), markers sized to the window (so a zoomed
    view has no gaps); ``field`` 'phase' (water blue, air pink, walls grey) or a frame field.
    Returns the scatter of the fluid (for a colour bar) or None."""
    from .plots import PHASE_COLOURS

    x0, x1, y0, y1 = window
    x, y, ph = frame.x, frame.y, frame.phase
    pad = 2 * dx
    sel = (x >= x0 - pad) & (x <= x1 + pad) & (y >= y0 - pad) & (y <= y1 + pad)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    fig = ax.figure
    bbox = ax.get_position()
    ppu = min(
        fig.get_figwidth() * bbox.width * 72.0 / (x1 - x0),
        fig.get_figheight() * bbox.height * 72.0 / (y1 - y0),
    )
    s_fl = max((0.75 * dx * ppu) ** 2, 0.05)
    s_w = max((0.4 * dx * ppu) ** 2, 0.05)
    wall = sel & (ph == 0)
    ax.scatter(x[wall], y[wall], c=PHASE_COLOURS[0], s=s_w, linewidths=0)
    sc = None
    if field == "phase":
        for k in (2, 1):
            m = sel & (ph == k)
            ax.scatter(x[m], y[m], c=PHASE_COLOURS[k], s=s_fl, linewidths=0)
    else:
        m = sel & (ph > 0)
        sc = ax.scatter(
            x[m],
            y[m],
            c=np.asarray(frame[field])[m],
            s=s_fl,
            linewidths=0,
            cmap=cmap,
            vmin=vmin,
            vmax=vmax,
        )
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize="medium")
    return sc


def _pct(v: float) -> float:
    return 100.0 * v if v is not None and math.isfinite(v) else float("nan")


def layer_depths(y: np.ndarray, phase: np.ndarray, dx: float) -> tuple[float, float]:
    """(H_w, H_a) of a layered tank at rest from its initial particles: H_w = top water particle +
    dx/2 (the core's h_ref), H_a = top air particle + dx/2 - H_w (0 without air).

    These are the layers the lattice actually holds: sites sit at (j - 1/2) dx, so the nominal
    0.5 m becomes 0.51 m at dx = 0.03 and 0.48 m at dx = 0.04.
    """
    y = np.asarray(y, dtype=np.float64)
    phase = np.asarray(phase)
    yw, ya = y[phase == 1], y[phase == 2]
    if not yw.size:
        raise CaseError("the run has no water particle: no water depth")
    hw = float(yw.max()) + 0.5 * dx
    return hw, (float(ya.max()) + 0.5 * dx - hw) if ya.size else 0.0


def _frame_tol(res) -> float:
    dt_out = float(res.case.get("dt_out", 0.05))
    return 0.51 * dt_out + 1e-9


def _verdict_lower(ours: float, ref: float, tol: float = 0.05) -> str:
    """'better' / 'worse' / 'same' for an error (lower is better), 'same' within a relative tol."""
    if not (math.isfinite(ours) and math.isfinite(ref)):
        return "no comparison"
    if abs(ours - ref) <= tol * abs(ref):
        return "about the same"
    return "better (lower)" if ours < ref else "worse (higher)"


def _label_num(v: float) -> str:
    return f"{v:g}".replace("-", "m")


def _unique(runner: Runner, items: Iterable[tuple[str, Any]]) -> list[tuple[str, Any]]:
    """Drop the runs whose parameters repeat an earlier one (e.g. after ``--set dx=...``)."""
    seen: set[str] = set()
    out = []
    for label, case in items:
        k = runner.key(case)
        if k not in seen:
            seen.add(k)
            out.append((label, case))
    return out


def _hydro_params(res) -> dict[str, Any]:
    """Parameters of :func:`hydrostatic_errors` for a run (layer depths from its first frame)."""
    cache = res.__dict__.setdefault("_sph2p_validate_hp", {})
    if "hp" not in cache:
        cp = res.case
        fr = res.frame(0)
        hw, ha = layer_depths(fr.y, fr.phase, float(cp["dx"]))
        cache["hp"] = {
            "h_water": hw,
            "h_air": ha,
            "rho_water": float(cp["rho0_water"]),
            "rho_air": float(cp["rho0_air"]),
            "g": float(cp["gravity"]),
            "h": float(cp["h_over_dx"]) * float(cp["dx"]),
        }
    return dict(cache["hp"])


def _errors_of(frame, hp: Mapping[str, Any]) -> dict[str, float]:
    return hydrostatic_errors(frame.y, frame.p, frame.phase, **hp)


def _pressure_panel(ax, frame, hp: Mapping[str, Any], title: str, ylim=None) -> None:
    """p against y: water and air particles (dots) and the exact two-layer solution (line)."""
    from .analytic import hydrostatic_pressure

    y, p, ph = frame.y, frame.p, frame.phase
    for k, colour, name in ((1, "#1f77b4", "water (SPH)"), (2, "#d62728", "air (SPH)")):
        m = ph == k
        if np.any(m):
            ax.plot(p[m], y[m], ".", ms=2.5, color=colour, alpha=0.5, label=name)
    top = hp["h_water"] + hp["h_air"]
    yy = np.linspace(0.0, top, 400)
    pe = hydrostatic_pressure(
        yy, hp["h_water"], hp["h_air"], rho_water=hp["rho_water"], rho_air=hp["rho_air"], g=hp["g"]
    )
    ax.plot(pe, yy, "k-", lw=1.2, label="exact")
    if ylim is not None:
        ax.set_ylim(*ylim)
        sel = (y >= ylim[0]) & (y <= ylim[1]) & (ph > 0)
        if np.any(sel):
            lo, hi = float(p[sel].min()), float(p[sel].max())
            pad = 0.05 * (hi - lo + 1.0)
            ax.set_xlim(lo - pad, hi + pad)
    ax.set_xlabel("p (Pa)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize="medium")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper right")


def _series(
    res, fn: Callable[[Any], Mapping[str, float]]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Apply ``fn(frame) -> {name: value}`` to every frame; returns times and arrays per name."""
    rows = [fn(fr) for fr in res]
    keys = rows[0].keys() if rows else []
    return np.asarray(res.times, dtype=np.float64), {
        k: np.array([r[k] for r in rows], dtype=np.float64) for k in keys
    }


# ============================================================================ 1. hydrostatic

RES = {
    "hydrostatic": {"quick": (0.04, 0.02), "full": (0.02, 0.01)},
    "still_water_table1": {"quick": (0.05, 0.04, 0.03), "full": (0.03, 0.02, 0.01, 0.008)},
    "still_water_table2": {"quick": 0.04, "full": 0.01},
    "dam_break_single": {"quick": (20,), "full": (40, 80)},  # L/dx
    "dam_break_air": {"quick": (15,), "full": (40,)},
    "dam_break_wall": {"quick": 0.05, "full": 0.02},
    "rising_bubble": {"quick": 0.04, "full": 0.02},
}
"""Resolutions per validation and mode (m, or L/dx for the dam break)."""


def validate_hydrostatic(runner: Runner, mode: str) -> Report:
    """Single-phase water layer at rest: pressure at t_end (1 s) against rho g (H - y)."""
    rep = Report("hydrostatic", mode, runner.outdir, title="Hydrostatic water layer (single phase)")
    rep.intro = (
        "A closed 1 m square tank, lower half water, no air, at rest. The pressure at t = 1 s is "
        "compared with the exact p = rho_w g (H - y), H = 0.5 m nominally; H is the depth the "
        "lattice holds (top water particle + dx/2, the core's h_ref: 0.48 m at dx = 0.04, whose "
        "sites do not fill 0.5 m). The paper has no single-phase "
        "case: this is a sanity check of the core, walls and equation of state. E_mean = mean over "
        "water particles of |p - p_exact| / (rho_w g H); E_rel = mean of |p - p_exact| / p_exact "
        "over water with p_exact > 0.1 rho_w g H; L_inf = max |p - p_exact| / (rho_w g H); bias = "
        "mean (p - p_exact) / (rho_w g H)."
    )
    items = _unique(
        runner,
        [
            (f"hydrostatic_dx{dx:g}", runner.case("hydrostatic", dx=dx))
            for dx in RES["hydrostatic"][mode]
        ],
    )
    tab = Table(
        "hydrostatic_errors",
        "Hydrostatic pressure error at the last frame (t = 1 s)",
        [
            "dx (m)",
            "H_w (m)",
            "particles",
            "t (s)",
            "E_mean (%)",
            "E_rel (%)",
            "L_inf (%)",
            "bias (%)",
            "max speed (m/s)",
        ],
    )
    done = []
    for label, case in items:
        rec, res = runner.run(case, label)
        if res is None:
            tab.add(case["dx"], None, rec.n_particles, None, None, None, None, None, None)
            continue
        hp = _hydro_params(res)
        fr = res.last()
        e = _errors_of(fr, hp)
        sp = spurious_speeds(fr.u, fr.v, fr.phase)
        tab.add(
            res.case["dx"],
            hp["h_water"],
            res.n_particles,
            fr.time,
            _pct(e["E_mean"]),
            _pct(e["E_rel"]),
            _pct(e["L_inf"]),
            _pct(e["bias"]),
            sp["water"],
        )
        t, s = _series(res, lambda f, hp=hp: _errors_of(f, hp))
        done.append((label, res, hp, fr, t, s))
    rep.tables.append(tab)
    if done:
        fig = _fig((4.2 * len(done) + 0.5, 4.5))
        axes = fig.subplots(1, len(done), squeeze=False)[0]
        for ax, (_label, res, hp, fr, _t, _s) in zip(axes, done, strict=True):
            _pressure_panel(
                ax,
                fr,
                hp,
                f"dx = {res.case['dx']:g} m, t = {fr.time:.3g} s",
                ylim=(0.0, hp["h_water"] + 0.05),
            )
        _save(
            fig,
            rep,
            "pressure_profile.png",
            "Pressure against height at the last frame, SPH "
            "(dots) and exact (line), per resolution.",
        )
        fig = _fig((6.5, 4.2))
        ax = fig.add_subplot()
        for _label, res, _hp, _fr, t, s in done:
            ax.plot(t, 100 * s["E_mean"], "-o", ms=3, label=f"dx = {res.case['dx']:g} m")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("E_mean (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
        _save(fig, rep, "error_vs_time.png", "E_mean against time.")
        finest = done[-1]
        e = _errors_of(finest[3], finest[2])
        rep.compare(
            f"hydrostatic E_mean at dx = {finest[1].case['dx']:g} m, t = 1 s",
            f"{_pct(e['E_mean']):.3g} %",
            "exact solution (no paper value)",
            "converges"
            if len(done) < 2 or e["E_mean"] <= _errors_of(done[0][3], done[0][2])["E_mean"]
            else "does not converge with dx",
        )
    return rep


# ============================================================================ 2. still water

MODELS = ("grenier", "surface_tension", "both")
TABLE2_TIMES = (0.5, 1.0, 1.5, 2.0)


def _interface_series(res, y_int: float, dx: float):
    top = float(res.case["tank_height"])

    def fn(fr):
        ic = interface_check(fr.y, fr.phase, y_interface=y_int, dx=dx)
        sp = spurious_speeds(fr.u, fr.v, fr.phase)
        lid = lid_gap(fr.x, fr.y, fr.phase, top=top, dx=dx)
        return {**ic, "speed_water": sp["water"], "speed_air": sp["air"], "lid_gap": lid}

    return _series(res, fn)


def validate_still_water(runner: Runner, mode: str) -> Report:
    """The paper's still air-water tank: Tables 1-2, Fig. 5, spurious speeds, interface."""
    from .analytic import paper_table1, paper_table2

    rep = Report("still_water", mode, runner.outdir, title="Still air-water tank (paper §3.1)")
    rep.intro = (
        "Closed 1 m square tank, lower half water (H_w = 0.5 m), upper half air (H_a = 0.5 m), at "
        "rest. Exact: water p = rho_a g H_a + rho_w g (H_w - y), air p = rho_a g (H_w + H_a - y). "
        "Measures (all in % of the stated normaliser): **E_mean** = mean over water particles of "
        "|p - p_exact| / (rho_w g H_w) (primary); **E_rel** = mean over water particles with "
        "p_exact > 0.1 rho_w g H_w of |p - p_exact| / p_exact; **E_band** / **E_band_rel** = the "
        "same over the water particles within 3h of the initial interface y = 0.5 m (E_band_rel "
        "without the 0.1 threshold); **L_inf** = max over water of |p - p_exact| / (rho_w g H_w); "
        "**bias** = mean (p - p_exact) / (rho_w g H_w); **E_air** = mean over air of |p - p_exact| "
        "/ (rho_w g H_w). H_w and H_a are the layers the lattice holds (top particle of each "
        "phase at t = 0 + dx/2; the core's h_ref): 0.51 m at dx = 0.03, since the sites sit at "
        "(j - 1/2) dx. The paper's eq. (26) normaliser is lost (paper.md §3.1), so no measure "
        "here is certainly the paper's; E_mean is the one its Table 1 size (1-2 %) suggests."
    )
    t1_dx = RES["still_water_table1"][mode]
    t2_dx = RES["still_water_table2"][mode]
    items1 = _unique(
        runner,
        [
            (
                f"still_water_dx{dx:g}_both",
                runner.case("still_water", dx=dx, interface_model="both"),
            )
            for dx in t1_dx
        ],
    )
    items2 = [
        (f"still_water_dx{t2_dx:g}_{m}", runner.case("still_water", dx=t2_dx, interface_model=m))
        for m in MODELS
    ]
    items2 = _unique(runner, items2)
    # Cheapest first; a Table 2 run that repeats a Table 1 run is made once.
    allruns = {}
    for label, case in sorted(items1 + items2, key=lambda it: -it[1]["dx"]):
        rec, res = runner.run(case, label)
        allruns[runner.key(case)] = (label, case, rec, res)

    def get(case):
        return allruns[runner.key(case)]

    paper1 = paper_table1()
    paper2 = paper_table2()

    def paper1_at(dx: float) -> float:
        for d, e in zip(paper1["dx"], paper1["mean_error_percent"], strict=True):
            if math.isclose(float(d), dx, rel_tol=1e-6):
                return float(e)
        return float("nan")

    # ---- Table 1
    tab1 = Table(
        "table1_error_vs_dx",
        "Table 1: hydrostatic error at t = 2 s against dx (interface_model = both)",
        [
            "dx (m)",
            "H_w (m)",
            "particles",
            "t (s)",
            "E_mean (%)",
            "E_rel (%)",
            "E_band (%)",
            "E_band_rel (%)",
            "L_inf (%)",
            "bias (%)",
            "E_air (%)",
            "paper (%)",
        ],
    )
    conv = []
    for _label, case in items1:
        _, _, rec, res = get(case)
        dx = float(case["dx"])
        k = None if res is None else frame_at(res.times, 2.0, _frame_tol(res))
        if res is not None and k is None:
            k = len(res) - 1  # t_end overridden below 2 s: the last frame, its time shown
        if res is None:
            tab1.add(dx, None, rec.n_particles, None, *([None] * 7), paper1_at(dx))
            continue
        fr = res.frame(k)
        e = _errors_of(fr, _hydro_params(res))
        tab1.add(
            dx,
            _hydro_params(res)["h_water"],
            res.n_particles,
            fr.time,
            *(
                _pct(e[n])
                for n in ("E_mean", "E_rel", "E_band", "E_band_rel", "L_inf", "bias", "E_air")
            ),
            paper1_at(dx),
        )
        conv.append((dx, e, res, fr))
        pv = paper1_at(dx)
        if math.isfinite(pv):
            rep.compare(
                f"Table 1, dx = {dx:g} m, t = {fr.time:.3g} s: E_mean",
                f"{_pct(e['E_mean']):.3g} % (E_rel {_pct(e['E_rel']):.3g} %)",
                f"paper {pv:.3g} %",
                _verdict_lower(_pct(e["E_mean"]), pv),
            )
    tab1.note = (
        "paper (%): the paper's Table 1 (measure eq. 26, normaliser not recoverable); "
        "— where the paper has no run at that dx."
    )
    rep.tables.append(tab1)

    # ---- Table 2
    tab2 = Table(
        "table2_models",
        f"Table 2: the three interface models at dx = {t2_dx:g} m (paper: dx = 0.01 m)",
        ["model", "measure", *(f"t = {t:g} s" for t in TABLE2_TIMES)],
    )
    model_err_t2: dict[str, float] = {}
    for model in MODELS:
        case = runner.case("still_water", dx=t2_dx, interface_model=model)
        _, _, rec, res = get(case)
        vals = {"E_mean (%)": [], "E_rel (%)": [], "E_band (%)": []}
        for t in TABLE2_TIMES:
            k = None if res is None else frame_at(res.times, t, _frame_tol(res))
            if k is None:
                for v in vals.values():
                    v.append(None)
                continue
            e = _errors_of(res.frame(k), _hydro_params(res))
            vals["E_mean (%)"].append(_pct(e["E_mean"]))
            vals["E_rel (%)"].append(_pct(e["E_rel"]))
            vals["E_band (%)"].append(_pct(e["E_band"]))
        for name, v in vals.items():
            tab2.add(model, f"sph2p {name}", *v)
        row = [r for r in range(len(paper2["model"])) if paper2["model"][r] == model]
        pv = [float(paper2[f"t_{t:.1f}s"][row[0]]) if row else None for t in TABLE2_TIMES]
        tab2.add(model, "paper relative error (%)", *pv)
        last = vals["E_rel (%)"][-1]
        model_err_t2[model] = (
            vals["E_mean (%)"][-1] if vals["E_mean (%)"][-1] is not None else (float("nan"))
        )
        if last is not None and row:
            rdx = float(res.case["dx"])
            same = math.isclose(rdx, 0.01, rel_tol=1e-6)
            rep.compare(
                f"Table 2, {model}, t = 2 s: E_rel (E_mean)",
                f"{last:.3g} % ({vals['E_mean (%)'][-1]:.3g} %) at dx = {rdx:g} m",
                f"paper {pv[-1]:.3g} % at dx = 0.01 m",
                _verdict_lower(last, pv[-1])
                + ("" if same else f", but at dx = {rdx:g} m, not the paper's 0.01 m"),
            )
    tab2.note = (
        "The paper's Table 2 measure is not defined in the paper (it differs from Table "
        "1's: 9-19 % against 1.2-1.6 % at the same dx); sph2p's E_rel is the closest "
        "relative measure."
    )
    rep.tables.append(tab2)
    ranked = sorted((v, m) for m, v in model_err_t2.items() if v is not None and math.isfinite(v))
    if len(ranked) == 3:
        order = " < ".join(m for _, m in ranked)
        spread = ranked[-1][0] - ranked[0][0]
        rep.compare(
            "Table 2 ranking of the models at t = 2 s (E_mean)",
            f"{order} (spread {spread:.2g} points)",
            "paper: both < surface_tension < grenier (9.3 < 9.5 < 19.3 %)",
            "no significant difference between the models (< 0.5 points; the paper's spread "
            "is 10 points)"
            if spread < 0.5
            else (
                "same order"
                if [m for _, m in ranked] == ["both", "surface_tension", "grenier"]
                else "different order"
            ),
        )

    # ---- spurious speeds and interface
    tab3 = Table(
        "interface_and_speeds",
        "Spurious currents and the interface (every run)",
        [
            "run",
            "dx (m)",
            "model",
            "t (s)",
            "max |u| water (m/s)",
            "max |u| air (m/s)",
            "max over run water (m/s)",
            "max over run air (m/s)",
            "initial gap (dx)",
            "gap at t (dx)",
            "min gap over run (dx)",
            "max gap over run (dx)",
            "water above H_w+2dx",
            "air below H_w-2dx",
            "void under the lid, initial / largest (dx)",
        ],
    )
    series = []
    crossed_any = False
    gap_max = -math.inf
    voids = []
    lid_voids = []
    for label, case, _rec, res in allruns.values():
        if res is None:
            continue
        dx = float(res.case["dx"])
        hw = _hydro_params(res)["h_water"]
        t, s = _interface_series(res, hw, dx)
        k = len(res) - 1
        water_above = int(np.nanmax(s["water_above"]))
        air_below = int(np.nanmax(s["air_below"]))
        crossed_any |= bool(water_above or air_below)
        gap_max = max(gap_max, float(np.nanmax(s["gap_dx"] - s["gap_dx"][0])))
        if s["gap_dx"][0] > 1.5:
            voids.append((label, float(s["gap_dx"][0])))
        tab3.add(
            label,
            dx,
            case["interface_model"],
            float(t[k]),
            s["speed_water"][k],
            s["speed_air"][k],
            float(np.nanmax(s["speed_water"][1:])) if len(t) > 1 else None,
            float(np.nanmax(s["speed_air"][1:])) if len(t) > 1 else None,
            s["gap_dx"][0],
            s["gap_dx"][k],
            float(np.nanmin(s["gap_dx"])),
            float(np.nanmax(s["gap_dx"])),
            water_above,
            air_below,
            f"{s['lid_gap'][0]:.2g} / {float(np.nanmax(s['lid_gap'])):.2g}",
        )
        late = t >= 0.5 - 1e-9  # after the start-up transient
        vmax_w = float(np.nanmax(s["speed_water"][late])) if np.any(late) else 0.0
        if vmax_w > 0.05 * math.sqrt(float(res.case["gravity"]) * hw):
            fr0 = res.frame(0)
            fl = fr0.phase > 0
            margins = (
                float(fr0.x[fl].min()) / dx,
                (float(res.case["tank_width"]) - float(fr0.x[fl].max())) / dx,
                float(fr0.y[fl].min()) / dx,
                (float(res.case["tank_height"]) - float(fr0.y[fl].max())) / dx,
            )
            unequal = max(margins) - min(margins) > 0.1
            rep.notes.append(
                f"PROBLEM in {label}: the tank is not still: after t = 0.5 s the water reaches "
                f"{vmax_w:.2g} m/s (> 0.05 sqrt(g H_w)). Initial gaps between the fluid lattice "
                "and the walls "
                f"(left, right, bottom, lid): {', '.join(f'{m:.2g}' for m in margins)} dx"
                + (
                    " - unequal: the lattice does not fit the tank (1/dx is not an integer), "
                    "a likely cause of sloshing."
                    if unequal
                    else "."
                )
            )
        if np.nanmax(s["lid_gap"]) > s["lid_gap"][0] + 1.0:
            lid_voids.append((label, float(s["lid_gap"][0]), float(np.nanmax(s["lid_gap"]))))
        hp = _hydro_params(res)
        _, es = _series(res, lambda f, hp=hp: _errors_of(f, hp))
        series.append((label, case, res, t, s, es))
    tab3.note = (
        "Speeds in m/s (sqrt(g H_w) = 2.2 m/s); the gap is min y(air) - max y(water), centre to "
        "centre, in units of dx (1 on the initial lattice; negative: the phases overlap in "
        "height somewhere); crossing counts are the largest over the run's frames; H_w is the "
        "water depth the lattice holds."
    )
    rep.tables.append(tab3)
    for label, g0, g1 in lid_voids:
        rep.notes.append(
            f"PROBLEM in {label}: the air pulls away from the lid: the empty height under the lid "
            f"grows from {g0:.2g} dx to {g1:.2g} dx (a void the walls cannot fill)."
        )
    for label, g0 in voids:
        rep.notes.append(
            f"PROBLEM (initial state) in {label}: the initial gap between the top water row and "
            f"the bottom air row is {g0:.3g} dx, not 1 dx: a lattice row is missing at the "
            "interface (the sites on the shared block boundary y = 0.5 belong to neither block, "
            "as happens when 0.5/dx is a half-integer, e.g. dx = 0.04 or 0.008)."
        )
    if series:
        rep.compare(
            "particles crossing the interface (any run)",
            "yes" if crossed_any else "none",
            "none expected",
            "PROBLEM" if crossed_any else "ok",
        )
        rep.compare(
            "largest opening of the interface gap beyond its initial value (any run, frame)",
            f"{gap_max:.2g} dx",
            "an independent prototype saw 0.4-0.85 dx; > 2 dx signals trouble",
            "ok" if gap_max <= 2.0 else "PROBLEM (gap opened by > 2 dx)",
        )
        early = [
            float(np.nanmax(s["speed_air"][(t > 0) & (t <= 0.2 + 1e-9)]))
            for _, _, _, t, s, _ in series
            if np.any((t > 0) & (t <= 0.2 + 1e-9))
        ]
        if early:
            rep.compare(
                "start-up transient: largest air speed in the first 0.2 s (any run)",
                f"{max(early):.3g} m/s",
                "0 (the tank starts at rest, hydrostatic)",
                "no paper value",
            )
        vmax = max(float(np.nanmax(s["speed_water"])) for *_, s, _ in series)
        vmax_a = max(float(np.nanmax(s["speed_air"])) for *_, s, _ in series)
        rep.compare(
            "largest spurious speed (any run, any frame)",
            f"water {vmax:.3g} m/s, air {vmax_a:.3g} m/s",
            "0 (the tank is at rest)",
            "no paper value",
        )

    # ---- E_mean(t)
    tab4 = Table(
        "error_vs_time",
        "E_mean (%) against time (every frame)",
        ["t (s)", *(label for label, *_ in series)],
    )
    if series:
        tmax = max(len(t) for _, _, _, t, _, _ in series)
        ref_t = max((t for _, _, _, t, _, _ in series), key=len)
        for i in range(tmax):
            row = [float(ref_t[i])]
            for _, _, res, t, _, es in series:
                j = frame_at(t, ref_t[i], 1e-6)
                row.append(_pct(es["E_mean"][j]) if j is not None else None)
            tab4.add(*row)
    rep.tables.append(tab4)

    # ---- figures
    _still_water_figures(rep, runner, items1, t2_dx, get, conv, series, paper1)
    rep.notes.append(
        "The paper's Table 2 runs are at dx = 0.01 m; in --quick mode sph2p's are at "
        f"dx = {t2_dx:g} m, so only the ranking and the size of the differences are comparable."
        if mode == "quick"
        else "Table 2 at the paper's dx = 0.01 m."
    )
    return rep


def _still_water_figures(rep, runner, items1, t2_dx, get, conv, series, paper1) -> None:
    from .plots import snapshot

    # Fig. 5: p against y at t = 2 s for the three models, whole depth and around the interface.
    panels = []
    for model in MODELS:
        _, _, _, res = get(runner.case("still_water", dx=t2_dx, interface_model=model))
        if res is None:
            continue
        k = frame_at(res.times, 2.0, _frame_tol(res))
        panels.append((model, res, res.frame(len(res) - 1 if k is None else k)))
    if panels:
        fig = _fig((4.3 * len(panels), 8.0))
        axes = fig.subplots(2, len(panels), squeeze=False)
        for j, (model, res, fr) in enumerate(panels):
            hp = _hydro_params(res)
            _pressure_panel(
                axes[0, j], fr, hp, f"{model}, dx = {res.case['dx']:g} m, t = {fr.time:.3g} s"
            )
            half = max(4.0 * float(res.case["dx"]), 0.06)
            _pressure_panel(
                axes[1, j],
                fr,
                hp,
                f"{model}: near the interface (±{half:.2g} m)",
                ylim=(hp["h_water"] - half, hp["h_water"] + half),
            )
        _save(
            fig,
            rep,
            "fig5_pressure_profiles.png",
            "Fig. 5: pressure against height at "
            "t = 2 s, SPH (dots) and exact (line), for the three interface models; bottom row: "
            "near the interface.",
        )
    # Fig. 4: convergence with dx.
    if conv:
        fig = _fig((11.0, 4.6))
        ax1, ax2 = fig.subplots(1, 2)
        for dx, _e, res, fr in conv:
            hp = _hydro_params(res)
            from .analytic import hydrostatic_pressure

            w = fr.phase == 1
            pe = hydrostatic_pressure(
                fr.y,
                hp["h_water"],
                hp["h_air"],
                rho_water=hp["rho_water"],
                rho_air=hp["rho_air"],
                g=hp["g"],
            )
            scale = hp["rho_water"] * hp["g"] * hp["h_water"]
            ax1.plot(
                100 * (fr.p[w] - pe[w]) / scale,
                fr.y[w],
                ".",
                ms=2.5,
                alpha=0.5,
                label=f"dx = {dx:g} m",
            )
        ax1.axvline(0, color="k", lw=0.8)
        ax1.set_xlabel("(p - p_exact) / (rho_w g H_w) (%)")
        ax1.set_ylabel("y (m)")
        ax1.set_title("water pressure error at t = 2 s", fontsize="medium")
        ax1.grid(alpha=0.3)
        ax1.legend(fontsize="small", markerscale=3)
        dxs = np.array([c[0] for c in conv])
        for key, style in (("E_mean", "o-"), ("E_rel", "s-"), ("E_band", "^-"), ("L_inf", "v:")):
            ax2.plot(dxs, [_pct(c[1][key]) for c in conv], style, label=f"sph2p {key}")
        ax2.plot(paper1["dx"], paper1["mean_error_percent"], "k*--", ms=10, label="paper Table 1")
        ax2.set_xscale("log")
        ax2.set_yscale("log")
        ax2.set_xlabel("dx (m)")
        ax2.set_ylabel("error (%)")
        ax2.set_title("error at t = 2 s against dx", fontsize="medium")
        ax2.grid(alpha=0.3, which="both")
        ax2.legend(fontsize="small")
        _save(
            fig,
            rep,
            "fig4_convergence.png",
            "Fig. 4 / Table 1: water pressure error at t = 2 s "
            "against height per dx (left) and the error measures against dx next to the "
            "paper's Table 1 (right).",
        )
    # Error against time.
    if series:
        fig = _fig((7.0, 4.4))
        ax = fig.add_subplot()
        for label, _case, _res, t, _s, es in series:
            ax.plot(t, 100 * es["E_mean"], "-o", ms=3, label=label.replace("still_water_", ""))
        ax.set_xlabel("t (s)")
        ax.set_ylabel("E_mean (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
        _save(fig, rep, "error_vs_time.png", "E_mean against time for every still-tank run.")
    # Fig. 3: particles at 0.5, 1, 1.5, 2 s (the finest Table 1 run).
    if conv:
        res = conv[-1][2]
        fig = _fig((16.0, 4.3))
        axes = fig.subplots(1, 4)
        for ax, t in zip(axes, TABLE2_TIMES, strict=True):
            k = frame_at(res.times, t, _frame_tol(res))
            if k is None:
                ax.set_axis_off()
                ax.set_title(f"t = {t:g} s not reached", fontsize="medium")
                continue
            fr = res.frame(k)
            snapshot(fr, "phase", case=res.case, ax=ax, title=f"t = {fr.time:.3g} s")
        _save(
            fig,
            rep,
            "fig3_particles.png",
            f"Fig. 3: particles at t = 0.5, 1, 1.5, 2 s (dx = {res.case['dx']:g} m, both).",
        )


# ============================================================================ 3. dam break


def _dam_series(res, L: float, g: float) -> dict[str, np.ndarray]:
    """Front Z = x_front/L against T = t sqrt(2g/L); column height H/(2L) against t sqrt(g/L).

    x_front: the front water particle (with two water neighbours within 2 dx, so lone droplets do
    not count) plus dx/2, the edge of its volume (so Z(0) = 1); the height likewise: the top
    water particle within 2 dx of the back wall plus dx/2.
    """
    from .analytic import dam_break_front, residual_height

    dx = float(res.case["dx"])
    t = np.asarray(res.times, dtype=np.float64)
    z, hgt = [], []
    for fr in res:
        z.append((dam_break_front(fr, dx) + 0.5 * dx) / L)
        hgt.append((residual_height(fr, dx) + 0.5 * dx) / (2 * L))
    return {
        "t": t,
        "T": t * math.sqrt(2 * g / L),
        "Tp": t * math.sqrt(g / L),
        "Z": np.array(z),
        "H": np.array(hgt),
    }


def _dam_datasets():
    from .analytic import koshizuka_oka_front, martin_moyce_front

    return [
        ("Koshizuka & Oka 1996", "KO", koshizuka_oka_front()),
        ("Martin & Moyce 1952, a = 1.125 in", "MM1", martin_moyce_front("1.125in")),
        ("Martin & Moyce 1952, a = 2.25 in", "MM2", martin_moyce_front("2.25in")),
    ]


def validate_dam_break(runner: Runner, mode: str) -> Report:
    """Open-bed dam break, single phase and two-phase: front and column height against data."""
    from .case import Case

    rep = Report(
        "dam_break",
        mode,
        runner.outdir,
        title="Dam break on an open dry bed (paper §3.2, Figs. 8-9)",
    )
    base = Case.load("dam_break")
    L = float(base["block_x1"][0])
    g = float(base["gravity"])
    t_for_T = 1.0 / math.sqrt(2 * g / L)
    T_MAX = 3.0
    rep.intro = (
        f"Water column of width L = {L:g} m and height 2L released at t = 0 on a dry bed. Front "
        "Z = x_front/L against T = t sqrt(2g/L), the convention of Koshizuka & Oka (1996) and of "
        "Martin & Moyce (1952) (who use the column width a for L; their columns were 1.125 in and "
        "2.25 in wide, so their data are compared in the same dimensionless form). x_front is "
        "the front-most water particle that has at least two water neighbours within 2 dx (lone "
        "droplets do not count), plus dx/2. Statistics over the data points with 0 < T <= 3: "
        "RMS and max of the relative difference (Z_sph - Z_exp)/Z_exp. The experiments include "
        "the gate's opening, which delays them (physics.md §14.1): the same statistics are also "
        "given after the best-fit time shift s (the simulation read at T - s), reported as found."
    )
    items = [
        (f"dam_break_L{n}", runner.case("dam_break", dx=L / n))
        for n in RES["dam_break_single"][mode]
    ]
    t_air = None
    for n in RES["dam_break_air"][mode]:
        params = {"dx": L / n, "air": True}
        if mode == "quick":
            t_air = round(3.2 * t_for_T, 4)  # T = 3 plus room for a time shift
            params["t_end"] = t_air
        items.append((f"dam_break_air_L{n}", runner.case("dam_break", **params)))
    items = _unique(runner, items)
    runs = []
    for label, case in items:
        _rec, res = runner.run(case, label)
        if res is None:
            continue
        s = _dam_series(res, L, g)
        two_phase = bool(res.case.get("fill_air"))
        name = f"{'two-phase' if two_phase else 'single-phase'}, dx = L/{L / res.case['dx']:.3g}"
        runs.append((label, name, res, s))
    datasets = _dam_datasets()

    # ---- per data point
    cols = ["dataset", "T", "Z_exp", "in stats (T <= 3)"]
    for label, *_ in runs:
        short = label.replace("dam_break_", "")
        cols += [f"{short} Z", f"{short} dZ", f"{short} Z(T-s)", f"{short} dZ(T-s)"]
    pts = Table("front_points", "Surge front per data point (Z = x_front / L)", cols)
    summ = Table(
        "front_summary",
        "Surge front against the experiments, 0 < T <= 3",
        [
            "run",
            "dataset",
            "points",
            "RMS rel (%)",
            "max |rel| (%)",
            "mean rel (%)",
            "best shift s (T units)",
            "s (ms, L = 0.146 m scale)",
            "RMS rel shifted (%)",
            "max |rel| shifted (%)",
        ],
    )
    cmp: dict[tuple[str, str], tuple[dict, dict]] = {}
    for label, name, _res, s in runs:
        for dname, dkey, data in datasets:
            raw = compare_series(s["T"], s["Z"], data["T"], data["Z"], t_max=T_MAX)
            sh = best_shift(s["T"], s["Z"], data["T"], data["Z"], t_max=T_MAX)
            shifted = compare_series(
                s["T"],
                s["Z"],
                data["T"],
                data["Z"],
                t_max=T_MAX,
                shift=sh if math.isfinite(sh) else 0.0,
            )
            cmp[(label, dkey)] = (raw, shifted)
            mean_rel = float(np.mean(raw["rel"][raw["used"]])) if raw["n"] else float("nan")
            summ.add(
                name,
                dname,
                raw["n"],
                _pct(raw["rms_rel"]),
                _pct(raw["max_rel"]),
                _pct(mean_rel),
                sh,
                1000 * sh * t_for_T if math.isfinite(sh) else None,
                _pct(shifted["rms_rel"]),
                _pct(shifted["max_rel"]),
            )
            if raw["n"]:
                where = "ahead of" if mean_rel > 0 else "behind"
                rep.compare(
                    f"front Z(T), {name} vs {dname} ({raw['n']} points, T <= 3)",
                    f"RMS {_pct(raw['rms_rel']):.3g} %, max {_pct(raw['max_rel']):.3g} %; with "
                    f"shift s = {sh:.3g}: RMS {_pct(shifted['rms_rel']):.3g} %",
                    "experiment",
                    f"front {where} the experiment by {abs(_pct(mean_rel)):.2g} % on average",
                )
    for dname, dkey, data in datasets:
        for i in range(len(data["T"])):
            row = [dname, float(data["T"][i]), float(data["Z"][i]), bool(0 < data["T"][i] <= T_MAX)]
            if runs and all(
                cmp[(lab, dkey)][0]["sim"][i] != cmp[(lab, dkey)][0]["sim"][i] for lab, *_ in runs
            ):
                continue  # past the end of every run
            for label, *_ in runs:
                raw, shifted = cmp[(label, dkey)]
                row += [raw["sim"][i], raw["diff"][i], shifted["sim"][i], shifted["diff"][i]]
            pts.add(*row)
    pts.note = (
        "dZ = Z_sph - Z_exp; Z(T-s): the simulation read at T - s with that run's best "
        "shift s for that dataset (front_summary)."
    )
    rep.tables += [summ, pts]

    # ---- residual column height (no data file)
    hgt = Table(
        "column_height",
        "Residual column height H/(2L) against T' = t sqrt(g/L) (no experimental data file)",
        ["T'", *(name for _, name, _, _ in runs)],
    )
    if runs:
        tp_max = max(float(s["Tp"][-1]) for *_, s in runs)
        for tp in np.arange(0.0, tp_max + 1e-9, 0.25):
            row = [float(tp)]
            for *_, s in runs:
                row.append(
                    float(np.interp(tp, s["Tp"], s["H"])) if tp <= s["Tp"][-1] + 1e-9 else None
                )
            hgt.add(*row)
    hgt.note = (
        "The paper's Fig. 9 compares the column height with Koshizuka & Oka's data as "
        "given in Xu (2009); that data set is not in cases/data, so sph2p's height is "
        "shown without a reference. The height is the top water particle within 2 dx of "
        "the back wall, plus dx/2."
    )
    rep.tables.append(hgt)
    rep.notes.append(hgt.note)
    if t_air is not None:
        rep.notes.append(f"Quick mode: the two-phase run stops at t = {t_air:g} s (T = 3.2).")
    _dam_figures(rep, runs, datasets, cmp, L, g, T_MAX)
    return rep


def _dam_figures(rep, runs, datasets, cmp, L, g, t_max) -> None:
    if not runs:
        return
    markers = {"KO": "ko", "MM1": "s", "MM2": "^"}
    fig = _fig((12.0, 4.8))
    ax1, ax2 = fig.subplots(1, 2)
    for ax, shifted in ((ax1, False), (ax2, True)):
        for dname, dkey, data in datasets:
            ax.plot(data["T"], data["Z"], markers[dkey], mfc="none", label=dname)
        for label, name, _res, s in runs:
            sh = cmp[(label, "KO")][1]["shift"] if shifted else 0.0
            lab = name + (f" (s = {sh:.2f})" if shifted else "")
            ax.plot(s["T"] + sh, s["Z"], "-", lw=1.5, label=lab)
        ax.axvline(t_max, color="grey", lw=0.8, ls=":")
        xmax = max(4.0, min(6.0, max(float(s["T"][-1]) for *_, s in runs) + 0.3))
        ax.set_xlim(0, xmax)
        zmax = [float(np.max(d["Z"][d["T"] <= xmax])) for _, _, d in datasets]
        zmax += [float(np.nanmax(s["Z"])) for *_, s in runs]
        ax.set_ylim(0.9, 1.05 * max(zmax))
        ax.set_xlabel("T = t sqrt(2g/L)")
        ax.set_ylabel("Z = x_front / L")
        ax.set_title(
            "shifted by the best fit to Koshizuka & Oka" if shifted else "as computed",
            fontsize="medium",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small")
    _save(
        fig,
        rep,
        "fig8_front.png",
        "Fig. 8: surge front against the experiments, as computed "
        "(left) and with each run shifted in time by its best fit to Koshizuka & Oka (right).",
    )
    fig = _fig((6.5, 4.6))
    ax = fig.add_subplot()
    for _label, name, _res, s in runs:
        ax.plot(s["Tp"], s["H"], "-", lw=1.5, label=name)
    ax.set_xlabel("T' = t sqrt(g/L)")
    ax.set_ylabel("H / (2L)")
    ax.set_title("residual column height (no experimental data file)", fontsize="medium")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    _save(
        fig,
        rep,
        "fig9_column_height.png",
        "Fig. 9: residual column height at the back wall (no reference data available to sph2p).",
    )
    # Fig. 7: particles at T = 0.5 .. 3 (two-phase run when there is one).
    pick = [r for r in runs if r[2].case.get("fill_air")] or runs
    _label, name, res, s = pick[-1]
    fig = _fig((15.0, 6.2))
    axes = fig.subplots(2, 3).ravel()
    for ax, T in zip(axes, (0.5, 1.0, 1.5, 2.0, 2.5, 3.0), strict=True):
        k = frame_at(s["T"], T, 0.51 * (s["T"][1] - s["T"][0]) if len(s["T"]) > 1 else 1e9)
        if k is None:
            ax.set_axis_off()
            ax.set_title(f"T = {T:g} not reached", fontsize="medium")
            continue
        fr = res.frame(k)
        _field_panel(
            ax,
            fr,
            float(res.case["dx"]),
            (-0.02 * L, 5.0 * L, -0.02 * L, 2.2 * L),
            title=f"T = {s['T'][k]:.2f} (t = {fr.time:.3f} s)",
        )
    _save(
        fig,
        rep,
        "fig7_particles.png",
        f"Fig. 7: particles at T = t sqrt(2g/L) = 0.5 .. 3 ({name}); x up to 5L.",
    )


# ============================================================================ 4. dam break, wall

WALL_TIMES = (1.60, 2.82, 5.29, 7.45)


def _energy(fr, g: float) -> dict[str, float]:
    """Kinetic and potential energy (J/m) of water and air: sum m |u|^2 / 2, sum m g y."""
    out = {}
    for name, k in (("water", 1), ("air", 2)):
        m = fr.phase == k
        out[f"ek_{name}"] = float(0.5 * np.sum(fr.mass[m] * (fr.u[m] ** 2 + fr.v[m] ** 2)))
        out[f"ep_{name}"] = float(np.sum(fr.mass[m] * g * fr.y[m]))
    return out


def validate_dam_break_wall(runner: Runner, mode: str) -> Report:
    """Dam break hitting a wall: snapshots at the paper's Fig. 11 times, impact and run-up."""
    from .analytic import dam_break_front

    rep = Report(
        "dam_break_wall",
        mode,
        runner.outdir,
        title="Dam break on a finite bed hitting a wall (paper §3.3, Fig. 11)",
    )
    dx = RES["dam_break_wall"][mode]
    case = runner.case("dam_break_wall", dx=dx)
    H = float(case["block_y1"][0])
    g = float(case["gravity"])
    W = float(case["tank_width"])
    tscale = math.sqrt(g / H)
    rep.intro = (
        f"Colagrossi & Landrini (2003) geometry: water column H = {H:g} m high and "
        f"{case['block_x1'][0]:g} H wide, tank {W:g} H long and {case['tank_height']:g} H high, "
        "full of air. The paper shows the free surface at T = t sqrt(g/H) = 1.60, 2.82, 5.29, "
        "7.45 (qualitative only, no data); the nearest output frames are shown, labelled with "
        "their actual T."
    )
    label = f"dam_break_wall_dx{case['dx']:.4g}"
    rec, res = runner.run(case, label)
    if res is None:
        rep.error = f"run {label} produced no frame"
        return rep
    dxr = float(res.case["dx"])
    T = np.asarray(res.times) * tscale
    front, runup, energies, lid = [], [], [], []
    top = float(res.case["tank_height"])
    for fr in res:
        lid.append(lid_gap(fr.x, fr.y, fr.phase, top=top, dx=dxr))
        front.append((dam_break_front(fr, dxr) + 0.5 * dxr) / H)
        w = fr.phase == 1
        near = w & (fr.x > W - 2.0 * dxr)
        runup.append((float(fr.y[near].max()) + 0.5 * dxr) / H if np.any(near) else 0.0)
        energies.append(_energy(fr, g))
    front = np.array(front)
    runup = np.array(runup)
    hit = np.nonzero(front >= (W - 1.5 * dxr) / H)[0]
    t_hit = float(T[hit[0]]) if hit.size else float("nan")
    tab = Table(
        "snapshots",
        "Frames shown (nearest the paper's times)",
        [
            "T paper",
            "T frame",
            "t (s)",
            "front x/H",
            "water height at the wall y/H",
            "water kinetic energy (J/m)",
        ],
    )
    fig = _fig((12.0, 7.6))
    axes = fig.subplots(2, 2).ravel()
    for ax, Tp in zip(axes, WALL_TIMES, strict=True):
        k = frame_at(T, Tp, 0.51 * float(res.case["dt_out"]) * tscale + 1e-9)
        if k is None:
            tab.add(Tp, None, None, None, None, None)
            ax.set_axis_off()
            ax.set_title(f"T = {Tp:g}: not reached (run ends at T = {T[-1]:.3g})")
            continue
        fr = res.frame(k)
        tab.add(Tp, float(T[k]), fr.time, front[k], runup[k], energies[k]["ek_water"])
        _field_panel(
            ax,
            fr,
            dxr,
            (-0.05, W + 0.05, -0.05, float(res.case["tank_height"]) + 0.05),
            title=f"({'abcd'[WALL_TIMES.index(Tp)]}) T = {T[k]:.2f} (paper {Tp:.2f}), "
            f"t = {fr.time:.3f} s",
        )
    from matplotlib.lines import Line2D

    from .plots import PHASE_COLOURS

    fig.legend(
        handles=[
            Line2D([], [], marker="o", ls="", color=PHASE_COLOURS[k], label=n)
            for k, n in ((1, "water"), (2, "air"), (0, "wall"))
        ],
        loc="outside lower center",
        ncols=3,
        fontsize="small",
    )
    _save(
        fig,
        rep,
        "fig11_snapshots.png",
        f"Fig. 11: particles coloured by phase at the paper's "
        f"four times (dx = {dxr:g} m = H/{H / dxr:.3g}).",
    )
    rep.tables.append(tab)
    ek_w = np.array([e["ek_water"] for e in energies])
    ep_w = np.array([e["ep_water"] for e in energies])
    ek_a = np.array([e["ek_air"] for e in energies])
    ep_a = np.array([e["ep_air"] for e in energies])
    mech = ek_w + ep_w + ek_a + ep_a
    rise = float(np.max(mech - mech[0]))
    drop = float(ep_w[0] - ep_w.min()) if ep_w.size else float("nan")
    tab2 = Table(
        "summary",
        "Impact, run-up and energy",
        ["quantity", "value", "note"],
    )
    lid = np.array(lid)
    k_lid = int(np.nanargmax(lid))
    tab2.add("T when the front reaches the wall", t_hit, "front within 1.5 dx of the wall")
    tab2.add(
        "largest empty height under the lid (dx)",
        float(lid[k_lid]),
        f"at T = {T[k_lid]:.3g}; initially {lid[0]:.2g} dx (the air should fill the closed tank)",
    )
    tab2.add(
        "largest water height at the wall y/H",
        float(runup.max()),
        f"at T = {T[int(np.argmax(runup))]:.3g}",
    )
    tab2.add(
        "largest rise of the mechanical energy (J/m)",
        rise,
        "kinetic + potential of both phases against t = 0; > 0 means energy was created "
        f"(the water's potential energy released is up to {drop:.4g} J/m)",
    )
    tab2.add(
        "mechanical energy lost by the end (%)",
        _pct((mech[0] - mech[-1]) / drop) if drop > 0 else None,
        "of the largest potential energy released by the water",
    )
    rep.tables.append(tab2)
    if lid[k_lid] > lid[0] + 1.0:
        rep.notes.append(
            f"PROBLEM: the air pulls away from the lid: the empty height under the lid grows from "
            f"{lid[0]:.2g} dx to {lid[k_lid]:.2g} dx (at T = {T[k_lid]:.3g}), a void in a closed "
            "tank full of air."
        )
    rep.compare(
        "Fig. 11 snapshots",
        "see the figure",
        "paper Fig. 11 (qualitative)",
        "qualitative: compare the figure",
    )
    rep.compare(
        "mechanical energy never above its initial value",
        f"largest rise {rise:.3g} J/m ({_pct(rise / drop) if drop > 0 else 0:.2g} % of "
        "the energy released)",
        "<= 0 (no energy source)",
        "ok" if rise <= 0.01 * max(drop, 1e-300) else "PROBLEM: energy created",
    )
    fig = _fig((7.0, 4.4))
    ax = fig.add_subplot()
    ax.plot(T, ek_w, label="kinetic, water")
    ax.plot(T, ep_w - ep_w[0], label="potential - initial, water")
    ax.plot(T, ek_a, label="kinetic, air")
    ax.plot(T, mech - mech[0], "k--", label="total mechanical - initial")
    for Tp in WALL_TIMES:
        ax.axvline(Tp, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("T = t sqrt(g/H)")
    ax.set_ylabel("energy (J/m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    _save(fig, rep, "energy.png", "Energies against time (dotted: the snapshot times).")
    _ = rec
    return rep


# ============================================================================ 5. rising bubble

DIFFUSIVITIES = (1e-2, 1e-3, 1e-4)
PROFILE_TIMES = (0.0, 0.2, 0.5)


def _bubble_radius(case: Mapping[str, Any]) -> tuple[float, float, float]:
    """(R, x0, y0) of the first air circle block."""
    for k, shape in enumerate(case["block_shape"]):
        if shape == "circle" and case["block_phase"][k] == 2:
            return float(case["block_r"][k]), float(case["block_x0"][k]), float(case["block_y0"][k])
    raise CaseError("the case has no air circle block: no bubble to follow")


def _bubble_series(res, w: float) -> dict[str, np.ndarray]:
    from .analytic import gaussian_puff

    cp = res.case
    D = float(cp["diffusivity"])
    c0, s0 = float(cp["conc_c0"]), float(cp["conc_sigma0"])
    x0, y0 = float(cp["conc_x0"]), float(cp["conc_y0"])
    rows = []
    for fr in res:
        t = fr.time
        fl = fr.phase > 0
        xc, yc = centroid(fr.x, fr.y, fr.phase)
        c = fr.conc
        if c is None:
            raise CaseError("the run carries no concentration (concentration = .false.)")
        ca = gaussian_puff(fr.x[fl], fr.y[fl], t, c0=c0, sigma0=s0, x0=xc, y0=yc, diffusivity=D)
        cb = gaussian_puff(
            fr.x[fl], fr.y[fl], t, c0=c0, sigma0=s0, x0=x0, y0=y0, uy=w, diffusivity=D
        )
        vol = fr.mass[fl] / fr.rho[fl]
        rows.append(
            {
                "t": t,
                "xc": xc,
                "yc": yc,
                "peak": float(c[fl].max()),
                "peak_exact": c0 * s0**2 / (s0**2 + 2 * D * t),
                "peak_sampled": float(ca.max()),
                "l2_centroid": relative_l2(c[fl], ca),
                "l2_path": relative_l2(c[fl], cb),
                "sum_c": float(np.sum(c[fl])),
                "sum_vc": float(np.sum(vol * c[fl])),
                "cmin": float(c[fl].min()),
                "cmax": float(c[fl].max()),
            }
        )
    return {k: np.array([r[k] for r in rows], dtype=np.float64) for k in rows[0]}


def validate_rising_bubble(runner: Runner, mode: str) -> Report:
    """Rising bubble with a diffusing concentration, D = 1e-2, 1e-3, 1e-4 m^2/s."""
    from .analytic import bubble_rise_speed

    rep = Report(
        "rising_bubble",
        mode,
        runner.outdir,
        title="Concentration in a rising air bubble (paper §3.4, Figs. 13-16)",
    )
    dx = RES["rising_bubble"][mode]
    items = _unique(
        runner,
        [
            (f"rising_bubble_dx{dx:g}_D{D:.0e}", runner.case("rising_bubble", dx=dx, diffusivity=D))
            for D in DIFFUSIVITIES
        ],
    )
    base = items[0][1]
    R, bx, by = _bubble_radius(base.params)
    g = float(base["gravity"])
    w = bubble_rise_speed(R, g)
    rep.intro = (
        f"Air bubble of radius R = {R:g} m at ({bx:g}, {by:g}) m in a closed 2.4 m tank of water; "
        "initial concentration C0 exp(-r^2/(2 s0^2)) (C0 = 1, s0 = conc_sigma0) in both phases. "
        "Bubble centroid = mean position of the air particles (equal nominal volumes). Rise "
        "velocity: slope of a least-squares line through the centroid height for t >= 0.1 s "
        "(leaves out the start-up acceleration), against the 2D Davies-Taylor cap-bubble speed "
        f"w = 0.5 sqrt(g R) = {w:.3g} m/s (the 3D spherical cap, 2/3 sqrt(g R) = "
        f"{bubble_rise_speed(R, g, 2 / 3):.3g} m/s, is not used). Analytic concentration: "
        "C0 s0^2/(s0^2 + 2Dt) exp(-((x - xc)^2 + (y - yc)^2)/(2 (s0^2 + 2Dt))) centred on the "
        "measured centroid ('centroid'), and separately on the analytic path (x0, y0 + w t) "
        "('path'). Error: relative L2 = sqrt(sum (C - Ca)^2 / sum Ca^2) over all fluid particles. "
        "The analytic solution assumes the whole puff translates with the bubble; in the "
        "simulation the water outside the bubble does not, so it is an idealisation. By t = 0.5 s "
        "the bubble has risen about 2R from rest: it is still in its start-up (it accelerates at "
        "about g at first and deforms into a cap), so the Davies-Taylor speed of a steady cap is "
        "a yardstick, not an exact reference."
    )
    runs = []
    for label, case in items:
        _rec, res = runner.run(case, label)
        if res is None:
            continue
        runs.append((label, float(res.case["diffusivity"]), res, _bubble_series(res, w)))
    summ = Table(
        "bubble_summary",
        "Rise, concentration error, peak and conservation per D (at the last frame)",
        [
            "D (m^2/s)",
            "particles",
            "t (s)",
            "rise velocity (m/s)",
            "velocity at the end (m/s)",
            "Davies-Taylor w (m/s)",
            "ratio",
            "centroid rise (m)",
            "w t (m)",
            "centroid x drift (m)",
            "L2 centroid",
            "L2 path",
            "peak C",
            "analytic peak",
            "analytic peak at the particles",
            "sum C drift (%)",
            "sum V C drift (%)",
            "min C",
            "max C",
        ],
    )
    for _label, D, res, s in runs:
        vr = rise_velocity(s["t"], s["yc"])
        t = float(s["t"][-1])
        v_end = (
            float((s["yc"][-1] - s["yc"][-2]) / (s["t"][-1] - s["t"][-2]))
            if len(s["t"]) > 1
            else float("nan")
        )
        summ.add(
            D,
            res.n_particles,
            t,
            vr,
            v_end,
            w,
            vr / w,
            s["yc"][-1] - s["yc"][0],
            w * t,
            s["xc"][-1] - s["xc"][0],
            s["l2_centroid"][-1],
            s["l2_path"][-1],
            s["peak"][-1],
            s["peak_exact"][-1],
            s["peak_sampled"][-1],
            _pct(s["sum_c"][-1] / s["sum_c"][0] - 1),
            _pct(s["sum_vc"][-1] / s["sum_vc"][0] - 1),
            float(s["cmin"].min()),
            float(s["cmax"].max()),
        )
        rep.compare(
            f"rise velocity, D = {D:.0e}",
            f"{vr:.3g} m/s mean over t >= 0.1 s, {v_end:.3g} m/s at t = {t:.2g} s",
            f"Davies-Taylor 2D {w:.3g} m/s",
            f"{100 * (vr / w - 1):+.0f} %"
            + ("; PROBLEM: the bubble does not rise" if not vr > 0 else ""),
        )
        rep.compare(
            f"concentration L2 error at t = {t:.2g} s, D = {D:.0e}",
            f"{s['l2_centroid'][-1]:.3g} (centroid), {s['l2_path'][-1]:.3g} (path)",
            "analytic translating Gaussian",
            "paper: 'good agreement' (no number)",
        )
        drift = abs(s["sum_c"][-1] / s["sum_c"][0] - 1)
        drift_v = abs(s["sum_vc"][-1] / s["sum_vc"][0] - 1)
        inside = s["cmin"].min() >= -1e-12 and s["cmax"].max() <= float(res.case["conc_c0"]) + 1e-12
        rep.compare(
            f"scalar conservation and bounds, D = {D:.0e}",
            f"sum C drift {100 * drift:.2g} % (sum (m/rho) C: {100 * drift_v:.2g} %), C in "
            f"[{s['cmin'].min():.3g}, {s['cmax'].max():.3g}]",
            "0 drift of sum C (equal nominal volumes dx^2), C in [0, C0]",
            ("ok" if drift < 1e-9 else "PROBLEM: sum C drifts")
            + ("" if inside else "; PROBLEM: C leaves [0, C0]"),
        )
    rep.tables.append(summ)
    if len(runs) >= 2:
        peaks = [s["peak"][-1] for *_, s in runs]
        exact = [s["peak_sampled"][-1] for *_, s in runs]
        spread = (max(peaks) - min(peaks)) / max(peaks)
        spread_a = (max(exact) - min(exact)) / max(exact)
        rep.compare(
            "peak concentration at the end against D",
            ", ".join(f"D {D:.0e}: {s['peak'][-1]:.3g}" for _, D, _, s in runs)
            + f" (spread {100 * spread:.2g} %)",
            "paper: the peak does not depend on D; analytic (at the particles): "
            + ", ".join(f"{e:.3g}" for e in exact)
            + f" (spread {100 * spread_a:.2g} %)",
            "depends on D (as the analytic solution)"
            if spread > 0.02
            else "independent of D (as the paper claims)",
        )
    # time series tables
    times = runs[0][3]["t"] if runs else np.zeros(0)
    cols = ["t (s)"]
    for _, D, _, _ in runs:
        cols += [
            f"D {D:.0e} L2 centroid",
            f"D {D:.0e} L2 path",
            f"D {D:.0e} peak",
            f"D {D:.0e} analytic peak",
            f"D {D:.0e} analytic peak at particles",
            f"D {D:.0e} yc (m)",
        ]
    ts = Table(
        "bubble_time_series", "Per frame: L2 errors, peak concentration, centroid height", cols
    )
    for i, t in enumerate(times):
        row = [float(t)]
        for *_, s in runs:
            j = frame_at(s["t"], t, 1e-6)
            row += (
                [
                    s["l2_centroid"][j],
                    s["l2_path"][j],
                    s["peak"][j],
                    s["peak_exact"][j],
                    s["peak_sampled"][j],
                    s["yc"][j],
                ]
                if j is not None
                else [None] * 6
            )
        ts.add(*row)
    ts.note = "L2 at t = 0.1 .. 0.5 s are the requested ones (t = 0 measures the initial sampling)."
    rep.tables.append(ts)
    _bubble_figures(rep, runs, w, R)
    return rep


def _bubble_figures(rep, runs, w: float, R: float) -> None:
    from .analytic import gaussian_puff

    if not runs:
        return
    # Fig. 13: the C field at t = 0, 0.2, 0.5 s for D = 1e-3 (or the run nearest it).
    label, D, res, s = min(runs, key=lambda r: abs(math.log10(r[1]) + 3))
    dx = float(res.case["dx"])
    cp = res.case
    c0 = float(cp["conc_c0"])
    ytop = float(np.nanmax(s["yc"])) + 2.5 * R
    win = (s["xc"][0] - 2.5 * R, s["xc"][0] + 2.5 * R, s["yc"][0] - 2.0 * R, ytop)
    fig = _fig((12.5, 9.0))
    axes = fig.subplots(2, 3)
    sc = None
    for j, t in enumerate(PROFILE_TIMES):
        k = frame_at(res.times, t, _frame_tol(res))
        if k is None:
            axes[0, j].set_axis_off()
            axes[1, j].set_axis_off()
            continue
        fr = res.frame(k)
        sc = _field_panel(
            axes[0, j],
            fr,
            dx,
            win,
            field="conc",
            vmin=0.0,
            vmax=c0,
            title=f"C, t = {fr.time:.3g} s",
        )
        _field_panel(axes[1, j], fr, dx, win, title=f"phase, t = {fr.time:.3g} s")
        for ax in (axes[0, j], axes[1, j]):
            ax.plot([s["xc"][k]], [s["yc"][k]], "k+", ms=10)
    if sc is not None:
        fig.colorbar(sc, ax=axes.ravel().tolist(), label="C", shrink=0.6)
    _save(
        fig,
        rep,
        "fig13_concentration.png",
        f"Fig. 13: concentration (top) and phase (bottom) "
        f"at t = 0, 0.2, 0.5 s, D = {D:.0e} m^2/s; + = bubble centroid.",
    )
    # Figs. 14-16: profiles through the centroid for each D.
    for label, D, res, s in runs:
        dx = float(res.case["dx"])
        cp = res.case
        s0 = float(cp["conc_sigma0"])
        fig = _fig((11.0, 4.6))
        axv, axh = fig.subplots(1, 2)
        for j, t in enumerate(PROFILE_TIMES):
            k = frame_at(res.times, t, _frame_tol(res))
            if k is None:
                continue
            fr = res.frame(k)
            col = f"C{j}"
            xc, yc = s["xc"][k], s["yc"][k]
            fl = fr.phase > 0
            v = fl & (np.abs(fr.x - xc) < 0.6 * dx)
            h = fl & (np.abs(fr.y - yc) < 0.6 * dx)
            axv.plot(
                fr.y[v],
                fr.conc[v],
                "o",
                ms=3,
                color=col,
                mfc="none",
                label=f"SPH t = {fr.time:.2g} s",
            )
            axh.plot(
                fr.x[h],
                fr.conc[h],
                "o",
                ms=3,
                color=col,
                mfc="none",
                label=f"SPH t = {fr.time:.2g} s",
            )
            yy = np.linspace(yc - 4 * s0 - 0.2, yc + 4 * s0 + 0.2, 300)
            xx = np.linspace(xc - 4 * s0 - 0.2, xc + 4 * s0 + 0.2, 300)
            kw = {"c0": float(cp["conc_c0"]), "sigma0": s0, "x0": xc, "y0": yc, "diffusivity": D}
            axv.plot(
                yy,
                gaussian_puff(np.full_like(yy, xc), yy, fr.time, **kw),
                "-",
                color=col,
                label=f"analytic t = {fr.time:.2g} s",
            )
            axh.plot(
                xx,
                gaussian_puff(xx, np.full_like(xx, yc), fr.time, **kw),
                "-",
                color=col,
                label=f"analytic t = {fr.time:.2g} s",
            )
        half = 5.0 * math.sqrt(s0**2 + 2 * D * float(s["t"][-1])) + dx
        axv.set_xlim(s["yc"][0] - half, float(np.nanmax(s["yc"])) + half)
        axh.set_xlim(s["xc"][0] - half, s["xc"][0] + half)
        axv.set_xlabel("y (m) along x = x_centroid")
        axh.set_xlabel("x (m) along y = y_centroid")
        for ax in (axv, axh):
            ax.set_ylabel("C")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="x-small")
        fig.suptitle(
            f"D = {D:.0e} m^2/s: C through the bubble centroid, SPH (circles) and the "
            "analytic Gaussian on the centroid (lines)",
            fontsize="medium",
        )
        fname = f"fig14_16_profiles_D{D:.0e}.png"
        _save(
            fig,
            rep,
            fname,
            f"Figs. 14-16: concentration along the vertical (left) and "
            f"horizontal (right) lines through the centroid, D = {D:.0e} m^2/s.",
        )
    # Rise, peak and L2 against time.
    fig = _fig((15.0, 4.4))
    ax1, ax2, ax3 = fig.subplots(1, 3)
    t_ref = np.linspace(0, max(float(s["t"][-1]) for *_, s in runs), 50)
    for _label, D, _res, s in runs:
        ax1.plot(s["t"], s["yc"] - s["yc"][0], "-o", ms=3, label=f"D = {D:.0e}")
        line = ax2.plot(s["t"], s["peak"], "-o", ms=3, label=f"SPH D = {D:.0e}")[0]
        ax2.plot(
            s["t"],
            s["peak_sampled"],
            "--",
            color=line.get_color(),
            label=f"analytic at the particles, D = {D:.0e}",
        )
        line = ax3.plot(s["t"], s["l2_centroid"], "-o", ms=3, label=f"D = {D:.0e} centroid")[0]
        ax3.plot(s["t"], s["l2_path"], "--", color=line.get_color(), label=f"D = {D:.0e} path")
    ax1.plot(t_ref, w * t_ref, "k--", label=f"w t, w = 0.5 sqrt(gR) = {w:.3g} m/s")
    ax1.set_ylabel("centroid rise y_c - y_c(0) (m)")
    ax2.set_ylabel("peak C")
    ax3.set_ylabel("relative L2 error of C")
    for ax in (ax1, ax2, ax3):
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small")
    _save(
        fig,
        rep,
        "bubble_rise_peak_l2.png",
        "Bubble centroid rise against the Davies-Taylor "
        "path (left), peak concentration against the analytic peak (middle), L2 error of C "
        "(right; solid: on the centroid, dashed: on the analytic path).",
    )


# ============================================================================ entry points

CASES: dict[str, Callable[[Runner, str], Report]] = {
    "hydrostatic": validate_hydrostatic,
    "still_water": validate_still_water,
    "dam_break": validate_dam_break,
    "dam_break_wall": validate_dam_break_wall,
    "rising_bubble": validate_rising_bubble,
}
"""Validation name -> function(runner, mode) -> Report."""


def validate(
    case: str,
    mode: str = "quick",
    outdir: str | os.PathLike = "sph2p-validation",
    *,
    threads: int = 0,
    overrides: Sequence[str] = (),
    reuse: bool = False,
    progress: bool | None = None,
    quiet: bool = False,
) -> Report:
    """Run the validation ``case`` (a key of :data:`CASES`) and write ``outdir/case/``.

    Returns the :class:`Report` (already written: ``results.md``, CSV and Markdown tables, PNG
    figures). Failed runs are recorded in the report (``report.failures``), not raised.
    """
    if case not in CASES:
        from . import schema

        raise CaseError(
            f"validate: unknown case {case!r}{schema.suggest(case, list(CASES))}; "
            f"validations: {', '.join(CASES)}",
            value=case,
        )
    if mode not in MODES:
        raise CaseError(f"validate: mode {mode!r}: expected 'quick' or 'full'", value=mode)
    runner = Runner(
        Path(outdir) / case,
        threads=threads,
        progress=progress,
        overrides=overrides,
        reuse=reuse,
        quiet=quiet,
    )
    t0 = _time.perf_counter()
    if not quiet:
        _log(f"sph2p validate {case} ({mode}) -> {runner.outdir}")
    rep = CASES[case](runner, mode)
    rep.runs = list(runner.records)
    rep.wall_s = _time.perf_counter() - t0
    if overrides:
        rep.notes.append("Overrides applied to every run: " + " ".join(overrides))
    rep.write()
    return rep


def _add_common(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--quick",
        dest="mode",
        action="store_const",
        const="quick",
        help="coarse resolutions (the default)",
    )
    g.add_argument(
        "--full",
        dest="mode",
        action="store_const",
        const="full",
        help="the paper's resolutions (hours)",
    )
    p.set_defaults(mode="quick")
    p.add_argument("--threads", type=int, default=0, metavar="N", help="OpenMP threads (0 = all)")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="read existing complete outputs of identical runs instead of rerunning",
    )
    p.add_argument("--progress", action="store_true", help="progress bars even off a TTY")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars or run messages")


def main_validate(args: argparse.Namespace) -> int:
    """Handler of ``sph2p validate``."""
    progress = True if args.progress else (False if args.quiet else None)
    rep = validate(
        args.case,
        args.mode,
        args.output,
        threads=args.threads,
        overrides=args.set,
        reuse=args.reuse,
        progress=progress,
        quiet=args.quiet,
    )
    print(rep.markdown(fig_prefix=f"{rep.outdir}/"))
    if not args.quiet:
        _log(f"wrote {rep.outdir / 'results.md'} ({rep.wall_s:.1f} s)")
    if rep.failures or rep.error:
        for r in rep.failures:
            _log(f"sph2p validate: run {r.label} failed: {r.failed}")
        return 3
    return 0


def register(subparsers) -> None:
    """Add ``sph2p validate`` (the CLI's plugin hook)."""
    p = subparsers.add_parser(
        "validate",
        help="validate a case against analytic solutions, experiments and the paper",
        description="Run the validation of one case and write tables (CSV, Markdown) and figures "
        "(PNG) into DIR/CASE/. Validations: " + ", ".join(CASES) + ".",
    )
    p.add_argument("case", metavar="CASE", help="one of: " + ", ".join(CASES))
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default="sph2p-validation",
        help="output folder (default sph2p-validation)",
    )
    _add_common(p)
    p.add_argument(
        "--set",
        nargs="+",
        action="extend",
        metavar="NAME=VALUE",
        default=[],
        help="override parameters of every run, e.g. --set dx=0.05 t_end=0.5",
    )
    p.set_defaults(func=main_validate)
