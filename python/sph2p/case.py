"""Cases: load a Fortran namelist case file, override parameters, validate, write it back.

A case file holds one namelist group ``&sph2p`` (see ``docs/internals.md``); comments (``!``) and
text before the group are ignored. Bundled cases live in the ``cases/`` directory (installed as
``sph2p/cases``); :func:`list_cases` names them and :meth:`Case.load` takes a name or a path.

>>> case = Case.load("dam_break").set(dx=0.01, t_end=0.5)   # doctest: +SKIP
>>> case.write_namelist("dam.nml")                           # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import warnings
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import schema
from .corecase import resolve, same_reading
from .errors import BadFileError, CaseError, CoreNotAvailableError

__all__ = ["Case", "case_path", "cases_dir", "list_cases", "resolve"]

CASE_SUFFIX = ".nml"
GROUP = "sph2p"


# ----------------------------------------------------------------------------- bundled cases


def _candidate_case_dirs() -> list[Path]:
    """Where bundled cases may be, best first."""
    out = []
    env = os.environ.get("SPH2P_CASES")
    if env:
        out.append(Path(env))
    here = Path(__file__).resolve().parent
    out.append(here / "cases")  # installed package data (meson installs cases/*.nml here)
    try:  # the import system's view of the package (editable installs, zip imports)
        from importlib.resources import files

        out.append(Path(str(files("sph2p") / "cases")))
    except (ModuleNotFoundError, TypeError, ValueError):  # pragma: no cover
        pass
    for parent in here.parents:  # a source checkout: <repo>/python/sph2p -> <repo>/cases
        if (parent / "pyproject.toml").is_file() and (parent / "cases").is_dir():
            out.append(parent / "cases")
            break
    return out


def cases_dir() -> Path | None:
    """The directory of bundled cases (``$SPH2P_CASES`` overrides), or None if there is none."""
    for d in _candidate_case_dirs():
        if d.is_dir() and any(d.glob("*" + CASE_SUFFIX)):
            return d
    return None


def list_cases() -> list[str]:
    """Names of the bundled cases, sorted."""
    d = cases_dir()
    if d is None:
        return []
    return sorted(p.stem for p in d.glob("*" + CASE_SUFFIX) if p.is_file())


def case_path(name_or_path: str | os.PathLike) -> Path:
    """The file of a bundled case name or of a path; raises CaseError if neither exists."""
    text = os.fspath(name_or_path)
    p = Path(text).expanduser()
    if p.is_file():
        return p
    looks_like_path = os.sep in text or text.endswith(CASE_SUFFIX) or (os.altsep or "\0") in text
    d = cases_dir()
    if not looks_like_path and d is not None and (d / (text + CASE_SUFFIX)).is_file():
        return d / (text + CASE_SUFFIX)
    if p.exists():
        raise CaseError(f"case {text!r}: is not a file", value=text)
    names = list_cases()
    hint = schema.suggest(text, names) if names else ""
    known = ", ".join(names) if names else "none found"
    what = "no such case file" if looks_like_path else "no such bundled case or case file"
    raise CaseError(f"case {text!r}: {what}{hint}; bundled cases: {known}", value=text)


# ----------------------------------------------------------------------------- parsing


def parse_namelist_text(
    text: str, *, source: str = "<string>", strict: bool = True
) -> dict[str, Any]:
    """Parse namelist text into ``{name: value}`` (raw Python values, arrays as dicts by index).

    Only the group ``&sph2p`` is read. Every problem becomes a one-line :class:`CaseError`.
    With ``strict=False`` names missing from the schema (a newer core's) are kept, not refused.
    """
    import f90nml

    try:
        # f90nml prints tokenizer diagnostics on some malformed input: keep them off stdout.
        # its warnings (a value it drops) are the core reader's refusals (same_reading)
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nml = f90nml.reads(_through_group(text))
    except CaseError:  # pragma: no cover
        raise
    except Exception as exc:  # noqa: BLE001 - f90nml raises many kinds on malformed text
        detail = " ".join(str(exc).split()) or type(exc).__name__
        raise CaseError(f"{source}: not a readable Fortran namelist ({detail[:200]})") from None
    groups = list(nml.keys())
    if any(g.startswith(f"_grp_{GROUP}_") for g in groups):
        raise CaseError(f"{source}: the group &{GROUP} appears more than once")
    others = [g for g in groups if g != GROUP]
    if others:
        raise CaseError(
            f"{source}: unknown namelist group &{others[0]}{schema.suggest(others[0], [GROUP])}; "
            f"a case file holds one group &{GROUP}"
        )
    if GROUP not in nml:
        raise CaseError(f"{source}: no namelist group &{GROUP} ... / found")
    grp = nml[GROUP]
    if not isinstance(grp, Mapping) or type(grp).__name__ == "Cogroup":
        raise CaseError(f"{source}: the group &{GROUP} appears more than once")
    start = getattr(grp, "start_index", {}) or {}
    out: dict[str, Any] = {}
    for key, value in grp.items():
        name = key.lower()
        if name.startswith("_"):
            continue
        if isinstance(value, Mapping):
            raise CaseError(
                f"{source}: '{key}' is not a parameter (derived-type syntax '%')", param=name
            )
        p = schema.BY_NAME.get(name)
        if p is None and strict:
            err = schema.unknown_name_error(name)
            raise CaseError(f"{source}: {err}", param=name) from None
        first = start.get(key, start.get(name))
        if first is not None:
            if len(first) != 1:
                raise CaseError(
                    f"{source}: {name}: only one index is allowed, e.g. {name}(2)", param=name
                )
            first = first[0]
            if first is None:
                first = 1
        if isinstance(value, list):
            if any(isinstance(v, list) for v in value):
                raise CaseError(f"{source}: {name}: only one index is allowed", param=name)
            s = 1 if first is None else first
            out[name] = {s + k: v for k, v in enumerate(value)}
        elif first is not None:
            out[name] = {first: value}
        else:
            out[name] = value
    return out


def _through_group(text: str) -> str:
    """``text`` up to the '/' that closes its first group (outside quotes and comments): what
    follows is ignored, as gfortran's read ignores it (the core's reader, which Python's is held
    to, refuses a further group there); f90nml would trip on an unclosed quote in it."""
    quote, comment, i, start = "", False, 0, -1
    while i < len(text):
        ch = text[i]
        if comment:
            comment = ch != "\n"
        elif quote:
            quote = "" if ch == quote else quote
        elif ch == "!":
            comment = True
        elif ch in "'\"":
            quote = ch
        elif ch == "&" and start < 0:
            start = i
        elif ch == "/" and start >= 0:
            return text[: i + 1] + "\n"
        i += 1
    return text


def _apply(params: dict, raw: Mapping[str, Any], source: str) -> None:
    """Apply parsed namelist values to ``params`` (in place), prefixing errors with ``source``."""
    for name, value in raw.items():
        try:
            if isinstance(value, dict):
                p = schema.BY_NAME[name]
                if not p.length:
                    if set(value) != {1}:
                        raise CaseError(f"{name} is a scalar, not an array", param=name)
                    value = value[1]
            schema.set_value(params, name, value)
        except CaseError as e:
            raise CaseError(f"{source}: {e}", param=e.param, value=e.value) from None


# ----------------------------------------------------------------------------- the case


class Case:
    """A validated set of case parameters.

    Build with :meth:`load` (bundled name or file), :meth:`from_string`, :meth:`from_dict` or
    ``Case()`` (all defaults, not validated: it has no fluid until a block or ``fill_air`` is set).
    :meth:`set` overrides values.
    """

    def __init__(
        self,
        params: Mapping[str, Any] | None = None,
        *,
        source: str | None = None,
        validate: bool | None = None,
    ):
        self._params = schema.defaults()
        self.source = source
        self._overrides: dict[str, Any] = {}
        self._estimate: dict[str, int] | None = None
        if params:
            _apply(self._params, dict(params), source or "case")
        if validate or (validate is None and params is not None):
            self._estimate = check(self._params)

    # --- constructors
    @classmethod
    def load(cls, name_or_path: str | os.PathLike, *, validate: bool = True) -> Case:
        """Load a bundled case by name (``sph2p.list_cases()``) or a namelist file by path."""
        path = case_path(name_or_path)
        try:
            text = path.read_text(encoding="utf-8", errors="replace")
        except OSError as e:
            raise CaseError(
                f"case {os.fspath(name_or_path)!r}: cannot read ({e.strerror})", value=str(path)
            ) from None
        return cls.from_string(text, source=str(path), validate=validate)

    @classmethod
    def from_string(cls, text: str, *, source: str = "<string>", validate: bool = True) -> Case:
        """Parse namelist text (one group ``&sph2p``)."""
        raw = parse_namelist_text(text, source=source)
        case = cls(None, source=source, validate=False)
        _apply(case._params, raw, source)
        with contextlib.suppress(CoreNotAvailableError):  # no core: Python's reading alone
            same_reading(case._params, text, source)  # sph2p-solver's reader must read it alike
        if validate:
            case._estimate = _validated(case._params, source)
        return case

    @classmethod
    def from_dict(cls, params: Mapping[str, Any], *, validate: bool = True) -> Case:
        """Build from ``{name: value}`` (e.g. the JSON stored in an output file)."""
        return cls(params, source="dict", validate=validate)

    @classmethod
    def from_json(cls, text: str, *, validate: bool = True) -> Case:
        """Build from :meth:`to_json` output."""
        try:
            data = json.loads(text)
        except (ValueError, TypeError) as e:
            raise CaseError(f"case JSON: not valid JSON ({e})") from None
        if not isinstance(data, dict):
            raise CaseError("case JSON: expected an object of parameters")
        return cls(data, source="json", validate=validate)

    # --- access
    @property
    def params(self) -> dict[str, Any]:
        """Every parameter's value (a copy; arrays as lists of 16), in table order."""
        return {k: (list(v) if isinstance(v, list) else v) for k, v in self._params.items()}

    @property
    def name(self) -> str:
        """The case's ``name`` parameter."""
        return self._params["name"]

    @property
    def overrides(self) -> dict[str, Any]:
        """The values changed by :meth:`set` since loading."""
        return dict(self._overrides)

    def __getitem__(self, name: str) -> Any:
        if name not in self._params:
            raise KeyError(f"unknown parameter '{name}'{schema.suggest(name)}")
        v = self._params[name]
        return list(v) if isinstance(v, list) else v

    def estimate(self) -> dict[str, int]:
        """Particle counts ``{'fluid', 'walls', 'total'}``, as the core generates them."""
        if self._estimate is None:
            self._estimate = resolve(self._params)[1]
        return dict(self._estimate)

    def resolved(self) -> dict[str, Any]:
        """Every parameter with the automatic values filled in by the core (c0, h_ref, alpha...)."""
        return resolve(self._params)[0]

    def blocks(self) -> list[dict[str, Any]]:
        """The used blocks, each as ``{'index', 'shape', 'phase', 'x0', 'y0', 'x1', 'y1', 'r'}``."""
        out = []
        for k, shape in enumerate(self._params["block_shape"]):
            if shape:
                out.append(
                    {
                        "index": k + 1,
                        "shape": shape,
                        **{
                            f: self._params["block_" + f][k]
                            for f in ("phase", "x0", "y0", "x1", "y1", "r")
                        },
                    }
                )
        return out

    # --- changes
    def set(self, *assignments: str, **overrides: Any) -> Case:
        """Override parameters and re-validate; returns ``self``. On error nothing changes.

        Positional arguments are ``'NAME=VALUE'`` strings as on the command line
        (``'dx=0.02'``, ``'block_x1(2)=0.5'``, ``'block_x1=0.1,0.2'``, ``'air=true'``); keyword
        arguments take Python values or the same strings (``dx=0.02``, ``air=True``,
        ``block_x1=[0.1, 0.2]`` or ``{2: 0.5}``). The alias ``air`` sets ``fill_air``; ``air=True``
        also sets ``wall_top = .true.`` (a closed tank).
        """
        items: list[tuple[str, int | None, Any]] = []
        for text in assignments:
            if not isinstance(text, str):
                raise CaseError(f"override {text!r}: expected a 'NAME=VALUE' string", value=text)
            name, index, values = schema.parse_assignment(text)
            p = schema.BY_NAME.get(name)
            if p is not None:
                values = [schema.parse_value(p, v) for v in values]
            items.append((name, index, values if len(values) > 1 else values[0]))
        for name, value in overrides.items():
            p = schema.BY_NAME.get(name.lower())
            if p is not None and p.length and isinstance(value, str):
                value = [schema.parse_value(p, v) for v in schema.split_values(value)]
            items.append((name.lower(), None, value))
        new = self.params
        changed: dict[str, Any] = {}
        for name, index, value in items:
            if name == "air":
                flag = schema.coerce(schema.BY_NAME["fill_air"], value)
                new["fill_air"] = flag
                changed["fill_air"] = flag
                if flag:
                    new["wall_top"] = True
                    changed["wall_top"] = True
                continue
            schema.set_value(new, name, value, index)
            changed[name] = new[name]
        estimate = check(new)
        self._params = new
        self._overrides.update(changed)
        self._estimate = estimate
        return self

    def copy(self) -> Case:
        """An independent copy."""
        c = Case(None, source=self.source, validate=False)
        c._params = self.params
        c._overrides = dict(self._overrides)
        c._estimate = self._estimate
        return c

    def validate(self) -> Case:
        """Re-run every check (raises CaseError); returns ``self``."""
        self._estimate = check(self._params)
        return self

    # --- output
    def namelist_text(self, header: str | None = None) -> str:
        """The case as namelist text (group ``&sph2p``, every parameter, table order)."""
        import f90nml

        grp = OrderedDict(
            (k, (list(v) if isinstance(v, list) else v)) for k, v in self._params.items()
        )
        nml = f90nml.Namelist(OrderedDict([(GROUP, grp)]))
        nml.float_format = ""  # repr(): the shortest text that reads back to the same float64
        lines = []
        if header:
            lines += ["! " + h if h else "!" for h in header.splitlines()]
        lines.append(str(nml))
        return "\n".join(lines) + "\n"

    def write_namelist(self, path: str | os.PathLike, header: str | None = None) -> Path:
        """Write the case to ``path`` as a namelist the Fortran core reads natively."""
        path = Path(path)
        head = (
            header
            if header is not None
            else (
                f"sph2p case '{self.name}' written by sph2p (resolved: every parameter is listed)"
            )
        )
        try:
            path.write_text(self.namelist_text(head), encoding="utf-8")
        except OSError as e:
            raise BadFileError(
                f"{path}: cannot write the case file ({e.strerror})", path=str(path)
            ) from None
        return path

    def to_dict(self) -> dict[str, Any]:
        """Same as :attr:`params`."""
        return self.params

    def to_json(self, indent: int | None = None) -> str:
        """The parameters as a JSON object (floats round-trip exactly)."""
        return json.dumps(self._params, indent=indent)

    def describe(self, *, all_blocks: bool = False) -> str:
        """A table of every parameter: name, value, default, unit, meaning (``*`` = changed)."""
        rows = [("name", "value", "default", "unit", "meaning")]
        # an array group (blocks, solids, vertices) shows its entries up to the last one in use
        shown: dict[str, int] = {}
        for p in schema.PARAMS:
            if p.length:
                v = self._params[p.name]
                used = [k for k in range(p.length) if v[k] != p.default]
                last = max(used) + 1 if used else 0
                shown[p.group] = max(shown.get(p.group, 0), last)
        for p in schema.PARAMS:
            v = self._params[p.name]
            if p.length:
                nshow = p.length if all_blocks else shown[p.group]
                for k in range(nshow):
                    mark = "*" if v[k] != p.default else " "
                    rows.append(
                        (
                            f"{p.name}({k + 1})",
                            _show(v[k]) + mark,
                            _show(p.default),
                            p.unit,
                            p.doc if k == 0 else "",
                        )
                    )
                if not nshow:
                    rows.append(
                        (f"{p.name}(1:{p.length})", "(unused)", _show(p.default), p.unit, p.doc)
                    )
                continue
            mark = "*" if v != p.default else " "
            rows.append((p.name, _show(v) + mark, _show(p.default), p.unit, p.doc))
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = []
        for r in rows:
            lines.append(
                "  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4]
            )
        src = self.source or "(no file)"
        est = self.estimate()
        lines.insert(
            0,
            f"case {self.name!r} from {src}: {est['total']} particles "
            f"({est['fluid']} fluid, {est['walls']} wall); * = differs from default",
        )
        return "\n".join(line.rstrip() for line in lines)

    def __repr__(self) -> str:
        changed = ", ".join(f"{k}={v!r}" for k, v in self._overrides.items())
        return f"Case({self.name!r}, source={self.source!r}{', ' if changed else ''}{changed})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Case) and other._params == self._params

    __hash__ = None  # type: ignore[assignment]  # mutable


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return ".true." if v else ".false."
    if isinstance(v, str):
        return repr(v)
    return repr(v) if isinstance(v, float) else str(v)


def check(params: Mapping[str, Any]) -> dict[str, int] | None:
    """Every check of a case: the table and the rules across parameters (:func:`schema.validate`),
    then the core's (lattice sites per block, some fluid, at most 2e8 lattice sites). Returns the
    core's particle counts, or None when the compiled core is not available. Whether the memory of
    this machine holds the run is checked before a run starts
    (:func:`sph2p.resources.check_memory`)."""
    schema.validate(params)  # the probes' checks are the core's (resolve: sph2p_case)
    try:
        return resolve(params)[1]
    except CoreNotAvailableError:
        return None


def _validated(params: dict, source: str) -> dict[str, int] | None:
    try:
        return check(params)
    except CaseError as e:
        cls = type(e)
        raise cls(f"{source}: {e}", param=e.param, value=e.value) from None
