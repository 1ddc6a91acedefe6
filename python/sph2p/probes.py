"""Probes: pressure sensors and free-surface gauges read from the output frames.

A case declares up to 16 probes (``probe_kind(k)``, ``probe_x(k)``, ``probe_y(k)``,
``probe_size(k)``, ``probe_phase(k)``: group 'probes' of :mod:`sph2p.schema`). They are
post-processing: the core never sees them; every output frame is measured here, from its
particles, when it is written (:class:`sph2p.hdf5.H5Writer`, so ``sph2p run`` and ``sph2p
convert`` of a ``sph2p-solver`` stream give the same series), and the series are stored in the
output's ``/probes`` group (layout in :mod:`sph2p.hdf5`). :func:`sph2p.results.read_probes`
reads them back (``sph2p.read_probes``), :func:`write_csv` exports them (``sph2p probes FILE
--csv OUT``).

Both measures use the kernel and the smoothing length of the run (``kernel``, ``h = h_over_dx
dx``) over the fluid particles (walls left out) within 2h, each weighted by its volume
V_j = m_j / rho_j:

* **pressure** (Pa), :func:`sensor_pressure`: at a point r the Shepard-normalised interpolation
  p(r) = sum_j p_j W(r - r_j) V_j / sum_j W(r - r_j) V_j. A sensor on a wall has fluid on one side
  only: the plain sum sum_j p_j W V_j would read about half the pressure there, the normalised one
  is the weighted mean of the fluid it sees (exact for a uniform field, and for a linear one whose
  gradient lies along the wall). A sensor of diameter ``probe_size`` reads the mean of p(r) over
  its face, a segment of that length centred on the sensor and lying along the nearest side of the
  tank, sampled every dx/2 or closer (its two ends included); a sample with no fluid in reach is
  dry and counts as 0 Pa (the free surface's pressure); the sensor reads NaN when all are dry.
* **gauge** (m), :func:`surface_height`: the height of the surface of one phase on the vertical
  line x = ``probe_x``. The phase's kernel fraction c(x, y) = sum_{j in phase} W(r - r_j) V_j is
  1 inside it and, over a flat surface, falls through 1/2 at the surface itself: the kernel is
  symmetric, and the particles, centred dx/2 inside their cells, make the sum the midpoint rule of
  the integral of W over the filled half-plane. The gauge reports the largest y at which c falls
  through 1/2, found on a vertical scan every dx/4 or closer and located between two samples by
  linear interpolation. Walls would truncate the kernel beside them (c < 1 in the bulk): the
  fraction is completed there by the images of the phase's particles mirrored across each wall
  of the tank (and by the periodic images of a periodic axis), as the ghost layers do, and the
  scan stops at the walls (a phase that fills the line up to a closed tank's lid reads the lid's
  height). The gauge reads NaN when no particle of the phase is within 2h of the line, or c never
  reaches 1/2 (spray, a film thinner than about h/2).

Nothing here needs the compiled core.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import schema
from .errors import BadFileError, CaseError

__all__ = [
    "KINDS",
    "NPROBES",
    "UNITS",
    "Probe",
    "ProbeSeries",
    "check_probes",
    "cubic_weight",
    "kernel_values",
    "measure",
    "probes_of",
    "sensor_pressure",
    "smoothing_length",
    "surface_height",
    "wendland_weight",
    "write_csv",
]

NPROBES = schema.BY_NAME["probe_kind"].length
"""Probes a case can hold (the length of the ``probe_*`` arrays)."""

KINDS = tuple(c for c in schema.BY_NAME["probe_kind"].choices if c)
"""The kinds of probe: 'pressure', 'gauge', 'force_x', 'force_y', 'moment'."""

UNITS = {"pressure": "Pa", "gauge": "m", "force_x": "N/m", "force_y": "N/m", "moment": "N"}
"""The unit of each kind's reading."""

_FIELDS = ("probe_kind", "probe_x", "probe_y", "probe_size", "probe_phase")

LOADS = ("force_x", "force_y", "moment")
"""The kinds that read the load on a solid (probe_solid)."""


# ----------------------------------------------------------------------------- the kernels


def wendland_weight(r: np.ndarray, h: float) -> np.ndarray:
    """The shape of the 2D Wendland C2 kernel, (1 - q/2)^4 (2q + 1) with q = r/h, 0 for q >= 2
    (unnormalised: the probe and the local fit divide by the sum of the weights)."""
    q = np.asarray(r, dtype=np.float64) / h
    return np.where(q < 2.0, (1.0 - 0.5 * q) ** 4 * (2.0 * q + 1.0), 0.0)


def cubic_weight(r: np.ndarray, h: float) -> np.ndarray:
    """The shape of the 2D cubic spline (Monaghan & Lattanzio 1985): 1 - 3/2 q^2 + 3/4 q^3 for
    q = r/h < 1, (2 - q)^3 / 4 for 1 <= q < 2, 0 beyond (unnormalised)."""
    q = np.asarray(r, dtype=np.float64) / h
    inner = 1.0 - 1.5 * q * q + 0.75 * q**3
    outer = 0.25 * np.clip(2.0 - q, 0.0, None) ** 3
    return np.where(q < 1.0, inner, outer)


_KERNELS = {
    # shape, normalisation aD h^2 (the core's sph2p_kernel: W = aD shape(q), integral 1)
    "wendland": (wendland_weight, 7.0 / (4.0 * math.pi)),
    "cubic": (cubic_weight, 10.0 / (7.0 * math.pi)),
}


def kernel_values(r: np.ndarray, h: float, kernel: str = "wendland") -> np.ndarray:
    """The normalised 2D kernel W(r) (1/m^2) of the core (``kernel`` 'wendland' or 'cubic'),
    support 2h: its integral over the plane is 1."""
    shape, a = _KERNELS[kernel]
    return (a / (h * h)) * shape(r, h)


def smoothing_length(case: Mapping[str, Any]) -> float:
    """The smoothing length h = h_over_dx dx (m) of a case (resolved or not)."""
    return float(case["h_over_dx"]) * float(case["dx"])


# ----------------------------------------------------------------------------- the case's probes


@dataclass(frozen=True)
class Probe:
    """One probe of a case: its slot ``index`` (k of ``probe_*(k)``, 1-based), ``kind``
    ('pressure' or 'gauge'), centre ``x``, ``y`` (m; a gauge's y is unused), face ``size`` (m) and
    ``phase`` (a gauge's: 1 water, 2 air)."""

    index: int
    kind: str
    x: float
    y: float
    size: float
    phase: int
    solid: int = 0
    """The solid a pressure sensor moves with (1-based; 0: fixed in space); x, y are then where
    it is at t = 0."""

    @property
    def unit(self) -> str:
        """The unit of its reading: 'Pa' or 'm'."""
        return UNITS[self.kind]

    @property
    def name(self) -> str:
        """Its group name in ``/probes``: the slot in two digits (``'01'``)."""
        return f"{self.index:02d}"

    def describe(self) -> str:
        """One line: ``probe 1, pressure at (0, 0.1) m, size 0.02 m``."""
        if self.kind == "gauge":
            which = "water" if self.phase == 1 else "air"
            return f"probe {self.index}, gauge of the {which} surface at x = {self.x:g} m"
        if self.kind in LOADS:
            about = f" about ({self.x:g}, {self.y:g}) m" if self.kind == "moment" else ""
            return f"probe {self.index}, {self.kind} on solid {self.solid}{about}"
        size = f", size {self.size:g} m" if self.size > 0 else ""
        return f"probe {self.index}, pressure at ({self.x:g}, {self.y:g}) m{size}"


def _slot(case: Mapping[str, Any], name: str, k: int) -> Any:
    """``case[name][k]``, or the default for a case from before probes existed."""
    vals = case.get(name)
    if not isinstance(vals, Sequence) or isinstance(vals, str) or len(vals) <= k:
        return schema.BY_NAME[name].default
    return vals[k]


def probes_of(case: Mapping[str, Any]) -> list[Probe]:
    """The probes a case declares (slots whose ``probe_kind`` is not ''), in slot order."""
    out = []
    for k in range(NPROBES):
        kind = _slot(case, "probe_kind", k)
        if not kind:
            continue
        out.append(
            Probe(
                k + 1,
                str(kind),
                float(_slot(case, "probe_x", k)),
                float(_slot(case, "probe_y", k)),
                float(_slot(case, "probe_size", k)),
                int(_slot(case, "probe_phase", k)),
                int(_slot(case, "probe_solid", k)),
            )
        )
    return out


def check_probes(params: Mapping[str, Any]) -> None:
    """Refuse probes that cannot be read (:class:`CaseError` naming the parameter): a probe outside
    the tank, a sensor face that leaves it, and a value given to a slot or a kind that does not use
    it. The check is the core's (sph2p_case's probes_check, part of every case check), so
    sph2p-solver refuses the same probes; this asks the core to check the whole case."""
    from .corecase import resolve

    resolve(params)


# ----------------------------------------------------------------------------- the measures


def _face(x: float, y: float, size: float, W: float, H: float, n: int) -> np.ndarray:
    """``n`` points (n x 2) of the segment of length ``size`` centred on (x, y) along the nearest
    side of the tank [0, W] x [0, H] (vertical beside the left or right side, else horizontal)."""
    along_y = min(x, W - x) <= min(y, H - y)
    s = np.linspace(-0.5 * size, 0.5 * size, n) if n > 1 else np.zeros(1)
    pts = np.empty((s.size, 2))
    pts[:, 0] = x if along_y else x + s
    pts[:, 1] = y + s if along_y else y
    return pts


@dataclass(frozen=True)
class _Fluid:
    """The fluid particles of a frame (walls left out): positions, volumes m/rho, p, phase."""

    x: np.ndarray
    y: np.ndarray
    vol: np.ndarray
    p: np.ndarray
    phase: np.ndarray


def _fluid(frame: Any) -> _Fluid:
    """The fluid of ``frame`` (once per frame: :func:`measure` passes it to every probe)."""
    if isinstance(frame, _Fluid):
        return frame
    ph = np.asarray(frame["phase"])
    fl = ph > 0
    return _Fluid(
        np.asarray(frame["x"], dtype=np.float64)[fl],
        np.asarray(frame["y"], dtype=np.float64)[fl],
        np.asarray(frame["mass"], dtype=np.float64)[fl] / np.asarray(frame["rho"])[fl],
        np.asarray(frame["p"], dtype=np.float64)[fl],
        ph[fl],
    )


def sensor_pressure(
    frame: Any,
    x: float,
    y: float,
    *,
    h: float,
    dx: float,
    size: float = 0.0,
    kernel: str = "wendland",
    tank: tuple[float, float] | None = None,
    place: Callable[[np.ndarray], np.ndarray] | None = None,
) -> float:
    """Pressure (Pa) read by a sensor of face diameter ``size`` (m; 0 = a point) centred on
    (``x``, ``y``) in ``frame`` (x, y, p, rho, mass, phase): the mean over the face of the
    Shepard-normalised interpolation sum_j p_j W_ij V_j / sum_j W_ij V_j over the fluid particles
    within 2h (``h`` and ``kernel`` the run's). Normalised because a sensor on a wall sees fluid
    on one side only. The face lies along the nearest side of ``tank`` = (width, height) (m) and
    is sampled every ``dx``/2 or closer; a dry sample (no fluid within 2h) reads 0 Pa; NaN when
    the whole face is dry. ``place``: maps the face's points (n x 2) to where they are (a sensor
    that moves with a solid). See the module's text."""
    W, H = tank if tank is not None else (math.inf, math.inf)
    n = 1 if size <= 0 else int(math.ceil(size / (0.5 * dx))) + 1
    pts = _face(x, y, size, W, H, n)
    if place is not None:
        pts = place(pts)
    fl = _fluid(frame)
    fx, fy, vol, fp = fl.x, fl.y, fl.vol, fl.p
    reach = 2.0 * h
    near = (
        (fx > pts[:, 0].min() - reach)
        & (fx < pts[:, 0].max() + reach)
        & (fy > pts[:, 1].min() - reach)
        & (fy < pts[:, 1].max() + reach)
    )
    if not np.any(near):
        return float("nan")
    fx, fy, vol, fp = fx[near], fy[near], vol[near], fp[near]
    r = np.hypot(pts[:, 0, None] - fx[None, :], pts[:, 1, None] - fy[None, :])
    wv = kernel_values(r, h, kernel) * vol[None, :]
    sw = wv.sum(axis=1)
    wet = sw > 0
    if not np.any(wet):
        return float("nan")
    per = np.zeros(pts.shape[0])
    # sums by numpy's own reduction, not BLAS (whose split over threads could change the last
    # bits with the thread count): a resumed run's readings are bit for bit the first run's
    per[wet] = (wv[wet] * fp[None, :]).sum(axis=1) / sw[wet]
    return float(per.mean())


def _images(x, y, vol, case: Mapping[str, Any], reach: float):
    """The particles (x, y, vol) with their images across the tank's walls (mirrored) and across
    its periodic axes (shifted), where they fall within ``reach`` of the tank."""
    W, H = float(case["tank_width"]), float(case["tank_height"])
    for axis, size, lo, hi, periodic in (
        (0, W, case.get("wall_left", True), case.get("wall_right", True), case.get("periodic_x")),
        (1, H, case.get("wall_bottom", True), case.get("wall_top", True), case.get("periodic_y")),
    ):
        c = x if axis == 0 else y
        extra = []
        if periodic:
            extra += [(c + size, c < reach), (c - size, c > size - reach)]
        else:
            if lo:
                extra.append((-c, c < reach))
            if hi:
                extra.append((2.0 * size - c, c > size - reach))
        if not extra:
            continue
        new_c = np.concatenate([c] + [e[0][e[1]] for e in extra])
        other = y if axis == 0 else x
        new_o = np.concatenate([other] + [other[e[1]] for e in extra])
        vol = np.concatenate([vol] + [vol[e[1]] for e in extra])
        x, y = (new_c, new_o) if axis == 0 else (new_o, new_c)
    return x, y, vol


def surface_height(
    frame: Any,
    x: float,
    case: Mapping[str, Any],
    *,
    phase: int = 1,
    chunk: int = 64,
) -> float:
    """Height (m) of the surface of ``phase`` (1 water, 2 air) on the vertical line ``x`` (m) in
    ``frame``: the largest y where the phase's kernel fraction sum_j W_ij V_j (walls completed by
    mirror images) falls through 1/2, on a scan every dx/4 or closer (``case``: dx, h_over_dx,
    kernel, the tank and its walls); the lid of a closed tank when the phase fills the line up
    to it. NaN when no particle of the phase is within 2h of the line or the fraction never
    reaches 1/2. See the module's text."""
    h = smoothing_length(case)
    dx = float(case["dx"])
    kernel = str(case.get("kernel", "wendland"))
    reach = 2.0 * h
    fl = _fluid(frame)
    fx, fy, vol = fl.x, fl.y, fl.vol
    # the particles of the phase that are, or have an image, within reach of the line
    W = float(case["tank_width"])
    seen: list[np.ndarray] = [fx]
    if case.get("periodic_x"):
        seen += [fx + W, fx - W]
    else:
        seen += [-fx] if case.get("wall_left", True) else []
        seen += [2.0 * W - fx] if case.get("wall_right", True) else []
    mine = fl.phase == phase
    mine &= np.logical_or.reduce([np.abs(c - x) < reach for c in seen])
    fx, fy, vol = _images(fx[mine], fy[mine], vol[mine], case, reach)
    band = np.abs(fx - x) < reach
    if not np.any(band):
        return float("nan")
    fx, fy, vol = fx[band], fy[band], vol[band]
    order = np.argsort(fy, kind="stable")
    fx, fy, vol = fx[order], fy[order], vol[order]
    step = 0.25 * dx
    y_top = float(fy[-1]) + reach
    y_low = float(fy[0]) - reach
    if not case.get("periodic_y"):  # beyond a wall lie only the images: the scan stops there
        if case.get("wall_top", True):
            y_top = min(y_top, float(case["tank_height"]))
        if case.get("wall_bottom", True):
            y_low = max(y_low, 0.0)
    n = int(math.ceil((y_top - y_low) / step)) + 1
    above_c, above_y = 0.0, y_top  # the sample above the chunk: outside the phase (c = 0)
    for start in range(0, n, chunk):  # from the top down, until the fraction reaches 1/2
        ys = y_top - step * np.arange(start, min(start + chunk, n))
        lo = np.searchsorted(fy, ys[-1] - reach, side="left")
        hi = np.searchsorted(fy, ys[0] + reach, side="right")
        if hi > lo:
            r = np.hypot(x - fx[None, lo:hi], ys[:, None] - fy[None, lo:hi])
            c = (kernel_values(r, h, kernel) * vol[None, lo:hi]).sum(axis=1)  # no BLAS
        else:
            c = np.zeros(ys.size)
        hit = np.nonzero(c >= 0.5)[0]
        if hit.size:
            s = int(hit[0])
            cb, yb = float(c[s]), float(ys[s])
            ca, ya = (above_c, above_y) if s == 0 else (float(c[s - 1]), float(ys[s - 1]))
            return yb + (cb - 0.5) / (cb - ca) * (ya - yb)  # y_top itself when s == 0 there
        above_c, above_y = float(c[-1]), float(ys[-1])
    return float("nan")


def solid_placer(case: Mapping[str, Any], solid: int, time: float):
    """A function mapping points (n x 2) of solid ``solid`` (1-based) in its pose at t = 0 to
    where its motion puts them at ``time`` (s): the core's law (sph2p_solids), not a copy."""
    from .native import core, raise_for

    rv, iv = schema.to_arrays(case)

    def place(pts: np.ndarray) -> np.ndarray:
        x0 = np.ascontiguousarray(pts[:, 0], dtype=np.float64)
        y0 = np.ascontiguousarray(pts[:, 1], dtype=np.float64)
        x, y, ierr, errmsg = core().solid_place(rv, iv, solid, float(time), x0, y0)
        raise_for(int(ierr), errmsg, "solid_place")
        return np.stack([x, y], axis=1)

    return place


def solid_load(
    frame: Any,
    case: Mapping[str, Any],
    solid: int,
    time: float,
    about: tuple[float, float] = (0.0, 0.0),
) -> tuple[float, float, float]:
    """The load the fluid's pressure puts on solid ``solid`` (1-based) at ``time`` (s): the force
    per unit width (fx, fy) (N/m) and its moment (N, counter-clockwise) about ``about`` (where
    that point of the pose at t = 0 is at ``time``). F = -sum p n dl over the solid's surface, n
    its unit normal into the fluid; p the Shepard-normalised interpolation (as a pressure sensor
    reads it) at the middles of parts no longer than dx/2 of each segment (the core's outline,
    sph2p_solids); a dry point reads 0 Pa."""
    from .native import core, raise_for

    h = smoothing_length(case)
    dx = float(case["dx"])
    kernel = str(case.get("kernel", "wendland"))
    rv, iv = schema.to_arrays(case)
    n, ax, ay, bx, by, nx, ny, ierr, errmsg = core().solid_outline(rv, iv, solid, 65536)
    raise_for(int(ierr), errmsg, "solid_outline")
    n = int(n)
    ax, ay, bx, by, nx, ny = (a[:n] for a in (ax, ay, bx, by, nx, ny))
    length = np.hypot(bx - ax, by - ay)
    parts = np.maximum(1, np.ceil(length / (0.5 * dx))).astype(int)
    seg = np.repeat(np.arange(n), parts)
    frac = np.concatenate([(np.arange(m) + 0.5) / m for m in parts])
    pts = np.stack([ax[seg] + frac * (bx - ax)[seg], ay[seg] + frac * (by - ay)[seg]], axis=1)
    dl = (length / parts)[seg]
    normals = np.stack([nx[seg], ny[seg]], axis=1)
    place = solid_placer(case, solid, time)
    moved = place(np.concatenate([pts, pts + normals, np.array([about])]))
    pts, tip, centre = moved[: len(seg)], moved[len(seg) : 2 * len(seg)], moved[-1]
    normals = tip - pts
    fl = _fluid(frame)
    p = np.zeros(len(seg))
    reach = 2.0 * h
    for a in range(0, len(seg), 256):  # blocks of points: memory ~ 256 x the fluid near them
        q = pts[a : a + 256]
        near = (
            (fl.x > q[:, 0].min() - reach)
            & (fl.x < q[:, 0].max() + reach)
            & (fl.y > q[:, 1].min() - reach)
            & (fl.y < q[:, 1].max() + reach)
        )
        if not np.any(near):
            continue
        r = np.hypot(q[:, 0, None] - fl.x[near][None, :], q[:, 1, None] - fl.y[near][None, :])
        wv = kernel_values(r, h, kernel) * fl.vol[near][None, :]
        sw = wv.sum(axis=1)
        wet = sw > 0
        p[a : a + 256][wet] = (wv[wet] * fl.p[near][None, :]).sum(axis=1) / sw[wet]
    f = -(p * dl)[:, None] * normals
    arm = pts - centre[None, :]
    moment = float(np.sum(arm[:, 0] * f[:, 1] - arm[:, 1] * f[:, 0]))
    return float(f[:, 0].sum()), float(f[:, 1].sum()), moment


def measure(
    probes: Sequence[Probe], frame: Any, case: Mapping[str, Any], *, time: float = 0.0
) -> np.ndarray:
    """The readings (float64, one per probe, in the probes' units) of ``probes`` in ``frame`` at
    ``time`` (s; where a sensor that moves with a solid is), with the kernel, h and tank of
    ``case`` (the run's resolved parameters)."""
    h = smoothing_length(case)
    dx = float(case["dx"])
    kernel = str(case.get("kernel", "wendland"))
    tank = (float(case["tank_width"]), float(case["tank_height"]))
    out = np.empty(len(probes), dtype=np.float64)
    fluid = _fluid(frame)
    for k, pr in enumerate(probes):
        if pr.kind == "pressure":
            place = solid_placer(case, pr.solid, time) if pr.solid else None
            out[k] = sensor_pressure(
                fluid, pr.x, pr.y, h=h, dx=dx, size=pr.size, kernel=kernel, tank=tank, place=place
            )
        elif pr.kind in LOADS:
            fx, fy, mz = solid_load(fluid, case, pr.solid, time, (pr.x, pr.y))
            out[k] = {"force_x": fx, "force_y": fy, "moment": mz}[pr.kind]
        else:
            out[k] = surface_height(fluid, pr.x, case, phase=pr.phase)
    return out


# ----------------------------------------------------------------------------- reading, export


@dataclass
class ProbeSeries:
    """The time series of one probe: :attr:`probe` (kind, x, y, size, phase), ``time`` (s) and
    ``value`` (float64, in ``probe.unit``; NaN where the probe read nothing)."""

    probe: Probe
    time: np.ndarray
    value: np.ndarray

    @property
    def unit(self) -> str:
        return self.probe.unit


def write_csv(
    series: Sequence[ProbeSeries],
    path: str | os.PathLike,
    *,
    overwrite: bool = False,
    source: str | os.PathLike | None = None,
) -> Path:
    """Write probe series as CSV: a column ``time_s`` and one per probe named after its slot, kind
    and unit (``p01_pressure_Pa``, ``p02_gauge_m``), one row per frame, values as the shortest text
    that reads back to the same float64, NaN as an empty cell. An existing ``path`` is refused
    (:class:`~sph2p.errors.OutputExistsError`) unless ``overwrite``; ``source`` (the output the
    series come from) and its companions never are overwritten. The file is written under a
    temporary name and renamed, so a failed write leaves nothing half-written."""
    from .errors import OutputExistsError
    from .filesafe import check_output_paths, replace, temp_path

    path = Path(path)
    check_output_paths([path], [source], overwrite=True, kind=None)  # never the data
    if not overwrite and (path.exists() or path.is_symlink()):
        raise OutputExistsError(
            f"{path}: exists; give --overwrite (overwrite=True) to replace it, or choose another "
            "file",
            path=str(path),
        )
    if not series:
        raise CaseError(f"{path}: no probe to write (the case declares none)")
    t = series[0].time
    head = ["time_s"] + [f"p{s.probe.name}_{s.probe.kind}_{s.unit}" for s in series]
    tmp = temp_path(path)
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            out = csv.writer(f)
            out.writerow(head)
            for k in range(t.size):
                row = [repr(float(t[k]))]
                for s in series:
                    v = float(s.value[k])
                    row.append(repr(v) if math.isfinite(v) else "")
                out.writerow(row)
        replace(tmp, path)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise BadFileError(f"{path}: cannot write the CSV ({e.strerror})", path=str(path)) from None
    return path
