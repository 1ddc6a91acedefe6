"""Motion tables: a solid moved by measured samples (``solid_motion = 'table'``).

A table is four columns, the time t (s), the solid's x and y (m) and its rotation theta (rad,
counter-clockwise about ``solid_xc``, ``solid_yc``), held in the case's ``table_*`` arrays at the
indices ``solid_table_first .. solid_table_last`` of the solid. The core moves the solid by the
displacement from the first sample along a C1 cubic through the samples (sph2p_solids). This
module turns samples or a CSV file into those parameters: :func:`read_table`,
:func:`table_overrides` (for :meth:`sph2p.Case.set`) and the namelist lines that
``sph2p motion-table`` prints.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path

from . import schema
from .errors import CaseError

__all__ = ["read_table", "table_lines", "table_overrides"]

COLUMNS = ("t", "x", "y", "theta")


def read_table(path: str | os.PathLike) -> dict[str, list[float]]:
    """The samples of a CSV file: a header naming its columns among ``t``, ``x``, ``y``,
    ``theta`` (``t`` required; a missing column is 0), ``#`` lines as comments. Raises
    :class:`CaseError` naming the line of a value that is not a finite number."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise CaseError(f"{p}: cannot read the motion table ({e.strerror})") from None
    rows = list(csv.reader(ln for ln in text.splitlines() if not ln.lstrip().startswith("#")))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise CaseError(f"{p}: no header line (t, x, y, theta) and no samples")
    head = [c.strip().lower() for c in rows[0]]
    unknown = [c for c in head if c not in COLUMNS]
    if unknown or "t" not in head:
        raise CaseError(
            f"{p}: the header names {', '.join(head)}; expected t and any of x, y, theta"
        )
    out: dict[str, list[float]] = {c: [] for c in COLUMNS}
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != len(head):
            raise CaseError(f"{p}: sample line {k} has {len(row)} values for {len(head)} columns")
        vals = {}
        for name, cell in zip(head, row, strict=True):
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise CaseError(f"{p}: sample line {k}: {name} = {cell.strip()!r} is not a number")
            vals[name] = v
        for c in COLUMNS:
            out[c].append(vals.get(c, 0.0))
    return out


def table_overrides(
    solid: int,
    t: Sequence[float],
    x: Sequence[float] | None = None,
    y: Sequence[float] | None = None,
    theta: Sequence[float] | None = None,
    *,
    first: int = 1,
    table: dict[str, list[float]] | None = None,
) -> dict[str, object]:
    """The overrides that give solid ``solid`` (1-based) the samples (``t``; ``x``, ``y``,
    ``theta`` default 0) at table indices ``first ..``: ``solid_motion``, its range and the
    ``table_*`` values (``table``: the case's current arrays, to keep other solids' samples)."""
    n = len(t)
    cols = {"t": list(t), "x": list(x or [0.0] * n), "y": list(y or [0.0] * n)}
    cols["theta"] = list(theta or [0.0] * n)
    if any(len(v) != n for v in cols.values()):
        raise CaseError("a motion table's columns must have the same length")
    last = first + n - 1
    if n < 2 or first < 1 or last > schema.NTABLE:
        raise CaseError(
            f"a motion table takes 2 to {schema.NTABLE} samples at indices 1 .. {schema.NTABLE}: "
            f"{n} samples from index {first}"
        )
    out: dict[str, object] = {}
    for c in COLUMNS:
        arr = list(table[f"table_{c}"]) if table else [0.0] * schema.NTABLE
        arr[first - 1 : last] = cols[c]
        out[f"table_{c}"] = arr
    out["solid_motion"] = {solid: "table"}
    out["solid_table_first"] = {solid: first}
    out["solid_table_last"] = {solid: last}
    return out


def table_lines(solid: int, samples: dict[str, list[float]], first: int = 1) -> str:
    """The namelist lines of a motion table for solid ``solid``: to paste into a case file."""
    n = len(samples["t"])
    # its checks: 2 to NTABLE samples within the table, columns of one length
    table_overrides(solid, samples["t"], samples["x"], samples["y"], samples["theta"], first=first)
    lines = [
        f"  ! motion table of solid {solid}: {n} samples, t = {samples['t'][0]:g} .. "
        f"{samples['t'][-1]:g} s",
        f"  solid_motion({solid}) = 'table', solid_table_first({solid}) = {first}, "
        f"solid_table_last({solid}) = {first + n - 1}",
    ]
    for c in COLUMNS:
        vals = samples[c]
        if c != "t" and not any(vals):
            continue
        items = [repr(float(v)) for v in vals]
        line, body = f"  table_{c}({first}:{first + n - 1}) = ", []
        for it in items:
            if len(line) + len(it) + 2 > 100:
                body.append(line.rstrip())
                line = "    "
            line += it + ", "
        body.append(line.rstrip().rstrip(","))
        lines += body
    return "\n".join(lines) + "\n"
