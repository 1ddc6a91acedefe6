"""Reproduce the paper: every validation in one command, and one report beside the paper's numbers.

``sph2p reproduce [--quick | --full] [-o DIR] [--threads N]`` runs, in order, the validations of
:mod:`sph2p.validate` (hydrostatic, still_water, dam_break, dam_break_wall, rising_bubble), each
into ``DIR/<case>/``, and writes ``DIR/report.md``: a summary of where sph2p is better or worse
than the paper (or how far from the experiment), every table and figure (relative links), and the
run times. ``--quick`` (the default) uses coarse resolutions (about 10 minutes on 2 cores);
``--full`` the paper's (hours). A validation that fails is reported and the others go on; the exit
status is then 3.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import time as _time
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import CaseError
from .validate import CASES, Report, Table, _add_common, _log, validate

__all__ = ["ORDER", "main_reproduce", "register", "reproduce", "write_report"]

ORDER = ("hydrostatic", "still_water", "dam_break", "dam_break_wall", "rising_bubble")
"""The validations, in the order of the paper (the cheap single-phase check first)."""

PAPER_ITEMS = {
    "hydrostatic": "sanity check (no counterpart in the paper)",
    "still_water": "§3.1, Tables 1-2, Figs. 3-5",
    "dam_break": "§3.2, Figs. 7-9",
    "dam_break_wall": "§3.3, Fig. 11",
    "rising_bubble": "§3.4, Figs. 13-16",
}


def reproduce(
    mode: str = "quick",
    outdir: str | os.PathLike = "sph2p-reproduce",
    *,
    threads: int = 0,
    reuse: bool = False,
    progress: bool | None = None,
    quiet: bool = False,
    only: Sequence[str] | None = None,
) -> tuple[Path, list[Report]]:
    """Run the validations (all, or ``only`` those) and write ``outdir/report.md``.

    Returns the report's path and the :class:`sph2p.validate.Report` of each validation.
    """
    names = list(ORDER if not only else only)
    for n in names:
        if n not in CASES:
            raise CaseError(f"reproduce: unknown validation {n!r}; validations: {', '.join(ORDER)}")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = _time.perf_counter()
    reports: list[Report] = []
    for i, name in enumerate(names, 1):
        if not quiet:
            _log(f"[{i}/{len(names)}] {name} ({mode})")
        t1 = _time.perf_counter()
        try:
            rep = validate(
                name, mode, out, threads=threads, reuse=reuse, progress=progress, quiet=quiet
            )
        except KeyboardInterrupt:
            raise
        except Exception as e:  # noqa: BLE001 - one broken validation must not lose the others
            line = " ".join(str(e).split())
            rep = Report(name, mode, out / name, title=name, error=f"{type(e).__name__}: {line}")
            rep.wall_s = _time.perf_counter() - t1
            _log(f"  {name}: the validation stopped: {rep.error}")
        reports.append(rep)
        if not quiet:
            _log(f"  {name}: {rep.wall_s:.0f} s")
    wall = _time.perf_counter() - t0
    path = write_report(reports, out, mode, wall, threads=threads)
    return path, reports


def _classify(reports: Sequence[Report]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {"better": [], "worse": [], "problems": [], "other": []}
    for rep in reports:
        for c in rep.comparisons:
            line = f"**{rep.case}**: {c.quantity}: sph2p {c.sph2p}; {c.reference} ({c.verdict})"
            v = c.verdict.lower()
            if "problem" in v:
                out["problems"].append(line)
            elif v.startswith("better"):
                out["better"].append(line)
            elif v.startswith("worse"):
                out["worse"].append(line)
            else:
                out["other"].append(line)
        for n in rep.notes:
            if "PROBLEM" in n:
                out["problems"].append(f"**{rep.case}**: {n}")
        if rep.error:
            out["problems"].append(f"**{rep.case}**: the validation stopped: {rep.error}")
        for r in rep.failures:
            out["problems"].append(
                f"**{rep.case}**: run {r.label} failed at t = {r.t_reached:.4g} s: {r.failed}"
            )
    return out


def write_report(
    reports: Sequence[Report],
    outdir: str | os.PathLike,
    mode: str,
    wall_s: float,
    *,
    threads: int = 0,
) -> Path:
    """Write ``outdir/report.md`` from the validations' reports; returns its path."""
    out = Path(outdir)
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        f"# sph2p {__version__}: the paper reproduced ({mode})",
        "",
        (
            f"Written {now} by `sph2p reproduce --{mode}` on {platform.node() or 'this machine'} "
            f"({os.cpu_count()} CPUs, threads = {threads or 'all'}); total wall time "
            f"{_hms(wall_s)}. The paper: *Investigation of the convection-diffusion process in a "
            "two-phase air-water flow with SPH* (Modares Mech. Eng., 2017); its cases and numbers "
            "as read in `shared/reference/paper.md`."
        ),
        "",
    ]
    if mode == "quick":
        lines += [
            (
                "**Quick mode**: every case runs at a coarser resolution than the paper's, so "
                "numbers next to the paper's are indicative; `sph2p reproduce --full` uses the "
                "paper's resolutions."
            ),
            "",
        ]
    reused = [r for rep in reports for r in rep.runs if r.reused]
    if reused:
        lines += [
            (
                f"{len(reused)} runs were read from earlier identical runs (`--reuse`): the total "
                "wall time above is this call's (mostly post-processing); those runs took "
                f"{_hms(sum(r.wall_s for r in reused))} when they were made."
            ),
            "",
        ]
    cls = _classify(reports)
    lines += ["## Summary", ""]
    sections = (
        ("problems", "Problems found (physically wrong or suspicious)"),
        ("better", "Where sph2p is better than the paper"),
        ("worse", "Where sph2p is worse than the paper"),
        ("other", "Results without a paper number to beat (experiment, analytic, qualitative)"),
    )
    for key, title in sections:
        lines += [f"### {title}", ""]
        lines += [f"- {x}" for x in cls[key]] or ["- none"]
        lines.append("")
    lines += ["## Contents", ""]
    for rep in reports:
        lines.append(
            f"- [{rep.title or rep.case}](#{_anchor(rep, mode)}) ({PAPER_ITEMS.get(rep.case, '')})"
        )
    lines.append("")
    for rep in reports:
        lines += [rep.markdown(fig_prefix=f"{rep.case}/", level=2), ""]
    # run times
    lines += ["## Run times", ""]
    t = Table(
        "run_times",
        "Every simulation",
        [
            "validation",
            "run",
            "particles",
            "steps",
            "t reached (s)",
            "wall (s)",
            "particle-steps/s",
            "status",
        ],
    )
    for rep in reports:
        for r in rep.runs:
            status = "failed" if r.failed else ("reused" if r.reused else "ok")
            t.add(
                rep.case,
                r.label,
                r.n_particles,
                r.n_steps,
                r.t_reached,
                r.wall_s,
                r.particle_steps_per_s,
                status,
            )
    lines += [t.markdown(), ""]
    t2 = Table(
        "validation_times",
        "Per validation (runs and post-processing)",
        ["validation", "runs", "wall"],
    )
    for rep in reports:
        t2.add(rep.case, len(rep.runs), _hms(rep.wall_s))
    t2.add("total", sum(len(r.runs) for r in reports), _hms(wall_s))
    lines += [t2.markdown(), ""]
    if any(r.reused for rep in reports for r in rep.runs):
        lines += [
            (
                "Runs marked *reused* were read from an earlier identical run (`--reuse`); their "
                "wall time is the earlier run's."
            ),
            "",
        ]
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _anchor(rep: Report, mode: str) -> str:
    text = f"{rep.title or rep.case} ({mode})".lower()
    keep = "".join(ch for ch in text if ch.isalnum() or ch in " -_")
    return keep.replace(" ", "-")


def _hms(s: float) -> str:
    s = round(s)
    return (
        f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"
    )


def main_reproduce(args: argparse.Namespace) -> int:
    """Handler of ``sph2p reproduce``."""
    progress = True if args.progress else (False if args.quiet else None)
    only = [x for part in (args.only or []) for x in part.split(",") if x]
    path, reports = reproduce(
        args.mode,
        args.output,
        threads=args.threads,
        reuse=args.reuse,
        progress=progress,
        quiet=args.quiet,
        only=only,
    )
    for rep in reports:
        print(
            f"{rep.case:<16} {_hms(rep.wall_s):>8}  "
            + (
                "STOPPED: " + rep.error
                if rep.error
                else f"{len(rep.runs)} runs, {len(rep.failures)} failed"
            )
        )
    print(path)
    bad = any(rep.error or rep.failures for rep in reports)
    return 3 if bad else 0


def register(subparsers) -> None:
    """Add ``sph2p reproduce`` (the CLI's plugin hook)."""
    p = subparsers.add_parser(
        "reproduce",
        help="run every validation of the paper and write DIR/report.md",
        description="Run every validation (" + ", ".join(ORDER) + ") into DIR/<case>/ and write "
        "DIR/report.md with each result next to the paper's number or the experiment.",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default="sph2p-reproduce",
        help="output folder (default sph2p-reproduce)",
    )
    _add_common(p)
    p.add_argument(
        "--only",
        action="append",
        metavar="CASE[,CASE]",
        help="run only these validations (repeatable)",
    )
    p.set_defaults(func=main_reproduce)
