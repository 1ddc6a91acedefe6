"""The ``sph2p`` command line.

Subcommands: ``list``, ``params CASE``, ``run CASE``, ``info OUT.h5``, ``plot OUT.h5``,
``probes OUT.h5``, ``convert IN.sphraw OUT.h5``. Exit statuses: 0 ok, 2 bad input (case error,
unusable file, an output that exists without ``--overwrite`` or that another run is writing; one
line on stderr, no traceback), 3 solver failure, 4 output error (e.g. a full disk), 128 + the
signal when stopped by one: 130 SIGINT, 143 SIGTERM, 129 SIGHUP (as sph2p-solver). Temporary
files are removed on every one of these exits.

Under ``mpirun -n N`` (``mpirun -n 2 python -m sph2p run CASE``, :mod:`sph2p.parallel`) every rank
runs the command; rank 0 alone writes and prints (the other ranks' stdout and stderr go to
/dev/null), and every rank exits with the same status. An unexpected error on one rank (an internal
error, out of memory) is printed by that rank and ends the whole job (``MPI_Abort``, status 1 or 2),
since the others would wait for it forever.

Adding a subcommand from another module: give the module a function ``register(subparsers)``
that adds its parser and sets ``func`` (``handler(args) -> int``) with ``set_defaults``, and list
the module in :data:`PLUGIN_MODULES` (modules that are not there yet are skipped). Handlers raise
:class:`sph2p.Sph2pError` subclasses for errors; :func:`main` turns them into exit statuses.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

from . import parallel
from ._version import __version__
from .errors import BadFileError, CaseError, OutputError, SolverError, Sph2pError

__all__ = ["PLUGIN_MODULES", "build_parser", "main", "register_command"]

PLUGIN_MODULES = ("sph2p.studies.commands",)
"""Modules whose ``register(subparsers)`` adds more subcommands; missing ones are skipped."""

_EXTRA: list[Callable[[Any], None]] = []


def register_command(fn: Callable[[Any], None]) -> Callable[[Any], None]:
    """Register ``fn(subparsers)`` adding a subcommand (usable as a decorator)."""
    _EXTRA.append(fn)
    return fn


# ----------------------------------------------------------------------------- handlers


def _cmd_list(args: argparse.Namespace) -> int:
    from .case import Case, cases_dir, list_cases

    names = list_cases()
    if args.json:
        print(json.dumps(names))
        return 0
    if not names:
        print("no bundled cases found", file=sys.stderr)
        return 0
    width = max(len(n) for n in names)
    for name in names:
        descr = ""
        try:
            c = Case.load(name, validate=False)
            est = c.estimate()
            descr = f"{est['total']:>8d} particles  t_end {c['t_end']:g} s  {_first_comment(c)}"
        except Sph2pError as e:
            descr = f"(unreadable: {e})"
        print(f"{name:<{width}}  {descr}".rstrip())
    print(f"({len(names)} cases in {cases_dir()})", file=sys.stderr)
    return 0


def _first_comment(case: Any) -> str:
    """The first descriptive comment line of a case file (after a '! sph2p case:' title)."""
    try:
        with open(case.source, encoding="utf-8", errors="replace") as f:
            for line in f:
                s = line.strip()
                if not s.startswith("!"):
                    break
                text = s.lstrip("!").strip()
                if text and not text.lower().startswith("sph2p case"):
                    return text[:70]
    except (OSError, TypeError):
        pass
    return ""


def _load_case(args: argparse.Namespace):
    from .case import Case

    try:
        case = Case.load(args.case)
        if getattr(args, "set", None):
            case.set(*args.set)
    except (OverflowError, ZeroDivisionError, FloatingPointError) as e:
        # an absurd value (dx = 1e-300: the tank would hold ~1e600 particles) that the checks
        # could not even compute with
        given = " ".join(getattr(args, "set", None) or []) or str(args.case)
        raise CaseError(
            f"{given}: a value is too extreme to compute with ({e}); e.g. dx must leave at most "
            "2147483647 particles in the tank"
        ) from None
    return case


def _cmd_params(args: argparse.Namespace) -> int:
    case = _load_case(args)
    if args.json:
        print(case.to_json(indent=1))
    else:
        print(case.describe(all_blocks=args.all_blocks))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .driver import Simulation
    from .filesafe import check_not_busy, check_output_paths, output_path, xdmf_path
    from .resources import preflight

    if args.resume and args.overwrite:
        raise CaseError("--resume continues the output and --overwrite replaces it: give one")
    if args.inexact_resume and not args.resume:
        raise CaseError("--inexact-resume goes with --resume (it says how a resume may continue)")
    if args.output is not None and args.no_output:
        raise CaseError("-o names an output and --no-output writes none: give one")
    output = None if args.output is None else output_path(args.output)
    case = _load_case(args)
    if output is None and not args.no_output:
        output = output_path(f"{case.name}.h5")
    # refused before any work: an output that is an input, one that exists (without --overwrite
    # or --resume), one that another run is writing, too many threads, too little memory
    if output is not None:

        def check() -> None:
            resuming = args.resume and os.path.exists(output)
            check_output_paths(
                [output],
                [case.source],
                overwrite=args.overwrite,
                allow=[output, xdmf_path(output)] if resuming else (),
            )
            check_not_busy(output)

        par = parallel.world()
        if par is None:
            check()
        else:
            par.share(check)  # rank 0 looks at the files; its verdict stops every rank
    pre = preflight(
        case, args.threads, notice=lambda line: print(f"sph2p: {line}", file=sys.stderr)
    )
    progress = (not args.quiet) and (not args.json) and sys.stderr.isatty()
    if args.progress:
        progress = True
    with Simulation(case) as sim:
        if not args.quiet and not args.json:
            # the line sph2p-solver prints too (the core's plan: count, steps, estimated time)
            par = parallel.world()
            print(
                f"sph2p {__version__}: case {case.name!r}, {pre['plan']['summary']}"
                + (f", {par.size} MPI ranks" if par is not None else "")
                + (f" -> {output}" if output else ""),
                file=sys.stderr,
            )
        stats = sim.run(
            output,
            progress=progress,
            threads=args.threads,
            resume=args.resume,
            inexact_resume=args.inexact_resume,
            notice=lambda line: print(f"sph2p: {line}", file=sys.stderr),
            profile=args.profile or args.json,
            overwrite=args.overwrite,
            adapt_threads=not args.fixed_threads,
        )
    if args.json:
        d = stats.to_dict()
        keys = ("n_particles", "n_steps", "wall_s", "particle_steps_per_s", "t_end", "output")
        out = {k: d[k] for k in keys}
        out.update({k: v for k, v in d.items() if k not in keys})
        print(json.dumps(out))
    elif not args.quiet:
        print(
            f"done: {stats.n_steps} steps in {stats.wall_s:.2f} s "
            f"({stats.particle_steps_per_s:.3g} particle-steps/s), t = {stats.t_end:g} s"
            + (f", output {stats.output}" if stats.output else ""),
            file=sys.stderr,
        )
    if args.profile and stats.profile and not args.json:
        total = max(stats.wall_s, 1e-300)
        print("time per part:")
        for name, sec in stats.profile.items():
            if name == "spare":
                continue
            note = "  (gathered in the force loop)" if name == "concentration" else ""
            print(f"  {name:<16} {sec:10.3f} s  {100 * sec / total:5.1f} %{note}")
        print(f"  {'total (wall)':<16} {stats.wall_s:10.3f} s")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    import numpy as np

    from .filesafe import describe_holder, lock_holder
    from .frame import PHASE_NAMES
    from .probes import probes_of
    from .results import open_result

    res = open_result(args.file)
    info: dict[str, Any] = {
        "file": str(res.path),
        "format": res.format,
        "case": res.case.get("name"),
        "sph2p_version": res.version,
        "n_particles": res.n_particles,
        "frames": len(res),
        "t_first": float(res.times[0]) if len(res) else None,
        "t_last": float(res.times[-1]) if len(res) else None,
        "step_last": int(res.steps[-1]) if len(res) else None,
        "failed": res.failed,
        "size_bytes": os.path.getsize(res.path),
    }
    if res.format == "sphraw":
        info["complete"] = None if res.raw_version == 1 else res.truncated is None
        if res.truncated:
            info["truncated"] = res.truncated
    elif res.partial:
        info["partial"] = res.partial
    holder = lock_holder(res.path)
    if holder is not None:
        info["writer"] = describe_holder(holder) + " (still writing)"
    declared = probes_of(res.case)
    if declared:
        info["probes"] = [p.describe() for p in declared]
    if len(res):
        ph = res.frame(-1)["phase"]
        info["particles_by_phase"] = {
            PHASE_NAMES.get(int(k), str(k)): int(np.count_nonzero(ph == k)) for k in np.unique(ph)
        }
    if args.json:
        info["params"] = res.case
        print(json.dumps(info))
        return 0
    for key, val in info.items():
        if key == "particles_by_phase":
            val = ", ".join(f"{k} {v}" for k, v in val.items())
        if key == "probes":
            val = "; ".join(val) + " (sph2p probes FILE)"
        print(f"{key:<20} {val}")
    keys = ("dx", "t_end", "dt_out", "kernel", "h_over_dx", "cfl", "c0_water", "c0_air", "h_ref")
    shown = ", ".join(f"{k} = {res.case[k]!r}" for k in keys if k in res.case)
    if shown:
        print(f"{'parameters':<20} {shown}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from .filesafe import check_output_paths, output_path
    from .plots import FIELDS, snapshot
    from .results import open_result

    if args.probes:
        return _plot_probes(args)
    if args.field not in FIELDS:
        raise CaseError(f"--field {args.field!r}: expected one of {', '.join(FIELDS)}")
    res = open_result(args.file)
    if not len(res):
        raise BadFileError(f"{args.file}: has no complete frame to plot", path=args.file)
    if args.time is not None:
        k = res.nearest(args.time)
    else:
        k = args.frame
        if not -len(res) <= k < len(res):
            raise CaseError(f"--frame {k}: {args.file} has frames 0..{len(res) - 1} (or -1 = last)")
    out = str(
        output_path(
            args.output
            if args.output is not None
            else os.path.splitext(args.file)[0] + f"_{args.field}.png",
            what="figure",
        )
    )
    check_output_paths([out], [args.file], overwrite=True, kind=None)  # never the data
    if args.field == "conc" and "conc" not in res.frame(k):
        raise CaseError(
            f"--field conc: {args.file} has no concentration (the run had concentration = "
            ".false.); fields here: phase, p, rho, speed, u, v, mass"
        )
    if out.lower().endswith(".gif"):
        from .plots import animate

        animate(res, out, field=args.field, case=res.case)  # every frame, fixed colour range
    else:
        snapshot(res.frame(k), field=args.field, case=res.case, path=out)
    print(out)
    return 0


def _read_probes(file: str):
    from .results import read_probes

    series = read_probes(file)
    if not series:
        raise CaseError(
            f"{file}: its case declares no probe (probe_kind(k) = 'pressure' or 'gauge'; "
            "`sph2p params CASE` lists them)"
        )
    return series


def _plot_probes(args: argparse.Namespace) -> int:
    from .filesafe import check_output_paths, output_path
    from .plots import probe_plot

    if args.frame != -1 or args.time is not None or args.field != "phase":
        raise CaseError("--probes plots every frame's probe readings: no --frame, --time, --field")
    series = _read_probes(args.file)
    default = os.path.splitext(args.file)[0] + "_probes.png"
    out = str(output_path(args.output if args.output is not None else default, what="figure"))
    check_output_paths([out], [args.file], overwrite=True, kind=None)  # never the data
    probe_plot(series, path=out, title=os.path.basename(args.file))
    print(out)
    return 0


def _cmd_motion_table(args: argparse.Namespace) -> int:
    from .motion import read_table, table_lines

    sys.stdout.write(table_lines(args.solid, read_table(args.table), first=args.first))
    return 0


def _cmd_probes(args: argparse.Namespace) -> int:
    import math

    from .filesafe import output_path
    from .probes import write_csv

    series = _read_probes(args.file)
    if args.csv is not None:
        path = write_csv(series, output_path(args.csv), overwrite=args.overwrite, source=args.file)
        print(path)
        return 0
    if args.overwrite:
        raise CaseError("--overwrite goes with --csv (it lets the CSV replace an existing file)")
    if args.json:

        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        out = [
            {
                "probe": s.probe.index,
                "kind": s.probe.kind,
                "x": s.probe.x,
                "y": s.probe.y,
                "size": s.probe.size,
                "phase": s.probe.phase,
                "unit": s.unit,
                "time": [float(t) for t in s.time],
                "value": [num(v) for v in s.value],
            }
            for s in series
        ]
        print(json.dumps(out))
        return 0
    for s in series:
        print(f"# {s.probe.describe()} ({s.unit})")
    head = ["t (s)"] + [f"{s.probe.index}: {s.probe.kind} ({s.unit})" for s in series]
    width = max(14, *(len(h) for h in head))
    print("  ".join(f"{h:>{width}}" for h in head))
    for k in range(series[0].time.size):
        cells = [f"{series[0].time[k]:>{width}.6g}"]
        cells += [f"{float(s.value[k]):>{width}.6g}" for s in series]
        print("  ".join(cells))
    return 0


def _cmd_convert(args: argparse.Namespace) -> int:
    from .conversion import convert_raw
    from .filesafe import output_path

    done = convert_raw(args.input, output_path(args.output), overwrite=args.overwrite)
    if done.unreadable_probes:
        print(f"sph2p: warning: {done.unreadable_probes}", file=sys.stderr)
    if done.partial:
        print(
            f"sph2p: warning: {done.partial}; {done.path} is marked partial",
            file=sys.stderr,
        )
    print(done.path)
    return 0


# ----------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand (built-in and from PLUGIN_MODULES)."""
    parser = argparse.ArgumentParser(
        prog="sph2p",
        description="sph2p: 2D two-phase (air-water) SPH. CASE is a bundled case name "
        "(`sph2p list`) or the path of a case file (Fortran namelist &sph2p).",
    )
    parser.add_argument("--version", action="version", version=f"sph2p {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("list", help="list the bundled cases")
    p.add_argument("--json", action="store_true", help="print the names as a JSON list")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("params", help="every parameter of a case: value, default, unit, meaning")
    p.add_argument("case", metavar="CASE")
    _add_set(p)
    p.add_argument("--json", action="store_true", help="print the parameters as JSON")
    p.add_argument(
        "--all-blocks",
        action="store_true",
        help="show every slot of the array parameters (blocks, solids, probes)",
    )
    p.set_defaults(func=_cmd_params)

    p = sub.add_parser("run", help="run a case, writing HDF5 (+ XDMF for ParaView)")
    p.add_argument("case", metavar="CASE")
    p.add_argument("-o", "--output", metavar="OUT.h5", help="output file (default CASE_NAME.h5)")
    p.add_argument("--no-output", action="store_true", help="write no output file")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing OUT.h5 (else it is refused)"
    )
    _add_set(p)
    p.add_argument(
        "--threads", type=int, default=0, metavar="N", help="OpenMP threads (0 = all; at most 256)"
    )
    p.add_argument(
        "--fixed-threads",
        action="store_true",
        help="exactly --threads on every call (default: one thread while more are measured to be "
        "slower, e.g. with another process on the cores; the results are the same bit for bit)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object with the run stats")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar or messages")
    p.add_argument("--progress", action="store_true", help="show the progress bar even off a TTY")
    p.add_argument(
        "--resume", action="store_true", help="continue OUT.h5 from its last complete frame"
    )
    p.add_argument(
        "--inexact-resume",
        action="store_true",
        help="with --resume: continue a frame that lacks the integrator's carried rates (from "
        "rates evaluated afresh: the run then differs from an uninterrupted one)",
    )
    p.add_argument("--profile", action="store_true", help="print the time spent per part")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("info", help="summary of an output file (HDF5 or raw)")
    p.add_argument("file", metavar="OUT.h5")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("plot", help="particle snapshot of one frame as a PNG")
    p.add_argument("file", metavar="OUT.h5")
    p.add_argument("--frame", type=int, default=-1, metavar="K", help="frame index (-1 = last)")
    p.add_argument("--time", type=float, default=None, metavar="T", help="frame nearest T (s)")
    p.add_argument("--field", default="phase", help="phase, p, rho, conc, speed, u, v, mass")
    p.add_argument(
        "-o", "--output", metavar="FIG.png", help="figure file (.png); a .gif animates every frame"
    )
    p.add_argument(
        "--probes",
        action="store_true",
        help="plot the probe series against time instead (default FIG: OUT_probes.png)",
    )
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser(
        "probes", help="the probe series of an output (pressure sensors, surface gauges)"
    )
    p.add_argument("file", metavar="OUT.h5")
    p.add_argument("--csv", metavar="OUT.csv", help="write them to a CSV file instead")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing OUT.csv (else it is refused)"
    )
    p.add_argument("--json", action="store_true", help="print them as JSON")
    p.set_defaults(func=_cmd_probes)

    p = sub.add_parser(
        "motion-table",
        help="a CSV of samples (t, x, y, theta) as the namelist lines of a solid's 'table' motion",
    )
    p.add_argument("table", metavar="TABLE.csv", help="header t[, x][, y][, theta]; # comments")
    p.add_argument("--solid", type=int, default=1, help="the solid it moves (default 1)")
    p.add_argument("--first", type=int, default=1, help="its first table index (default 1)")
    p.set_defaults(func=_cmd_motion_table)

    p = sub.add_parser("convert", help="convert sph2p-solver raw output to HDF5 (+ XDMF)")
    p.add_argument("input", metavar="IN.sphraw")
    p.add_argument("output", metavar="OUT.h5")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing OUT.h5 (else it is refused)"
    )
    p.set_defaults(func=_cmd_convert)

    for modname in PLUGIN_MODULES:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as e:
            if e.name == modname:
                continue
            raise
        register = getattr(mod, "register", None)
        if register is not None:
            register(sub)
    for fn in _EXTRA:
        fn(sub)
    return parser


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        nargs="+",
        action="extend",
        metavar="NAME=VALUE",
        default=[],
        help="override parameters, e.g. --set dx=0.01 t_end=0.5 air=true block_x1(2)=0.3",
    )


class _Terminated(BaseException):
    """SIGTERM or SIGHUP arrived: unwind (closing files, removing locks and temporary folders)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum, _frame) -> None:
    raise _Terminated(signum)


@contextlib.contextmanager
def _signals_unwind():
    """SIGTERM and SIGHUP raise :class:`_Terminated` (main thread only), restored afterwards."""
    old = {}
    try:
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is not None:
                old[sig] = signal.signal(sig, _on_signal)
    except ValueError:  # not the main thread: leave the handlers alone
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(sig, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sph2p`` console script; returns the exit status."""
    with _signals_unwind():
        if not parallel.launched():
            return _main(argv)
        return _main_ranks(argv)


def _main_ranks(argv: Sequence[str] | None) -> int:
    """:func:`_main` on every rank of an MPI job: rank 0 prints, the others are silent; an error
    that is not an :class:`Sph2pError` (those are met by every rank, or shared by rank 0) ends the
    job (``MPI_Abort``)."""
    try:
        par = parallel.world()
    except Sph2pError as e:  # mpi4py missing: every rank meets it, rank 0 says it
        if parallel.launch_rank() == 0:
            print(f"sph2p: error: {e}", file=sys.stderr)
        return getattr(e, "exit_status", 1)
    if par is None:  # one rank: as without mpirun
        return _main(argv)
    saved = sys.stdout, sys.stderr
    quiet = None
    if not par.root:
        quiet = open(os.devnull, "w")  # noqa: SIM115 - closed below
        sys.stdout = sys.stderr = quiet
    try:
        return _main(argv, abort=par)
    finally:
        sys.stdout, sys.stderr = saved
        if quiet is not None:
            quiet.close()


def _main(argv: Sequence[str] | None, abort: parallel.World | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:
        print(f"sph2p: interrupted{_stopped(e)}", file=sys.stderr)
        return 130
    except _Terminated as e:
        name = signal.Signals(e.signum).name
        print(f"sph2p: terminated by {name}{_stopped(e)}", file=sys.stderr)
        return 128 + e.signum
    except BrokenPipeError:  # e.g. `sph2p params x | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return 0
    except SolverError as e:
        print(f"sph2p: solver failure: {e}{_kept(e)}", file=sys.stderr)
        return 3
    except CaseError as e:  # includes BadFileError and MemoryLimitError
        print(f"sph2p: error: {e}{_kept(e)}", file=sys.stderr)
        return 2
    except OutputError as e:
        print(f"sph2p: output error: {e}{_kept(e)}", file=sys.stderr)
        return 4
    except Sph2pError as e:
        print(f"sph2p: error: {e}{_kept(e)}", file=sys.stderr)
        return getattr(e, "exit_status", 1)
    except MemoryError:
        print(
            "sph2p: error: out of memory (more particles than memory allows; increase dx)",
            file=_rank_stderr(abort),
        )
        return _end(abort, 2)
    except Exception as e:
        if os.environ.get("SPH2P_DEBUG") and abort is None:
            raise
        line = " ".join(str(e).split())
        print(
            f"sph2p: internal error: {type(e).__name__}: {line} (set SPH2P_DEBUG=1 for a "
            "traceback)",
            file=_rank_stderr(abort),
        )
        return _end(abort, 1)


def _kept(e: BaseException) -> str:
    """What an unfinished overwrite left and where (the writer's note), as the end of a line."""
    kept = getattr(e, "kept", None)
    return f"; {kept}" if kept else ""


def _stopped(e: BaseException) -> str:
    """The end of the line for a run stopped by a signal: what it left, or how to go on."""
    kept = getattr(e, "kept", None)
    return f"; {kept}" if kept else " (a run can continue with --resume)"


def _rank_stderr(world: parallel.World | None):
    """Where a rank reports an error of its own: stderr (the real one, with its rank, over MPI)."""
    if world is None or sys.__stderr__ is None:
        return sys.stderr
    sys.__stderr__.write(f"sph2p: rank {world.rank} of {world.size}: ")
    return sys.__stderr__


def _end(world: parallel.World | None, status: int) -> int:
    """``status`` on one process; over MPI the error was this rank's alone: end every rank."""
    if world is not None:
        if sys.__stderr__ is not None:
            sys.__stderr__.flush()
        world.abort(status)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
