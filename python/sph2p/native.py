"""The compiled core: loading it, and turning its error codes into sph2p's exceptions.

The bottom of sph2p's Python modules: nothing here imports another sph2p module but
:mod:`sph2p.errors` (and the compiled extensions ``sph2p._core`` / ``sph2p._core_mpi``, loaded on
the first call). Every routine of the core returns ``ierr`` and a 512-byte ``errmsg``;
:func:`raise_for` maps them: 0 ok, 1 :class:`~sph2p.errors.CaseError`, 2
:class:`~sph2p.errors.SolverError`, 3 :class:`~sph2p.errors.MemoryLimitError`, 4
:class:`~sph2p.errors.OutputError`.
"""

from __future__ import annotations

import os
import re
from typing import Any

from .constants import CONST
from .errors import (
    CaseError,
    CoreNotAvailableError,
    MemoryLimitError,
    OutputError,
    SolverError,
    Sph2pError,
)

__all__ = [
    "ERR_ALLOC",
    "ERR_CASE",
    "ERR_IO",
    "ERR_OK",
    "ERR_SOLVER",
    "core",
    "core_mpi",
    "message",
    "raise_for",
]

ERR_OK, ERR_CASE, ERR_SOLVER, ERR_ALLOC, ERR_IO = (
    CONST[k] for k in ("ERR_OK", "ERR_CASE", "ERR_SOLVER", "ERR_ALLOC", "ERR_IO")
)


def _wait_policy() -> None:
    """Before the core (and with it the OpenMP runtime) is first loaded, threads are told to sleep
    rather than spin while they wait (``OMP_WAIT_POLICY=passive``) unless the user chose a policy
    (``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` set): with another process on one of two cores, a
    spinning thread holds the core its partner needs at every barrier, and a 2-thread run of 54k
    particles took 30 s against 8.9 s on one thread; passive waiting made it 5.4 s. On an idle
    machine the two policies measured the same at 54k particles and 8 % apart at 4k."""
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "passive"


def core() -> Any:
    """The compiled core ``sph2p._core`` (raises CoreNotAvailableError if it is not built)."""
    _wait_policy()
    try:
        from . import _core  # type: ignore[attr-defined,unused-ignore]
    except ImportError as e:
        raise CoreNotAvailableError(
            f"the compiled core sph2p._core is not available ({e}); build and install sph2p "
            "with `pip install --no-build-isolation -e .` (or `pip install .`)"
        ) from None
    # f2py puts the routines of a Fortran module under the module's name (sph2p_api); the
    # contract's flat spelling (_core.resolve) is accepted too.
    return getattr(_core, "sph2p_api", _core)


def core_mpi() -> Any:
    """The MPI-enabled core ``sph2p._core_mpi``: the API of ``sph2p._core``, whose ``advance``
    splits each call over the ranks (raises CoreNotAvailableError when sph2p was built without
    MPI)."""
    core()  # the OpenMP wait policy, set before the runtime loads
    try:
        from . import _core_mpi  # type: ignore[attr-defined,unused-ignore]
    except ImportError as e:
        raise CoreNotAvailableError(
            f"more than one MPI rank, but sph2p was built without MPI (sph2p._core_mpi: {e}); "
            "build it with `bash scripts/setup.sh --mpi` (pip install -Csetup-args=-Dmpi=enabled .)"
            " or run on one process"
        ) from None
    return getattr(_core_mpi, "sph2p_api", _core_mpi)


def message(errmsg: Any) -> str:
    """The core's 512-byte errmsg (bytes, str or a numpy char array) as one stripped line."""
    if hasattr(errmsg, "tobytes"):
        errmsg = errmsg.tobytes()
    if isinstance(errmsg, bytes):
        errmsg = errmsg.decode("utf-8", errors="replace")
    return " ".join(str(errmsg).replace("\x00", " ").split())


_PARAM_FIRST = re.compile(r"([a-z][a-z0-9_]*)(?:\(\d+\))? = ")


def raise_for(ierr: int, errmsg: Any, what: str, **solver: Any) -> None:
    """Turn a nonzero ``ierr`` of the core into the matching exception (``solver``: the fields of a
    :class:`SolverError`, from the core's integer ``info``)."""
    if ierr == ERR_OK:
        return
    text = message(errmsg) or f"{what} failed (ierr = {ierr})"
    if ierr == ERR_CASE:
        # the core's case messages start with the parameter, as Python's do: "name(k) = value: why"
        m = _PARAM_FIRST.match(text)
        raise CaseError(text, param=m.group(1) if m else None)
    if ierr == ERR_SOLVER:
        raise SolverError.from_core(text, **solver)
    if ierr == ERR_ALLOC:
        raise MemoryLimitError(text, param="dx")
    if ierr == ERR_IO:
        raise OutputError(text)
    raise Sph2pError(f"{what}: unexpected ierr = {ierr}: {text}")
