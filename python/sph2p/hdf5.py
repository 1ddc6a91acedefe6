"""sph2p's HDF5 output: the layout, reading it (:class:`H5Index`) and writing it
(:class:`H5Writer`).

Layout (one file per run)
-------------------------
Root attributes: ``case`` (JSON of the resolved parameters), ``sph2p_version``, ``format``
(``'sph2p-hdf5'``), ``format_version`` (1), ``n_particles``, ``concentration`` and, on a
conversion of a raw stream that had no end record, ``partial`` (why, and how many frames).
``/frames/NNNNNN`` (6 digits, from 000000), one group per output time, attributes ``time`` (s),
``step`` (step counter), ``complete`` (set last: a frame without it was cut short by a kill and is
ignored) and, on the last frame of a failed run, ``failed`` (the solver's message). Datasets, 1-D of
length n: ``x, y`` (m), ``u, v`` (m/s), ``rho`` (kg/m^3), ``p`` (Pa), ``mass`` (kg/m) float64,
``phase`` int8 (0 wall, 1 water, 2 air), ``conc`` float64 when ``concentration`` is on, and
``carry`` (n, 7) float64, the rates the symplectic integrator carries into the next step (so a
resume continues bit for bit). Two virtual datasets (no extra storage) serve the XDMF file: ``xyz``
(n, 3) = (x, y, 0) and ``velocity`` (n, 3) = (u, v, 0). ``/xdmf/connectivity`` (n, 1) int32
lists the vertices.

``/probes/KK`` (the case's probe slot k in two digits, from 01; only for a case with probes,
:mod:`sph2p.probes`), one group per probe, attributes ``kind`` ('pressure' or 'gauge'), ``x``,
``y``, ``size`` (m), ``phase`` and ``unit`` ('Pa' or 'm'); datasets ``time`` (s) and ``value``
(float64, NaN where the probe read nothing), row k for frame k. A frame's rows are written in the
same step as the frame, before its ``complete`` mark: rows of a frame cut short are ignored by
readers and rewritten by a resume, so the series of a resumed run is that of an uninterrupted one.

The file is closed after every frame, so a run killed at any time leaves a readable file with
every complete frame. ``NAME.xmf`` beside ``NAME.h5`` (:mod:`sph2p.xdmf`) lets ParaView (or
meshio) open it as a time series of particle clouds.

Safety (:mod:`sph2p.filesafe`): one writer per file (its lock); every frame is written into space
reserved first, so a full disk is found before the file is touched and the file keeps its complete
frames; a resume changes nothing in the file until its first frame is written (a refused resume
leaves it as it was); frames are written under the frame lock that sph2p's readers take. (HDF5's
SWMR mode cannot be used: it forbids creating groups, which is how frames are added, and a killed
SWMR writer leaves a file that plain readers refuse until ``h5clear`` is run on it.)
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from .errors import BadFileError, CaseError, OutputError, OutputExistsError, one_line
from .filesafe import (
    OutputLock,
    check_output_paths,
    frame_lock,
    is_no_room,
    link_new,
    replace,
    reserve,
    sweep_stale_tmp,
    temp_path,
    write_all,
    xdmf_path,
)
from .frame import FLOAT_FIELDS, NCARRY, Frame
from .probes import Probe, measure, probes_of
from .xdmf import XdmfAppender, write_xdmf

__all__ = ["FORMAT", "FORMAT_VERSION", "H5_ERRORS", "HDF5_MAGIC", "H5Index", "H5Writer"]

FORMAT = "sph2p-hdf5"
FORMAT_VERSION = 1
HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
H5_ERRORS = (OSError, LookupError, ValueError, RuntimeError, TypeError, AttributeError)
"""What h5py raises on a truncated, corrupt or crafted file."""


def frame_name(k: int) -> str:
    """The group name of frame ``k``: 6 digits."""
    return f"{k:06d}"


# ----------------------------------------------------------------------------- reading


class H5Index:
    """The complete frames of an sph2p HDF5 output, read once (``case``, ``case_text``,
    ``version``, ``n_particles``, ``names``, ``times``, ``steps``, ``frame_failed``, ``failed``,
    ``partial``: why the file holds only part of a run, e.g. a conversion of a stream being
    written, else None)."""

    def __init__(self, path: str | os.PathLike):
        import h5py

        self.path = Path(path)
        try:
            with (
                frame_lock(self.path, exclusive=False),
                h5py.File(self.path, "r", locking=False) as f,
            ):
                self._read(f)
        except BadFileError:
            raise
        except H5_ERRORS as e:  # h5py raises many kinds on a crafted or truncated file
            raise BadFileError(
                f"{self.path}: unreadable HDF5 output (truncated or corrupt: {one_line(e)})",
                path=str(self.path),
            ) from None

    def _read(self, f) -> None:
        import h5py

        frames = f.get("frames")
        if not isinstance(frames, h5py.Group) or "case" not in f.attrs:
            raise BadFileError(
                f"{self.path}: an HDF5 file but not an sph2p output "
                "(no /frames group or case attribute)",
                path=str(self.path),
            )
        self.case_text = as_str(f.attrs["case"])
        try:
            self.case = json.loads(self.case_text)
        except ValueError:
            raise BadFileError(
                f"{self.path}: the case attribute is not valid JSON", path=str(self.path)
            ) from None
        if not isinstance(self.case, dict):
            raise BadFileError(
                f"{self.path}: the case attribute is not a JSON object", path=str(self.path)
            )
        self.version = as_str(f.attrs.get("sph2p_version", ""))
        self.partial = as_str(f.attrs.get("partial")) or None
        self.n_particles = _as_count(f.attrs.get("n_particles", 0), "n_particles")
        entries = []
        for name in frames:
            g = frames[name]
            if not (name.isdigit() and isinstance(g, h5py.Group)):
                continue  # not a frame of this layout
            if not _frame_complete(g, self.n_particles):
                continue
            entries.append(
                (
                    int(name),
                    name,
                    _as_float(g.attrs["time"], f"frame {name} time"),
                    int(_as_float(g.attrs["step"], f"frame {name} step")),
                    as_str(g.attrs.get("failed")) or None,
                )
            )
        entries.sort()
        self.names = [e[1] for e in entries]
        self.times = np.array([e[2] for e in entries], dtype=np.float64)
        self.steps = np.array([e[3] for e in entries], dtype=np.int64)
        self.frame_failed = [e[4] for e in entries]
        self.failed = entries[-1][4] if entries else None

    def __len__(self) -> int:
        return len(self.names)

    def probe_values(self) -> dict[str, np.ndarray]:
        """The stored probe series, probe group name (``'01'``) -> values at the complete frames
        (float64, aligned with :attr:`names`; NaN for a frame without a row). Empty when the file
        has no ``/probes``."""
        import h5py

        out: dict[str, np.ndarray] = {}
        try:
            with (
                frame_lock(self.path, exclusive=False),
                h5py.File(self.path, "r", locking=False) as f,
            ):
                grp = f.get("probes")
                if not isinstance(grp, h5py.Group):
                    return out
                rows = np.array([int(n) for n in self.names], dtype=np.int64)
                for name in grp:
                    g = grp[name]
                    if not isinstance(g, h5py.Group) or "value" not in g:
                        continue
                    v = np.asarray(g["value"][()], dtype=np.float64).reshape(-1)
                    vals = np.full(rows.size, np.nan)
                    have = rows < v.size
                    vals[have] = v[rows[have]]
                    out[name] = vals
        except H5_ERRORS as e:
            raise BadFileError(
                f"{self.path}: probes unreadable ({one_line(e)})", path=str(self.path)
            ) from None
        return out

    def frame(self, k: int) -> Frame:
        """Frame ``k`` (0-based, in range)."""
        import h5py

        name = self.names[k]
        try:
            with (
                frame_lock(self.path, exclusive=False),
                h5py.File(self.path, "r", locking=False) as f,
            ):
                g = f["frames"][name]
                keys = (*FLOAT_FIELDS, "phase", "conc", "carry")
                fields = {key: g[key][()] for key in keys if key in g}
        except H5_ERRORS as e:
            raise BadFileError(
                f"{self.path}: frame {name} unreadable ({one_line(e)})", path=str(self.path)
            ) from None
        n = self.n_particles
        carry = fields.pop("carry", None)
        if carry is not None:
            # the integrator's carried rates (n x 7); a frame without them resumes with fresh rates
            good = isinstance(carry, np.ndarray) and carry.ndim == 2 and carry.shape[1] == NCARRY
            if good and (not n or carry.shape[0] == n) and carry.dtype.kind == "f":
                fields["carry"] = carry
        for key, a in fields.items():
            if key == "carry":
                continue
            ok = isinstance(a, np.ndarray) and a.ndim == 1 and (not n or a.shape == (n,))
            kind = "iub" if key == "phase" else "fiu"
            if not ok or a.dtype.kind not in kind:
                raise BadFileError(
                    f"{self.path}: frame {name} dataset {key} is not a numeric vector of "
                    f"{n} values",
                    path=str(self.path),
                )
            if key != "phase" and a.dtype != np.float64:
                fields[key] = a.astype(np.float64)
        return Frame(k, self.times[k], self.steps[k], fields, self.frame_failed[k])


def _frame_complete(g, n: int) -> bool:
    try:
        if not int(g.attrs.get("complete", 0)):
            return False
        if "time" not in g.attrs or "step" not in g.attrs:
            return False
        for key in (*FLOAT_FIELDS, "phase"):
            if key not in g or (n and g[key].shape != (n,)):
                return False
    except H5_ERRORS:  # a crafted group (datasets that are groups, odd attributes): not a frame
        return False
    return True


def _as_count(v: Any, what: str) -> int:
    """A non-negative integer attribute (a crafted file may hold anything)."""
    try:
        arr = np.asarray(v)
        if arr.shape != () or arr.dtype.kind not in "iu" or int(arr) < 0:
            raise ValueError
        return int(arr)
    except (TypeError, ValueError):
        raise ValueError(f"attribute {what} is not a count: {v!r}"[:200]) from None


def _as_float(v: Any, what: str) -> float:
    try:
        arr = np.asarray(v)
        if arr.shape != () or arr.dtype.kind not in "iuf":
            raise ValueError
        return float(arr)
    except (TypeError, ValueError):
        raise ValueError(f"{what} is not a number: {v!r}"[:200]) from None


def as_str(v: Any) -> str:
    """An attribute as text (bytes decoded, 0-d arrays unwrapped, None as '')."""
    if v is None:
        return ""
    if isinstance(v, bytes):
        return v.decode("utf-8", errors="replace")
    if isinstance(v, np.ndarray) and v.shape == ():
        return as_str(v[()])
    return str(v)


# ----------------------------------------------------------------------------- writing


class H5Writer:
    """Write an sph2p HDF5 output frame by frame (and keep its ``.xmf`` up to date).

    Parameters
    ----------
    path : path of the ``.h5`` file.
    case : resolved parameters (dict), stored as JSON in the root attribute ``case``.
    n : number of particles.
    resume : keep an existing file and append to it (see :meth:`resume_point`); a missing file is
        created. Nothing in the file changes until the first frame is written.
    overwrite : replace an existing file (and its ``.xmf``). The new output is written beside it
        under a temporary name (``NAME.PID.XXXXXXXX.tmp``) and put over it, atomically, by
        :meth:`close` once it is whole; a writer that ends otherwise (``close(complete=False)``:
        an error, a signal) leaves the earlier file exactly as it was and keeps the new frames as
        ``STEM.unfinished.SUFFIX`` (:attr:`kept` says so). Without ``overwrite`` (and without
        ``resume``) an existing output is refused with :class:`BadFileError`.
    inputs : files the caller reads (e.g. the case file): the output may never be one of them.
    xdmf : also write ``NAME.xmf`` (default True).
    program : named in the lock file (``NAME.h5.lock``) while the writer lives.
    attrs : more root attributes (text) of a new file, e.g. ``partial``.

    The writer holds the output's lock from construction to :meth:`close` (also called on ``with``
    exit, complete when the block ended without an exception, and at garbage collection, not
    complete). A new file that ends without a complete frame is removed, so no error leaves an
    empty output behind.
    """

    FRAME_RESERVE_SLACK = 1 << 20
    """Bytes reserved beyond a frame's data for its metadata (group, headers, B-tree nodes)."""

    def __init__(
        self,
        path: str | os.PathLike,
        case: Mapping[str, Any],
        n: int,
        *,
        resume: bool = False,
        xdmf: bool = True,
        overwrite: bool = False,
        inputs: Iterable[str | os.PathLike | None] = (),
        program: str = "sph2p",
        attrs: Mapping[str, str] | None = None,
    ):
        self.path = Path(path)
        self.attrs = dict(attrs or {})
        self.n = int(n)
        self.case = dict(case)
        self.concentration = bool(self.case.get("concentration", False))
        self.xdmf = xdmf
        self._xmf = XdmfAppender(self.path, self.n, concentration=self.concentration)
        self.probes: list[Probe] = probes_of(self.case)
        """The case's probes, measured in every frame written (:mod:`sph2p.probes`)."""
        self._probe_rows_current = False  # every earlier frame has its probe rows (after a write)
        self._frames: list[tuple[str, float]] = []  # (group name, time) of complete frames
        self._pending: dict[str, Any] | None = None  # resume changes, applied with the 1st frame
        self._lock: OutputLock | None = None
        self._last: Frame | None = None
        self._last_step: int | None = None
        self._file = self.path  # where the frames go: the output, or a file beside it
        self._replaces = False  # an overwrite of an existing file, written beside it
        self._created = False  # this writer made the file (not a resume)
        self._closed = False
        self.kept: str | None = None
        """After :meth:`close`: what an unfinished overwrite left and where (None otherwise)."""
        if self.path.suffix.lower() == ".xmf":
            raise BadFileError(
                f"{self.path}: give the .h5 path; the .xmf is written beside it",
                path=str(self.path),
            )
        if self.path.is_dir():
            raise BadFileError(
                f"{self.path}: is a directory, not an output file", path=str(self.path)
            )
        parent = self.path.parent
        if not parent.is_dir():
            raise BadFileError(
                f"{self.path}: cannot write the output: directory {parent} does not exist",
                path=str(self.path),
            )
        resuming = resume and self.path.exists()
        check_output_paths(
            [self.path],
            inputs,
            overwrite=overwrite,
            allow=[self.path, xdmf_path(self.path)] if resuming else (),
        )
        self._lock = OutputLock(self.path, program)
        try:
            sweep_stale_tmp(xdmf_path(self.path))
            sweep_stale_tmp(self.path)
            if resuming:
                self._open_existing()
            elif overwrite and (self.path.exists() or self.path.is_symlink()):
                # the earlier file stays untouched until this one is whole (close)
                self._replaces = True
                self._file = temp_path(self.path)
                self._create(self._file, link=False)
            else:
                self._create(self.path, link=True)
        except BaseException:
            self.close(complete=False)
            raise

    def _header_image(self) -> bytes:
        """The new file's bytes before its first frame (built in memory: writing it to the disk
        is then one checked write into reserved space, which HDF5 cannot do for itself: a full
        disk made h5py fail at close and the interpreter crash at exit)."""
        import io

        import h5py

        buf = io.BytesIO()
        with h5py.File(buf, "w") as f:
            f.attrs["case"] = json.dumps(self.case)
            f.attrs["sph2p_version"] = __version__
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["n_particles"] = self.n
            f.attrs["concentration"] = self.concentration
            for key, value in self.attrs.items():
                f.attrs[key] = str(value)
            f.create_group("frames")
            f.create_dataset(
                "xdmf/connectivity", data=np.arange(self.n, dtype=np.int32).reshape(self.n, 1)
            )
        return buf.getvalue()

    def _create(self, target: Path, *, link: bool) -> None:
        """Write the header to ``target``: under a temporary name first, then linked to the name
        when ``link`` (a reader never sees a half-made file, and a file that appeared since the
        checks is not replaced); ``target`` is the temporary name itself otherwise."""
        image = self._header_image()
        tmp = temp_path(self.path) if link else target
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
        except OSError as e:
            cls = OutputError if is_no_room(e) else BadFileError
            raise cls(
                f"{self.path}: cannot write the output ({e.strerror})", path=str(self.path)
            ) from None
        ok = False
        try:
            reserve(tmp, len(image), "the header", "nothing: it is not created", name=self.path)
            try:
                write_all(tmp, image)
            except OSError as e:
                raise OutputError(
                    f"{self.path}: writing the header failed ({e.strerror})", path=str(self.path)
                ) from None
            if link:
                try:
                    link_new(tmp, self.path)
                except FileExistsError:
                    raise OutputExistsError(
                        f"{self.path}: appeared while starting (another run?); choose another "
                        "output",
                        path=str(self.path),
                    ) from None
                except OSError as e:
                    raise BadFileError(
                        f"{self.path}: cannot write the output ({e.strerror})", path=str(self.path)
                    ) from None
                self._created = True
            ok = True
        finally:
            if link or not ok:
                with contextlib.suppress(OSError):
                    tmp.unlink()
        if self.xdmf and not self._replaces:
            try:
                self._xmf.start(self._frames)
            except BaseException:
                with contextlib.suppress(OSError):
                    self.path.unlink()  # nothing of this run stays behind
                self._created = False
                raise

    # --- resume
    def _open_existing(self) -> None:
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(HDF5_MAGIC))
        except OSError as e:
            raise BadFileError(
                f"cannot resume: {self.path}: cannot read ({e.strerror})", path=str(self.path)
            ) from None
        if head != HDF5_MAGIC:
            raise BadFileError(
                f"cannot resume {self.path}: not an HDF5 output", path=str(self.path)
            )
        try:
            res = H5Index(self.path)
        except BadFileError as e:
            raise BadFileError(f"cannot resume: {e}", path=str(self.path)) from None
        if res.n_particles != self.n:
            raise CaseError(
                f"cannot resume {self.path}: it holds {res.n_particles} particles, "
                f"this case has {self.n}; run without --resume or pick another -o"
            )
        ignore = {"t_end", "dt_out", "name"}
        for key, new in self.case.items():
            if key in ignore:
                continue
            old = res.case.get(key, new)
            if old != new:
                raise CaseError(
                    f"cannot resume {self.path}: parameter {key} is {new!r} here but {old!r} in "
                    "the file; run without --resume or pick another -o",
                    param=key,
                    value=new,
                )
        # nothing is changed yet: the cut-short frames are dropped and the case attribute (t_end
        # and dt_out may differ) rewritten with the first new frame, so a resume refused after
        # this point (e.g. a t_end the file already passed) leaves the file as it was
        self._pending = {"drop": True, "case": json.dumps(self.case)}
        self._frames = list(zip(res.names, (float(t) for t in res.times), strict=True))
        self._last = res.frame(len(res) - 1) if len(res) else None

    def _apply_pending(self, f) -> None:
        if not self._pending:
            return
        complete = {name for name, _t in self._frames}
        for name in list(f["frames"]):
            if name not in complete:
                del f["frames"][name]  # a frame cut short by the kill
        f.attrs["case"] = self._pending["case"]
        if "partial" in f.attrs:
            del f.attrs["partial"]  # a partial conversion is being continued

    def resume_point(self) -> Frame | None:
        """The last complete frame of the file being resumed (None for a new file)."""
        return self._last

    @property
    def n_frames(self) -> int:
        """Complete frames in the file."""
        return len(self._frames)

    @property
    def last_step(self) -> int | None:
        """Step counter of the last frame written, or None."""
        if self._last_step is None and self._last is not None:
            return self._last.step
        return self._last_step

    # --- frames
    def _reserve(self, nbytes: int, what: str) -> None:
        if self.n_frames == 0 and (self._created or self._replaces):
            # a new output (or an overwrite's file beside the earlier one) without a complete
            # frame is removed when the writer closes: say so, not "its 0 complete frames"
            keeps = (
                "nothing (the new run's file beside it is removed)"
                if self._replaces
                else "nothing: it is removed"
            )
        else:
            keeps = f"its {_frames(self.n_frames)}"
        reserve(self._file, nbytes, what, keeps, name=self.path)

    def _frame_bytes(self) -> int:
        per = 8 * len(FLOAT_FIELDS) + 1 + (8 if self.concentration else 0)
        return per * self.n + self.FRAME_RESERVE_SLACK

    def write_frame(
        self, time: float, step: int, arrays: Mapping[str, Any], *, failed: str | None = None
    ) -> int:
        """Append one frame; returns its index. ``arrays`` has x, y, u, v, rho, p, mass, phase
        (and conc when concentration is on, carry when the integrator carries rates). The file
        is closed again before returning.

        Raises :class:`OutputError` when the frame cannot be written (the disk is full): the file
        then holds exactly the frames it had before."""
        import h5py

        if self._lock is None or not self._lock.held:
            raise OutputError(f"{self.path}: the writer is closed", path=str(self.path))
        k = (int(self._frames[-1][0]) + 1) if self._frames else 0
        name = frame_name(k)
        data = {key: _vec(arrays[key], np.float64, self.n, key) for key in FLOAT_FIELDS}
        data["phase"] = _vec(arrays["phase"], np.int8, self.n, "phase")
        if self.concentration:
            data["conc"] = _vec(arrays["conc"], np.float64, self.n, "conc")
        if arrays.get("carry") is not None:
            # the rates the symplectic integrator carries into the next step (n x 7: ax, ay, drho,
            # dconc, xv, yv, mumax), so --resume continues bit for bit
            data["carry"] = np.ascontiguousarray(arrays["carry"], dtype=np.float64)
        readings = measure(self.probes, data, self.case, time=time) if self.probes else None
        with frame_lock(self._file, exclusive=True, wait_s=5.0):
            extra = data["carry"].nbytes if "carry" in data else 0
            if self.probes:
                # a row per probe and dataset, a new chunk of each; before the first write the
                # rows of every earlier frame (those of a file from before probes are measured)
                rows = 1 if self._probe_rows_current else k + 1
                extra += len(self.probes) * 2 * (8 * rows + 4096)
            self._reserve(self._frame_bytes() + extra, f"frame {name}")
            try:
                with h5py.File(self._file, "a", locking=False) as f:
                    self._apply_pending(f)
                    frames = f.require_group("frames")
                    if name in frames:  # left over from a cut-short write
                        del frames[name]
                    g = frames.create_group(name)
                    g.attrs["time"] = float(time)
                    g.attrs["step"] = np.int64(step)
                    dsets = {key: g.create_dataset(key, data=val) for key, val in data.items()}
                    _virtual3(g, "xyz", dsets["x"], dsets["y"], self.n)
                    _virtual3(g, "velocity", dsets["u"], dsets["v"], self.n)
                    if failed:
                        g.attrs["failed"] = str(failed)
                    if readings is not None:
                        self._write_probes(f, k, float(time), readings)
                    g.attrs["complete"] = np.int8(1)  # last: marks the frame whole
                    f.flush()
            except (OSError, RuntimeError, ValueError, KeyError) as e:
                raise OutputError(
                    f"{self.path}: writing frame {name} failed ({one_line(e)})",
                    path=str(self.path),
                ) from None
        self._pending = None
        self._probe_rows_current = True
        self._frames.append((name, float(time)))
        self._last_step = int(step)
        if self.xdmf and not self._replaces:
            self._xmf.append(name, float(time), self._frames)  # O(1): the new grid, the tail
        return k

    def _write_probes(self, f, k: int, time: float, readings: np.ndarray) -> None:
        """Row ``k`` of every probe's series (inside the session that writes frame ``k``): the
        rows from a cut-short frame are dropped first, and rows missing for earlier frames (a
        file from before probes) are measured from those frames."""
        grp = f.require_group("probes")
        rows = {}
        for pr in self.probes:
            if pr.name not in grp:
                g = grp.create_group(pr.name)
                for key in ("kind", "unit"):
                    g.attrs[key] = getattr(pr, key)
                for key in ("x", "y", "size"):
                    g.attrs[key] = float(getattr(pr, key))
                g.attrs["phase"] = np.int8(pr.phase)
                for key in ("time", "value"):
                    g.create_dataset(
                        key, shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,)
                    )
            rows[pr.name] = grp[pr.name]["value"].shape[0]
        for i in range(min(min(rows.values()), k), k):  # earlier frames without their rows
            name = frame_name(i)
            old = f["frames"].get(name)
            ok = old is not None and _frame_complete(old, self.n)
            t_old = float(old.attrs["time"]) if ok else np.nan
            past = (
                measure(
                    self.probes,
                    {key: old[key][()] for key in (*FLOAT_FIELDS, "phase")},
                    self.case,
                    time=t_old,
                )
                if ok
                else np.full(len(self.probes), np.nan)
            )
            for pr, v in zip(self.probes, past, strict=True):
                g = grp[pr.name]
                if g["value"].shape[0] <= i:
                    for key, val in (("time", t_old), ("value", v)):
                        g[key].resize((i + 1,))
                        g[key][i] = val
        for pr, v in zip(self.probes, readings, strict=True):
            g = grp[pr.name]
            for key, val in (("time", time), ("value", float(v))):
                g[key].resize((k + 1,))  # also drops rows beyond k (a frame cut short)
                g[key][k] = val

    def mark_failed(self, message: str) -> None:
        """Set the ``failed`` attribute on the last frame (its state is the last good one)."""
        import h5py

        if not self._frames:
            return
        with frame_lock(self._file, exclusive=True, wait_s=5.0):
            self._reserve(self.FRAME_RESERVE_SLACK, "the failure message")
            try:
                with h5py.File(self._file, "a", locking=False) as f:
                    self._apply_pending(f)
                    f["frames"][self._frames[-1][0]].attrs["failed"] = str(message)
            except (OSError, RuntimeError, ValueError, KeyError) as e:
                raise OutputError(
                    f"{self.path}: writing the failure message failed ({one_line(e)})",
                    path=str(self.path),
                ) from None
        self._pending = None

    def _write_xdmf(self, h5: Path | None = None) -> None:
        write_xdmf(h5 or self.path, self._frames, self.n, concentration=self.concentration)

    def close(self, complete: bool = True, *, keep: bool = True) -> str | None:
        """End the writer and release the output's lock; returns :attr:`kept`.

        ``complete``: the run ended whole, so an overwrite's new file now replaces the earlier one
        (one ``rename``). Otherwise the earlier file stays as it was, and the new frames are kept
        (``keep``) as ``STEM.unfinished.SUFFIX`` (with its ``.xmf``), or dropped; a new output
        without a complete frame (or any, when not ``keep``) is removed.
        """
        if self.__dict__.get("_closed", True):
            return self.__dict__.get("kept")
        self._closed = True
        try:
            if self._replaces:
                if complete:
                    self._commit()
                else:
                    self._keep_unfinished(keep)
            elif self._created and not complete and not (keep and self._frames):
                for p in (self.path, xdmf_path(self.path)):
                    with contextlib.suppress(OSError):
                        p.unlink()
                if self._frames:
                    self.kept = f"{self.path} is removed again (nothing half-written is left)"
        finally:
            lock = self.__dict__.get("_lock")
            if lock is not None:
                lock.release()
        return self.kept

    def _commit(self) -> None:
        try:
            replace(self._file, self.path)
        except OSError as e:
            self._keep_unfinished(True)
            raise OutputError(
                f"{self.path}: cannot put the new output in place ({e.strerror}); {self.kept}",
                path=str(self.path),
            ) from None
        self._file = self.path
        self._replaces = False
        if self.xdmf:
            self._xmf.start(self._frames)  # once per run: the .xmf of the file now in place

    def _keep_unfinished(self, keep: bool) -> None:
        earlier = f"{self.path} is unchanged (the earlier result)"
        if not (keep and self._frames):
            with contextlib.suppress(OSError):
                self._file.unlink()
            self.kept = earlier
            return
        stem, suffix = self.path.stem, self.path.suffix
        for k in range(1, 1000):
            tag = "unfinished" if k == 1 else f"unfinished-{k}"
            name = self.path.with_name(f"{stem}.{tag}{suffix}")
            if name.exists() or xdmf_path(name).exists():
                continue
            try:
                link_new(self._file, name)
            except FileExistsError:
                continue
            except OSError:
                break
            with contextlib.suppress(OSError):
                self._file.unlink()
            if self.xdmf:
                with contextlib.suppress(OutputError):
                    self._write_xdmf(name)
            t0, t1 = self._frames[0][1], self._frames[-1][1]
            self.kept = (
                f"{earlier}; this run's {_frames(len(self._frames))} (t = {t0:g} .. {t1:g} s) "
                f"are in {name} (continue it with -o {name} --resume)"
            )
            return
        self.kept = f"{earlier}; this run's {_frames(len(self._frames))} are in {self._file}"

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(complete=exc_type is None)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close(complete=False)


def _frames(k: int) -> str:
    return f"{k} complete frame" + ("" if k == 1 else "s")


def _vec(a: Any, dtype, n: int, name: str) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=dtype)
    if out.shape != (n,):
        raise ValueError(f"field {name}: shape {out.shape}, expected ({n},)")
    return out


def _virtual3(g, name: str, a, b, n: int) -> None:
    """(n, 3) virtual dataset (a, b, 0) over two datasets of the same group: no extra storage."""
    import h5py

    layout = h5py.VirtualLayout(shape=(n, 3), dtype=np.float64)
    layout[:, 0] = h5py.VirtualSource(a)
    layout[:, 1] = h5py.VirtualSource(b)
    g.create_virtual_dataset(name, layout, fillvalue=0.0)
