"""Plots of sph2p results with matplotlib (Agg canvas, no pyplot state, works headless).

- :func:`snapshot`: particles of one frame coloured by phase, pressure, density, concentration,
  speed..., equal aspect, walls grey.
- :func:`profile_plot`: a numerical profile (e.g. pressure against height) beside a reference.
- :func:`time_series`: quantities against time (e.g. the dam-break front against experiment).
- :func:`probe_plot`: the probe series of a run (pressure sensors and surface gauges).
- :func:`animate`: a GIF of a run (needs Pillow).

Each returns the matplotlib ``Figure``; with ``path`` it is also saved (PNG by extension).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "FIELDS",
    "animate",
    "figure",
    "finish",
    "probe_plot",
    "profile_plot",
    "save",
    "snapshot",
    "time_series",
]

FIELDS = ("phase", "p", "rho", "conc", "speed", "u", "v", "mass")
"""Fields :func:`snapshot` can colour by."""

LABELS = {
    "p": "pressure p (Pa)",
    "rho": "density rho (kg/m^3)",
    "conc": "concentration C (-)",
    "speed": "speed |u| (m/s)",
    "u": "velocity u (m/s)",
    "v": "velocity v (m/s)",
    "mass": "mass (kg/m)",
}
PHASE_COLOURS = {0: "#808080", 1: "#1f77b4", 2: "#f4b6b6"}
PHASE_LABELS = {0: "wall", 1: "water", 2: "air"}


def figure(figsize=(7.0, 5.0)):
    """A matplotlib Figure on an Agg canvas (no pyplot state), constrained layout, 110 dpi."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _axes(ax, figsize: tuple[float, float]):
    """(figure, axes): a new figure of ``figsize`` with one axes when ``ax`` is None."""
    if ax is None:
        fig = figure(figsize)
        return fig, fig.add_subplot()
    return ax.figure, ax


def save(fig, path: str | os.PathLike) -> str:
    """Save ``fig`` to ``path`` (format from the extension); returns the path."""
    from .errors import BadFileError

    try:
        fig.savefig(path)
    except (OSError, ValueError) as e:
        raise BadFileError(f"{path}: cannot write the figure ({e})", path=str(path)) from None
    return str(path)


class _Picked(dict):
    """Some particles of a frame: its arrays, keeping the frame's ``time`` and ``failed``."""

    def __init__(self, frame: Any, arrays: Mapping[str, np.ndarray]):
        super().__init__(arrays)
        self.time = getattr(frame, "time", None)
        self.failed = getattr(frame, "failed", None)


def _length(case: Mapping[str, Any] | None, key: str) -> float | None:
    """``case[key]`` as a positive finite length, or None: a file's case record may be damaged
    (a string, null or inf where a number belongs), and the picture then falls back on the
    particles themselves instead of failing."""
    value = case.get(key) if case else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    value = float(value)
    return value if math.isfinite(value) and value > 0 else None


def _spacing(frame: Any, case: Mapping[str, Any] | None) -> float:
    dx = _length(case, "dx")
    if dx is not None:
        return dx
    x, y = frame["x"], frame["y"]
    fl = frame["phase"] > 0
    n = max(int(fl.sum()), 1)
    area = max(np.ptp(x[fl]) * np.ptp(y[fl]), 1e-300) if fl.any() else 1.0
    return float(np.sqrt(area / n))


def _values(frame: Any, field: str) -> np.ndarray:
    if field == "speed":
        return np.hypot(frame["u"], frame["v"])
    if field == "conc":
        c = frame.get("conc") if hasattr(frame, "get") else frame["conc"]
        if c is None:
            raise KeyError("this run has no concentration (set concentration = .true.)")
        return np.asarray(c)
    return np.asarray(frame[field])


def snapshot(
    frame: Any,
    field: str = "phase",
    *,
    case: Mapping[str, Any] | None = None,
    ax=None,
    path: str | os.PathLike | None = None,
    title: str | None = None,
    cmap: str | None = None,
    vmin: float | None = None,
    vmax: float | None = None,
    figsize: tuple[float, float] | None = None,
):
    """Particles of one frame (a :class:`sph2p.io.Frame` or dict of arrays), coloured by ``field``.

    Walls are grey; for ``field='phase'`` water is blue and air pink, with a legend; for other
    fields the fluid particles carry a colour bar. ``case`` (the run's parameters) gives the
    particle spacing for the marker size and the tank for the limits.
    """
    from matplotlib.colors import ListedColormap

    from .errors import CaseError

    if field not in FIELDS:
        raise CaseError(f"field {field!r}: expected one of {', '.join(FIELDS)}")
    x, y = np.asarray(frame["x"]), np.asarray(frame["y"])
    left_out = ""
    good = np.isfinite(x) & np.isfinite(y)
    if not good.all():  # a file with a NaN position (a crafted or damaged one): draw the rest
        n = x.size
        left_out = f"  ({int(n - good.sum())} particles with a non-finite position left out)"
        fields = {k: np.asarray(frame[k]) for k in frame}
        frame = _Picked(frame, {k: v[good] if v.shape == (n,) else v for k, v in fields.items()})
        x, y = x[good], y[good]
    phase = np.asarray(frame["phase"])
    if ax is None:
        if figsize is None:
            w = np.ptp(x) if x.size else 1.0
            h = np.ptp(y) if y.size else 1.0
            aspect = float(np.clip(h / w if w > 0 else 1.0, 0.3, 2.0))
            figsize = (7.5, max(2.5, 6.0 * aspect + 0.5))
        fig = figure(figsize)
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    dx = _spacing(frame, case)
    pad = 2 * dx
    width, height = _length(case, "tank_width"), _length(case, "tank_height")
    if width is not None and height is not None:
        xlo, xhi = min(x.min(initial=0.0), 0.0) - pad, max(x.max(initial=0.0), width)
        ylo, yhi = min(y.min(initial=0.0), 0.0) - pad, max(y.max(initial=0.0), height)
        xhi += pad
        yhi += pad
    else:
        xlo, xhi, ylo, yhi = x.min() - pad, x.max() + pad, y.min() - pad, y.max() + pad
    ax.set_xlim(xlo, xhi)
    ax.set_ylim(ylo, yhi)
    ax.set_aspect("equal")
    # Marker area so neighbouring particles about touch: dx in points, squared.
    bbox = ax.get_position()
    wpts = fig.get_figwidth() * bbox.width * 72.0
    hpts = fig.get_figheight() * bbox.height * 72.0
    ppu = min(wpts / (xhi - xlo), hpts / (yhi - ylo))
    s = max((0.75 * dx * ppu) ** 2, 0.05)  # 0.75: the constrained layout shrinks the axes a bit
    sw = max((0.4 * dx * ppu) ** 2, 0.05)  # walls are 0.5 dx apart
    wall = phase == 0
    fluid = ~wall
    if field == "phase":
        cm = ListedColormap([PHASE_COLOURS[k] for k in (0, 1, 2)])
        sizes = np.where(wall, sw, s)
        ax.scatter(
            x, y, c=np.clip(phase, 0, 2), cmap=cm, vmin=-0.5, vmax=2.5, s=sizes, linewidths=0
        )
        from matplotlib.lines import Line2D

        handles = [
            Line2D([], [], marker="o", ls="", color=PHASE_COLOURS[k], label=PHASE_LABELS[k])
            for k in (0, 1, 2)
            if np.any(phase == k)
        ]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    else:
        vals = _values(frame, field)
        ax.scatter(x[wall], y[wall], c=PHASE_COLOURS[0], s=sw, linewidths=0)
        sc = ax.scatter(
            x[fluid],
            y[fluid],
            c=vals[fluid],
            cmap=cmap or "viridis",
            vmin=vmin,
            vmax=vmax,
            s=s,
            linewidths=0,
        )
        fig.colorbar(sc, ax=ax, label=LABELS.get(field, field), shrink=0.9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        t = getattr(frame, "time", None)
        name = (case or {}).get("name", "")
        title = f"{name}  t = {t:.4g} s" if t is not None else name
        if getattr(frame, "failed", None):
            title += "  (last good state before the failure)"
    title += left_out
    ax.set_title(title)
    if path is not None:
        save(fig, path)
    return fig


def profile_plot(
    coord: np.ndarray,
    values: np.ndarray,
    *,
    ref: tuple[np.ndarray, np.ndarray] | None = None,
    ax=None,
    path: str | os.PathLike | None = None,
    xlabel: str = "p (Pa)",
    ylabel: str = "y (m)",
    label: str = "sph2p",
    ref_label: str = "analytic",
    title: str | None = None,
    vertical: bool = True,
):
    """Particle values against a coordinate (dots) beside a reference curve ``ref = (c, v)``.

    With ``vertical`` the coordinate is on the y axis (pressure against height).
    """
    fig, ax = _axes(ax, (5.5, 5.0))
    c, v = np.asarray(coord), np.asarray(values)
    if vertical:
        ax.plot(v, c, ".", ms=3, alpha=0.6, label=label)
    else:
        ax.plot(c, v, ".", ms=3, alpha=0.6, label=label)
    if ref is not None:
        rc, rv = (np.asarray(a) for a in ref)
        order = np.argsort(rc)
        if vertical:
            ax.plot(rv[order], rc[order], "k-", lw=1.5, label=ref_label)
        else:
            ax.plot(rc[order], rv[order], "k-", lw=1.5, label=ref_label)
    return finish(fig, ax, xlabel, ylabel, title, path)


def finish(
    fig,
    ax,
    xlabel: str,
    ylabel: str,
    title: str | None = None,
    path=None,
    *,
    legend: str | None = "small",
    grid: str = "major",
) -> Any:
    """Labels, grid (``'major'`` or ``'both'``), legend (its font size; None: no legend) and title
    of a line plot; saved to ``path`` if given. Returns the figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which=grid)
    if legend:
        ax.legend(fontsize=legend)
    if title:
        ax.set_title(title)
    if path is not None:
        save(fig, path)
    return fig


def time_series(
    t: np.ndarray,
    series: Mapping[str, np.ndarray],
    *,
    ref: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    ax=None,
    path: str | os.PathLike | None = None,
    xlabel: str = "t (s)",
    ylabel: str = "",
    title: str | None = None,
    logy: bool = False,
):
    """Lines of ``series`` (label -> values at times ``t``); ``ref`` (label -> (t, v)): markers."""
    fig, ax = _axes(ax, (6.5, 4.2))
    for label, vals in series.items():
        ax.plot(np.asarray(t), np.asarray(vals), "-", lw=1.5, label=label)
    for label, (rt, rv) in (ref or {}).items():
        ax.plot(np.asarray(rt), np.asarray(rv), "o", mfc="none", label=label)
    if logy:
        ax.set_yscale("log")
    return finish(fig, ax, xlabel, ylabel, title, path)


def probe_plot(
    series: Sequence[Any],
    *,
    path: str | os.PathLike | None = None,
    title: str | None = None,
):
    """The probe series (:func:`sph2p.read_probes`) against time: pressure sensors (Pa) on one
    axes, surface gauges (m) on another below it, one line per probe labelled by its slot and
    place."""
    kinds = [k for k in ("pressure", "gauge") if any(s.probe.kind == k for s in series)]
    if not kinds:
        raise ValueError("no probe series to plot")
    fig = figure((6.5, 2.0 + 2.4 * len(kinds)))
    axes = fig.subplots(len(kinds), 1, sharex=True, squeeze=False)[:, 0]
    ylabels = {"pressure": "pressure p (Pa)", "gauge": "surface height (m)"}
    for ax, kind in zip(axes, kinds, strict=True):
        for s in series:
            if s.probe.kind != kind:
                continue
            pr = s.probe
            where = f"x = {pr.x:g}" if kind == "gauge" else f"({pr.x:g}, {pr.y:g})"
            ax.plot(s.time, s.value, "-", lw=1.5, label=f"{pr.index}: {where} m")
        last = ax is axes[-1]
        finish(fig, ax, "t (s)" if last else "", ylabels[kind], title if ax is axes[0] else None)
    if path is not None:
        save(fig, path)
    return fig


def animate(
    result: Sequence[Any],
    path: str | os.PathLike,
    *,
    field: str = "phase",
    case: Mapping[str, Any] | None = None,
    fps: int = 10,
    vmin: float | None = None,
    vmax: float | None = None,
) -> str:
    """Write a GIF of every frame of ``result`` (a :class:`sph2p.io.Result`); needs Pillow.

    For fields other than phase the colour range is fixed over the run (from the first and last
    frames unless ``vmin``/``vmax`` are given) so colours mean the same in every picture.
    """
    from matplotlib.animation import PillowWriter

    from .errors import CaseError

    case = case if case is not None else getattr(result, "case", None)
    if field != "phase" and (vmin is None or vmax is None):
        ends = [_values(result[0], field), _values(result[-1], field)]
        fl = [np.asarray(result[0]["phase"]) > 0, np.asarray(result[-1]["phase"]) > 0]
        lo = min(float(e[m].min()) for e, m in zip(ends, fl, strict=True))
        hi = max(float(e[m].max()) for e, m in zip(ends, fl, strict=True))
        vmin = lo if vmin is None else vmin
        vmax = hi if vmax is None else vmax
    first = result[0]
    fig = snapshot(first, field, case=case, vmin=vmin, vmax=vmax)
    try:
        writer = PillowWriter(fps=fps)
    except Exception as e:  # noqa: BLE001 - Pillow missing or broken
        raise CaseError(f"animation needs Pillow ({e})") from None
    with writer.saving(fig, str(path), dpi=fig.dpi):
        for k in range(len(result)):
            fig.clear()
            ax = fig.add_subplot()
            snapshot(result[k], field, case=case, ax=ax, vmin=vmin, vmax=vmax)
            writer.grab_frame()
    return str(path)
