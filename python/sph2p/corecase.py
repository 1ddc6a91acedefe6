"""A case as the compiled core sees it: resolved once (checks, particle counts, automatic values).

Below :mod:`sph2p.case` and :mod:`sph2p.resources` (both ask the core through here) and above
:mod:`sph2p.schema` (the table that turns parameters into the core's arrays) and
:mod:`sph2p.native` (the loader and the error map).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import schema
from .native import core, raise_for

__all__ = ["read_text", "same_reading", "resolve"]


def resolve(params: Mapping[str, Any]):
    """Let the core resolve a (checked) case once.

    Returns ``(resolved, counts, rv, iv)``: every parameter with the automatic values filled in,
    ``{'fluid', 'walls', 'total'}`` particle counts, and the case as the core's arrays (float64 rv,
    int32 iv; see :func:`schema.to_arrays`) to pass to ``init_particles`` and ``advance``.
    Raises :class:`~sph2p.errors.CaseError` (or :class:`~sph2p.errors.MemoryLimitError`) for a
    case the core refuses.
    """
    api = core()
    rv, iv = schema.to_arrays(params)
    nfluid, nwall, ierr, errmsg = api.resolve(rv, iv)
    raise_for(int(ierr), errmsg, "resolve")
    counts = {"fluid": int(nfluid), "walls": int(nwall), "total": int(nfluid) + int(nwall)}
    return schema.from_arrays(rv, iv, params), counts, rv, iv


def read_text(text: str, source: str):
    """The core's reading of a case file's ``text`` (the reader sph2p-solver uses), as its
    ``(rv, iv)``; raises :class:`~sph2p.errors.CaseError` with the core's message for a file the
    core refuses."""
    import numpy as np

    api = core()
    data = np.frombuffer(text.encode("utf-8", errors="replace"), dtype=np.uint8).astype(np.int32)
    name = np.frombuffer(source.encode("utf-8", errors="replace"), dtype=np.uint8).astype(np.int32)
    rv, iv = schema.to_arrays(schema.defaults())
    ierr, errmsg = api.case_text(data if data.size else np.zeros(1, np.int32), name, rv, iv)
    raise_for(int(ierr), errmsg, "case_text")
    return rv, iv


def same_reading(params: Mapping[str, Any], text: str, source: str) -> None:
    """Refuse (CaseError) a case file that Python's parser (``params``, from ``text``) and the
    core's reader do not read alike: the core's verdict first (its message for a file it
    refuses), then the first parameter whose values differ (f90nml drops what gfortran reads,
    e.g. a second value after an array element), so `sph2p run` and `sph2p-solver` run a file
    the same way or refuse it alike."""
    from .errors import CaseError

    rv, iv = read_text(text, source)
    theirs = schema.from_arrays(rv, iv, params)
    for name in (*schema.RV, *schema.IV):  # in the table's order: the first that differs
        if theirs[name] != params[name]:
            a, b = params[name], theirs[name]
            if isinstance(a, list):
                k = next(i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y)
                name, a, b = f"{name}({k + 1})", a[k], b[k]
            raise CaseError(
                f"{source}: {name} reads as {a!r} in Python and as {b!r} in the core "
                "(sph2p-solver): write the assignment plainly, one value per name or index",
                param=name.split("(")[0],
            )
