"""``sph2p convert``: the standalone solver's raw stream (``.sphraw``) to the HDF5 layout
(+ ``.xmf``).

The stream is read once (:class:`~sph2p.raw.RawStream`): a stream the solver is still writing is
converted as it was at that moment, a consistent prefix of whole frames, and the HDF5 output says
so in its root attribute ``partial`` (``sph2p info`` shows it). The carried rates of frames that
have them (raw version 3) are converted too, so ``sph2p run --resume`` continues the output bit
for bit; a frame without them can only be resumed inexactly (``--inexact-resume``).
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

from .errors import BadFileError, CaseError, OutputError
from .filesafe import check_output_paths
from .hdf5 import H5Writer
from .results import Result

__all__ = ["Conversion", "convert", "convert_raw"]


@dataclass
class Conversion:
    """What :func:`convert_raw` did."""

    path: Path
    """The HDF5 output."""
    frames: int
    """Frames converted: the stream's complete frames when it was read."""
    t_last: float
    """Time of the last converted frame, s."""
    partial: str | None
    """Why the output holds only part of a run (the stream had no end record), else None."""
    carried: bool
    """Whether the last frame has the integrator's carried rates (an exact resume point)."""
    unreadable_probes: str | None = None
    """Why the case's probes cannot be read (a stream of an sph2p-solver from before it checked
    probes: e.g. a probe outside the tank, whose series are NaN), else None."""


def convert_raw(
    raw_path: str | os.PathLike, h5_path: str | os.PathLike, *, overwrite: bool = False
) -> Conversion:
    """Convert a standalone solver's raw output (``.sphraw``) to the HDF5 layout (+ ``.xmf``).

    An existing ``h5_path`` is refused unless ``overwrite`` (and then replaced only once the new
    file is whole); an ``h5_path`` (or its ``.xmf``) that is the input (or the input's ``.nml``)
    always is. A stream cut short or still being written (no end record) gives the frames complete
    when it was read, and the output is marked partial. When writing fails nothing
    half-converted is left: a new output is removed again, an earlier one stays as it was.
    """
    check_output_paths([h5_path], [raw_path], overwrite=overwrite)
    res = Result(raw_path)
    try:
        if res.format != "sphraw":
            raise BadFileError(f"{raw_path}: not a raw sph2p-solver output", path=str(raw_path))
        if not len(res):
            raise BadFileError(
                f"{raw_path}: has no complete frame to convert"
                + (f" ({res.truncated})" if res.truncated else ""),
                path=str(raw_path),
            )
        partial = None
        if res.truncated:
            partial = (
                f"converted from {raw_path} when it had no end record ({res.truncated}): "
                f"{len(res)} complete frames, t = {res.times[0]:g} .. {res.times[-1]:g} s"
            )
        w = H5Writer(
            h5_path,
            res.case,
            res.n_particles,
            overwrite=overwrite,
            inputs=[raw_path],
            program="sph2p convert",
            attrs={"partial": partial} if partial else None,
        )
        carried = False
        try:
            for fr in res:
                w.write_frame(fr.time, fr.step, fr, failed=fr.failed)
                carried = fr.get("carry") is not None
        except BaseException as e:
            # nothing half-converted stays: a new output is removed again, an overwrite leaves
            # the earlier file as it was (the input is still there to convert again)
            kept = w.close(complete=False, keep=False)
            if isinstance(e, OutputError):
                reason = e.message.partition("; the file keeps")[0]
                raise OutputError(f"{reason}; {kept}", path=e.path) from None
            if kept:
                with contextlib.suppress(AttributeError, TypeError):
                    e.kept = kept  # type: ignore[attr-defined]
            raise
        w.close()
        return Conversion(
            Path(h5_path), len(res), float(res.times[-1]), partial, carried, _probe_check(res.case)
        )
    finally:
        res.close()


def _probe_check(case) -> str | None:
    """The case checks (:func:`sph2p.probes.check_probes`: the core's, the probes' among them) on
    a converted case: what they refuse, or None."""
    from .probes import check_probes

    try:
        check_probes(case)
    except CaseError as e:
        return f"{e}; its series are measured as given (NaN where nothing is in reach)"
    except (KeyError, TypeError, IndexError):  # a stream from before probes: none declared
        return None
    return None


def convert(
    raw_path: str | os.PathLike, h5_path: str | os.PathLike, *, overwrite: bool = False
) -> Path:
    """:func:`convert_raw`, returning the path of the HDF5 output."""
    return convert_raw(raw_path, h5_path, overwrite=overwrite).path
