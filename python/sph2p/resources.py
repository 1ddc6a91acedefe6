"""Resource limits checked before a run starts: memory, size and run time, threads.

Memory (the one place sph2p checks it): :func:`memory_estimate` counts every array a run
allocates, part by part (the driver's arrays and the frame copy it writes, the core's working
state, the neighbour lists and their kernel factors, the cell grid, the ghost layers, and the
geometry scratch that lays out the particles, which covers the box of lattice sites the blocks
reach), from the particle counts the core generates. :func:`check_memory` refuses a case whose
estimate does not fit in :func:`available_memory` (MemAvailable of /proc/meminfo, the
address-space limit RLIMIT_AS when one is set, and a cgroup memory limit) with
:class:`~sph2p.errors.MemoryLimitError`; the CLI calls it before a run (:func:`preflight`) and
:class:`sph2p.Simulation` before it allocates.

Size: :func:`run_estimate` asks the core for the plan of a run (``sph2p_plan`` in
fortran/sph2p_plan.f90, the one source the standalone solver also prints from): the particle
count, the steps (CFL limit dt = cfl h / c, c the largest sound speed of the resolved case), an
estimated time at 1.4e6 particle-steps/s per thread, the line printed before a run, and the
large-run notice (above 2e6 particles or 30 min) that :func:`size_notice` returns.

Threads: :func:`check_threads` bounds ``--threads`` by :func:`max_threads` (256, or 4 x the cores
if that is more); the standalone solver applies the same cap. :class:`ThreadGovernor` drops a run
to one thread while more do not pay (another process on the cores, a small case), measured call by
call; the results are bitwise the same on any thread count, so only the run time changes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

from . import schema
from .corecase import resolve
from .errors import CaseError, MemoryLimitError
from .native import core, message, raise_for

__all__ = [
    "ThreadGovernor",
    "available_memory",
    "check_memory",
    "check_threads",
    "max_threads",
    "memory_estimate",
    "preflight",
    "run_estimate",
    "size_notice",
]

THREADS_CAP_MIN = schema.CONST["THREADS_CAP_MIN"]
"""--threads is at most max(THREADS_CAP_MIN, 4 x cores), as in sph2p_solver (schema.CONSTANTS)."""

# Bytes per item of each part of a run. Keep in step with the allocations they count:
PY_BYTES_PER_PARTICLE = 8 * 8 + 4 + 8 * 8 + 1 + 8
"""driver.py: 8 float64 arrays + int32 phase; Simulation.state() (the frame written): 8 float64 +
int8 phase; io.py: one float64 conversion buffer."""
CORE_BYTES_PER_FLUID = 27 * 8 + 4 * 4 + 4 + 4 + 16
"""sph2p_state.f90 state_alloc: 27 real(dp) + 4 integer arrays + logical nvalid; sph2p_run.f90 fidx;
perm, iscr, rscr (16 bytes per particle, max(nf, nw) long)."""
CORE_BYTES_PER_WALL = 5 * 8 + 16 + 4 + 4 + 8 + 8 + 3 * 8 + 4
"""walls: 5 real(dp) in the state, sorting scratch (perm/iscr/rscr), static_sort wc + perm, the pack
temporary and the reordering temporaries; sph2p_run.f90 init_arrays wnx, wny, db; api ph(n)."""
CORE_BYTES_PER_GHOST = 16 * 8 + 4 + 4 + 4 + 8 + 16
"""ghosts (sph2p_state.f90): xg, yg; the wall each lies behind gnx, gny, gc; its condition gns, gux,
guy; the mirror grxx, grxy, gryy, the wall's acceleration gax, gay and normal velocity gbx, gby,
gun (16 real(dp)) and gsol; static_sort wc, perm, pack temporary; the reordering temporaries."""
CORE_BYTES_PER_MOVING_GHOST = 11 * 8 + 2 * 4
"""a scene with a moving solid keeps every ghost as generated: xg0, yg0, gnx0, gny0, gd0, gns0,
gux0, guy0, grxx0, grxy0, gryy0 and gsol0, gref."""
CORE_BYTES_PER_MOVING_WALL = 7 * 8 + 3 * 4
"""and every wall particle: xw0, yw0, wnx0, wny0, wdb0, the velocity wu, wv; wsol0, wref, wsol."""
GRID_BYTES_PER_CELL = 3 * 4
"""sph2p_neighbours.f90 grid_setup: cstart, wstart, gstart (ncell + 1 each)."""
SCRATCH_BYTES_PER_SITE = 8 + 1
"""sph2p_geometry.f90 geometry_fluid: pcol real(dp) + phs int8 per site of the block box."""
SCRATCH_BYTES_PER_SITE_AIR = 4
"""air_regions: lab integer per site of the box (only when there is air)."""
SCRATCH_BYTES_PER_AIR_SITE = 16
"""air_regions: stack(2, nair) + members(2, nair) integers."""
LIST_BYTES_PER_ENTRY = 4
"""sph2p_neighbours.f90 build_lists: nl_j / gl_k / wl_k, one integer per neighbour entry."""
LIST_GROWTH = 1.05
"""reserve(): a list that outgrows its array is reallocated 5 % larger."""
FAC_BYTES_PER_ENTRY = 8
"""nl_fac: the kernel factor of each fluid pair (real(dp)), cached when the fluid list holds at
most FAC_CACHE_MAX entries (sph2p_state.f90)."""
FAC_CACHE_MAX = schema.CONST["FAC_CACHE_MAX"]
"""The core's FAC_CACHE_MAX (schema.CONSTANTS)."""
FIXED_BYTES = 64 * 2**20
"""Python, numpy, h5py and the core's fixed buffers (a generous constant)."""
THREAD_BYTES = 72 * 2**20
"""Address space of one OpenMP thread (8 MB stack + a 64 MB malloc arena): counts under
RLIMIT_AS."""


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def max_threads() -> int:
    """The largest ``--threads`` accepted: 256, or 4 x the cores if that is more."""
    return max(THREADS_CAP_MIN, 4 * _cores())


def check_threads(threads: Any, *, what: str = "--threads") -> int:
    """``threads`` as an int in 0 .. :func:`max_threads` (0 = all cores), else CaseError."""
    cap = max_threads()
    try:
        if isinstance(threads, bool):
            raise TypeError
        n = int(threads)
        if n != threads:
            raise ValueError
    except (TypeError, ValueError, OverflowError):
        raise CaseError(
            f"{what} {threads!r}: needs an integer 0 .. {cap} (0 = all cores)",
            param="threads",
            value=threads,
        ) from None
    if not 0 <= n <= cap:
        raise CaseError(
            f"{what} {n}: allowed 0 (all cores) .. {cap} (256, or 4 x the {_cores()} cores if "
            "more)",
            param="threads",
            value=n,
        )
    return n


def _threads_used(threads: int) -> int:
    """The threads a run gets: ``threads``, or for 0 the OpenMP runtime's count, OMP_NUM_THREADS
    (its first entry) if set, else the cores."""
    if threads > 0:
        return threads
    first = os.environ.get("OMP_NUM_THREADS", "").split(",")[0].strip()
    return int(first) if first.isdigit() and int(first) > 0 else _cores()


class ThreadGovernor:
    """The thread count of each core call of a run: the requested ``threads`` unless one thread is
    measured to be faster, call by call.

    A run's core calls are alike (the same steps per call, each with its own neighbour build), so
    their wall seconds per particle-step compare the two settings directly. The governor runs on
    the requested count, and now and then gives one call to the other setting (a probe): the first
    after :attr:`FIRST_PROBE` measured calls, then every :attr:`INTERVAL` calls, the interval
    doubling up to :attr:`MAX_INTERVAL` while the choice stands. It switches when the other
    setting's rate beats the median of the current one's last three by :attr:`MARGIN`. Measured
    (2 cores, a 2,900-particle two-phase tank): with a busy process on one core, 2 threads took
    1.23x the 1-thread time (passive waiting); quiet, 2 threads are 1.1-1.9x faster. A probe on a
    quiet machine costs one call at the slower setting: about 1/64 of the run at most.

    Only full-length calls are measured (a call cut short by an output time carries the same list
    build over fewer steps), and not the run's first (:attr:`WARMUP`: its memory is touched for the
    first time). ``enabled = False`` or one requested thread: always the request.
    """

    WARMUP = 1
    FIRST_PROBE = 1
    INTERVAL = 8
    MAX_INTERVAL = 64
    MARGIN = 0.05

    def __init__(self, threads: int, *, enabled: bool = True):
        self.requested = _threads_used(int(threads))
        self.enabled = bool(enabled) and self.requested > 1
        self.current = self.requested
        self.rates: dict[int, list[float]] = {}
        self.calls = 0  # measured calls
        self.interval = self.INTERVAL
        self.next_probe = self.FIRST_PROBE
        self.switches = 0
        self.steps_on: dict[int, int] = {}
        self.warm = 0

    def other(self) -> int:
        return 1 if self.current != 1 else self.requested

    def threads(self) -> int:
        """The thread count for the next call."""
        if not self.enabled:
            return self.requested
        return self.other() if self.calls >= self.next_probe else self.current

    def record(self, threads: int, wall_s: float, particle_steps: int, full: bool) -> None:
        """A finished call: ``threads`` used, its wall seconds, particles x steps, and whether it
        made its full number of steps."""
        self.steps_on[threads] = self.steps_on.get(threads, 0) + int(particle_steps)
        if not self.enabled or not full or particle_steps <= 0 or not wall_s > 0:
            return
        if self.warm < self.WARMUP:
            self.warm += 1
            return
        rate = wall_s / particle_steps
        self.rates.setdefault(threads, []).append(rate)
        del self.rates[threads][:-3]
        if threads == self.current:
            self.calls += 1
            return
        # a probe: switch if the other setting beats the current one's recent median
        mine = sorted(self.rates.get(self.current, []))
        if mine and rate < (1.0 - self.MARGIN) * mine[len(mine) // 2]:
            self.current = threads
            self.switches += 1
            self.interval = self.INTERVAL
        else:
            self.interval = min(2 * self.interval, self.MAX_INTERVAL)
        self.calls = 0
        self.next_probe = self.interval

    def mean_threads(self) -> float:
        """Threads averaged over the particle-steps of the run so far."""
        total = sum(self.steps_on.values())
        if total == 0:
            return float(self.requested)
        return sum(k * v for k, v in self.steps_on.items()) / total


# ----------------------------------------------------------------------------- memory


def _read_int(path: str) -> int | None:
    try:
        with open(path, encoding="ascii") as f:
            text = f.read().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


def _proc_status(key: str) -> int | None:
    """A ``kB`` field of /proc/self/status in bytes (e.g. VmSize)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_file_cache() -> int:
    try:
        with open("/sys/fs/cgroup/memory.stat", encoding="ascii") as f:
            for line in f:
                if line.startswith("file "):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _mem_available() -> int | None:
    """MemAvailable of /proc/meminfo in bytes, or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def available_memory(threads: int = 0) -> tuple[int | None, str]:
    """Bytes a run may still allocate, and what limits it (None, '' when unknown).

    The least of: MemAvailable (/proc/meminfo); RLIMIT_AS minus the address space in use (less the
    threads' stacks and arenas); a cgroup v2 memory.max minus memory.current.
    """
    cands: list[tuple[int, str]] = []
    avail = _mem_available()
    if avail is not None:
        cands.append((avail, "MemAvailable"))
    try:
        import resource

        soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY and soft > 0:
            used = _proc_status("VmSize") or 0
            room = soft - used - _threads_used(threads) * THREAD_BYTES
            cands.append((max(0, room), "the address-space limit (ulimit -v)"))
    except (ImportError, OSError, ValueError):
        pass
    limit = _read_int("/sys/fs/cgroup/memory.max")
    current = _read_int("/sys/fs/cgroup/memory.current")
    if limit is not None and current is not None:
        cache = _cgroup_file_cache()  # page cache counts in memory.current but is reclaimable
        cands.append((max(0, limit - current + cache), "the cgroup memory limit"))
    if not cands:
        return None, ""
    return min(cands)


def _site_box(params: Mapping[str, Any], nx: int, ny: int) -> tuple[int, int]:
    """Columns and rows of the box of lattice sites the geometry scratch covers (as
    ``site_box`` of sph2p_geometry.f90): the whole lattice with fill_air, else the blocks'
    bounding box with one site of slack."""
    if params["fill_air"]:
        return nx, ny
    dx = params["dx"]

    def index(r: float, n: int) -> int:
        return 1 if not r >= 1 else (n if r >= n else math.floor(r))

    ilo, ihi, jlo, jhi = nx + 1, 0, ny + 1, 0
    for k, shape in enumerate(params["block_shape"]):
        if shape == "rect":
            xa, xb = params["block_x0"][k], params["block_x1"][k]
            ya, yb = params["block_y0"][k], params["block_y1"][k]
        elif shape == "circle":
            x0, y0 = params["block_x0"][k], params["block_y0"][k]
            r = params["block_r"][k] * (1.0 + abs(params["block_eps"][k]))
            xa, xb, ya, yb = x0 - r, x0 + r, y0 - r, y0 + r
        else:
            continue
        ilo = min(ilo, index(xa / dx + 0.5 - 1.0, nx))
        ihi = max(ihi, index(xb / dx + 0.5 + 1.0, nx))
        jlo = min(jlo, index(ya / dx + 0.5 - 1.0, ny))
        jhi = max(jhi, index(yb / dx + 0.5 + 1.0, ny))
    if ihi < ilo or jhi < jlo:
        return 0, 0
    return ihi - ilo + 1, jhi - jlo + 1


def _has_air(params: Mapping[str, Any]) -> bool:
    if params["fill_air"]:
        return True
    return any(
        s and ph == 2 for s, ph in zip(params["block_shape"], params["block_phase"], strict=True)
    )


def _solid_outline_length(params: Mapping[str, Any]) -> tuple[float, bool]:
    """The total length (m) of the solids' outlines, as the core builds them (API solid_outline),
    and whether one of them moves."""
    import numpy as np

    rv, iv = schema.to_arrays(params)
    total, moving = 0.0, False
    for k, shape in enumerate(params["solid_shape"], start=1):
        if not shape:
            continue
        moving = moving or params["solid_motion"][k - 1] != "fixed"
        n, ax, ay, bx, by, _nx, _ny, ierr, errmsg = core().solid_outline(rv, iv, k, 65536)
        raise_for(int(ierr), errmsg, "solid_outline")
        n = int(n)
        total += float(np.hypot(bx[:n] - ax[:n], by[:n] - ay[:n]).sum())
    return total, moving


def memory_estimate(
    params: Mapping[str, Any], est: Mapping[str, Any] | None = None
) -> dict[str, int]:
    """Bytes each part of a run allocates; ``'total'`` is the peak (set-up or stepping).

    ``est`` holds the particle counts the core generates (:meth:`sph2p.Case.estimate`; asked of
    the core when not given: counting allocates nothing that grows with the tank).
    """
    if est is None:
        est = resolve(params)[1]
    dx = params["dx"]
    nf, nw = int(est["fluid"]), int(est["walls"])
    n = nf + nw
    W, H = params["tank_width"], params["tank_height"]
    nx = math.floor(W / dx + 1e-6)
    ny = math.floor(H / dx + 1e-6)
    h = params["h_over_dx"] * dx
    # cell grid: cells of 2h over the tank plus 4h on each side (twice the height without a lid)
    height = H if params["wall_top"] else 2 * H
    ncell = math.ceil((W + 8 * h) / (2 * h)) * math.ceil((height + 8 * h) / (2 * h))
    ng = 0
    if params["wall_model"] == "ghost":
        nl = math.ceil(2 * params["h_over_dx"])
        ilo_hi = nx + nl * (int(params["wall_left"]) + int(params["wall_right"]))
        ng = nl * (ilo_hi * (int(params["wall_bottom"]) + int(params["wall_top"])))
        ng += nl * ny * (int(params["wall_left"]) + int(params["wall_right"]))
    moving = False
    if params["wall_model"] == "ghost" and any(params["solid_shape"]):
        # the solids' ghost layers: nl layers along each solid's outline (the core's segments)
        length, moving = _solid_outline_length(params)
        ng += math.ceil(2 * params["h_over_dx"]) * math.ceil(length / dx)
    bx, by = _site_box(params, nx, ny)
    box = bx * by
    air = _has_air(params)
    air_sites = nf if params["fill_air"] else (nf if air else 0)  # an upper bound
    scratch = box * SCRATCH_BYTES_PER_SITE
    if air:
        scratch += box * SCRATCH_BYTES_PER_SITE_AIR + air_sites * SCRATCH_BYTES_PER_AIR_SITE
    # neighbour lists: every fluid particle's neighbours within 2h + skin (one particle per dx^2
    # in either phase); ghosts and walls lie in a band of about that width along the walls, so
    # their entries are bounded by half a disc per ghost or wall particle
    radius = (2.0 + float(params["neighbour_skin"])) * h
    per = math.pi * radius**2 / dx**2
    fluid_entries = nf * per
    wall_entries = (ng + nw) * 0.5 * per
    lists = (fluid_entries + wall_entries) * LIST_GROWTH * LIST_BYTES_PER_ENTRY
    if fluid_entries * LIST_GROWTH <= FAC_CACHE_MAX:
        lists += fluid_entries * LIST_GROWTH * FAC_BYTES_PER_ENTRY
    parts = {
        "python": n * PY_BYTES_PER_PARTICLE,
        "neighbour_lists": lists,
        "core_state": nf * CORE_BYTES_PER_FLUID + nw * CORE_BYTES_PER_WALL,
        "ghosts": ng * CORE_BYTES_PER_GHOST
        + (ng * CORE_BYTES_PER_MOVING_GHOST + nw * CORE_BYTES_PER_MOVING_WALL if moving else 0),
        "grid": (ncell + 1) * GRID_BYTES_PER_CELL,
        "geometry_scratch": scratch + 4 * n,  # + the api's ph(n)
        "fixed": FIXED_BYTES,
    }
    setup = parts["python"] + parts["geometry_scratch"] + nw * 24
    stepping = (
        parts["python"]
        + parts["core_state"]
        + parts["ghosts"]
        + parts["grid"]
        + parts["neighbour_lists"]
    )
    parts["total"] = int(max(setup, stepping) + parts["fixed"])
    return {k: int(v) for k, v in parts.items()}


def _human(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1024 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TB"  # pragma: no cover


def check_memory(
    case: Any, threads: int = 0, *, est: Mapping[str, Any] | None = None
) -> dict[str, int]:
    """Refuse a case that does not fit in the memory available (MemoryLimitError, CLI status 2).

    ``case`` is a :class:`~sph2p.case.Case` (or a params dict); ``est`` its particle counts (asked
    of the case, or of the core, when not given). Returns :func:`memory_estimate`.
    """
    params = case.params if hasattr(case, "params") else case
    if est is None and hasattr(case, "estimate"):
        est = case.estimate()
    need = memory_estimate(params, est)
    avail, what = available_memory(threads)
    if avail is not None and need["total"] > avail:
        big = max((k for k in need if k not in ("total", "fixed")), key=lambda k: need[k])
        n = (est or {}).get("total")
        count = f"{n:,} particles, " if n is not None else ""
        raise MemoryLimitError(
            f"dx = {params['dx']!r}: the run needs about {_human(need['total'])} ({count}"
            f"largest part: {big.replace('_', ' ')} {_human(need[big])}), more than memory allows "
            f"({_human(avail)} available under {what}); increase dx",
            param="dx",
            value=params["dx"],
        )
    return need


# ----------------------------------------------------------------------------- size and time


def run_estimate(
    params: Mapping[str, Any], est: Mapping[str, Any], threads: int = 0
) -> dict[str, Any]:
    """What a run of the case will be, as the core's plan (``sph2p_plan``) gives it to this driver
    and to the standalone solver alike: ``particles``, ``steps`` (CFL: dt = cfl h / c, c the
    largest sound speed of the resolved case: c0_water and, with air, c0_air; a lower bound, since
    viscosity, surface tension or fast flow shorten the step; an int, or a float beyond 1e15),
    ``dt`` (s), ``seconds`` (estimated wall time at 1.4e6 particle-steps/s per thread),
    ``threads``, ``chunk`` (steps per core call), ``frames`` (output times), ``summary`` (the
    line printed before a run) and ``notice`` (the large-run line, or None).
    """
    _, _, rv, iv = resolve(params)
    nthreads = _threads_used(threads)
    steps, dt, seconds, chunk, frames, summary, notice, ierr, errmsg = core().plan(
        rv, iv, int(est["fluid"]), int(est["walls"]), nthreads
    )
    raise_for(int(ierr), errmsg, "plan")
    steps = float(steps)
    return {
        "particles": int(est["fluid"]) + int(est["walls"]),
        "steps": int(steps) if steps < 1e15 else steps,
        "dt": float(dt),
        "seconds": float(seconds),
        "threads": nthreads,
        "chunk": int(chunk),
        "frames": int(frames),
        "summary": message(summary),
        "notice": message(notice) or None,
    }


def size_notice(params: Mapping[str, Any], est: Mapping[str, Any], threads: int = 0) -> str | None:
    """The line announcing a large run (particles, steps, estimated time), or None for a small
    one."""
    return run_estimate(params, est, threads)["notice"]


def preflight(case: Any, threads: int = 0, *, notice=None) -> dict[str, Any]:
    """Everything checked before a run: threads, memory; ``notice(line)`` gets the size line.

    Returns ``{'threads': n, 'memory': memory_estimate, 'notice': line or None}``.
    """
    threads = check_threads(threads)
    est = case.estimate()
    plan = run_estimate(case.params, est, threads)
    line = plan["notice"]
    if line and notice is not None:
        notice(line)
    need = check_memory(case, threads)
    return {"threads": threads, "memory": need, "notice": line, "plan": plan}
