"""Never lose a result: one test per way a result could be lost (overwrite, kill, full disk, ...).

Each test runs the real command (``python -m sph2p`` or ``sph2p-solver``) in a subprocess, checks
the exit status and the one-line message, and that every file that existed before is
byte-identical afterwards (SHA-256 before and after). A full disk is a file-size limit
(RLIMIT_FSIZE, set in the child; Python and sph2p-solver ignore SIGXFSZ, so the write fails
with EFBIG like ENOSPC), a memory limit is RLIMIT_AS. Cases are tiny (dx = 0.1 in the 1 m tank:
130 particles).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
import sysconfig
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import sph2p
from sph2p import resources
from sph2p.errors import MemoryLimitError, OutputBusyError, OutputError, OutputExistsError
from sph2p.io import (
    FLOAT_FIELDS,
    RAW_MAGIC,
    H5Writer,
    lock_path,
    raw_frame_size,
    write_raw,
    xdmf_path,
)

ROOT = Path(__file__).resolve().parent.parent
CASE = "hydrostatic"


def tiny(*more: str) -> list[str]:
    """Overrides of a 130-particle run of 0.05 s (4 frames), more overrides, one thread."""
    return ["--set", "dx=0.1", "t_end=0.05", "dt_out=0.02", *more, "--threads", "1"]


TINY = tiny()


def need_core():
    pytest.importorskip("sph2p._core")


def solver_exe() -> str:
    exe = shutil.which("sph2p-solver") or os.path.join(
        sysconfig.get_path("scripts"), "sph2p-solver"
    )
    if not os.path.exists(exe):
        pytest.skip("sph2p-solver not installed")
    return exe


def cli(*args, cwd=None, preexec=None, env=None, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "sph2p", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        preexec_fn=preexec,
        env=env,
        check=False,
    )


def solver(*args, cwd=None, preexec=None, timeout=120):
    threads = [] if "--threads" in args else ["--threads", "1"]  # tiny cases: one thread
    return subprocess.run(
        [solver_exe(), *map(str, args), *threads],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        preexec_fn=preexec,
        check=False,
    )


def one_line(r, status: int, needle: str) -> str:
    """The run ended with ``status`` and said ``needle`` in exactly one line, no traceback."""
    assert r.returncode == status, (r.returncode, r.stdout, r.stderr)
    for bad in ("Traceback", "internal error", "ERROR STOP", "Backtrace", "#0 "):
        assert bad not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert needle in lines[0], lines[0]
    return lines[0]


def hashes(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def fsize_limit(nbytes: int):
    def pre():  # the child: a "disk" that is full after nbytes per file
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return pre


def as_limit(nbytes: int):
    def pre():
        resource.setrlimit(resource.RLIMIT_AS, (nbytes, nbytes))

    return pre


def case_file(folder: Path, name="hs.nml", **over) -> Path:
    """The bundled hydrostatic case with overrides, as a commented case file of the user's."""
    c = sph2p.Case.load(CASE).set(**{"dx": 0.1, "t_end": 0.05, "dt_out": 0.02, **over})
    p = folder / name
    c.write_namelist(p, header="! the user's own comments, which must survive\n")
    return p


# ----------------------------------------------------------------------------- 1. silent overwrite


def test_existing_output_is_refused_unless_overwrite(tmp_path):
    need_core()
    out = tmp_path / "prev.h5"
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    raw = write_raw(tmp_path / "r.sphraw", "&sph2p name='r' /\n", [(0.0, 0, _frame(4))])
    exe_case = case_file(tmp_path)
    before = hashes(tmp_path)
    one_line(cli("run", CASE, *TINY, "-o", out, "-q"), 2, "exists")
    one_line(cli("convert", raw, out), 2, "exists")
    one_line(solver(exe_case, "-o", raw, "--quiet"), 2, "exists")
    assert hashes(tmp_path) == before  # nothing changed: not the .h5, .xmf, .sphraw, case file
    # the API refuses too; overwrite=True (--overwrite) replaces
    with pytest.raises(OutputExistsError, match="exists"):
        sph2p.run(sph2p.Case.load(CASE).set(dx=0.1, t_end=0.05), output=out, progress=False)
    assert hashes(tmp_path) == before
    r = cli("run", CASE, *TINY, "-o", out, "-q", "--overwrite")
    assert r.returncode == 0, r.stderr
    assert len(sph2p.open(out)) == 4
    assert cli("convert", raw, out, "--overwrite").returncode == 0
    assert sph2p.open(out).n_particles == 4
    assert solver(exe_case, "-o", raw, "--quiet", "--overwrite").returncode == 0
    assert sph2p.open(raw).n_particles == 130


def _frame(n: int) -> dict:
    fr = {f: np.arange(n, dtype=float) for f in (*FLOAT_FIELDS, "conc")}
    fr["phase"] = np.ones(n, dtype=np.int32)
    return fr


# ---------------------------------------------------------------------------- 2. -o naming an input


def test_output_naming_an_input_is_always_refused(tmp_path):
    need_core()
    mycase = case_file(tmp_path, "mycase.nml")
    odd = tmp_path / "odd.xmf"  # a case file that happens to be called like an output's companion
    odd.write_text(mycase.read_text())
    raw = write_raw(tmp_path / "a.sphraw", "&sph2p name='a' /\n", [(0.0, 0, _frame(3))])
    (tmp_path / "a.sphraw.nml").write_text("&sph2p name='a' /\n")
    before = hashes(tmp_path)
    for flag in ([], ["--overwrite"]):  # refused even with --overwrite
        one_line(cli("run", mycase, *TINY, "-o", mycase, "-q", *flag), 2, "is an input")
        one_line(cli("run", odd, *TINY, "-o", tmp_path / "odd.h5", "-q", *flag), 2, "odd.xmf")
        one_line(cli("convert", raw, raw, *flag), 2, "is an input")
        one_line(cli("convert", raw, tmp_path / "a.sphraw.nml", *flag), 2, "is an input")
        # sph2p-solver hs.nml -o hs: the resolved namelist would be hs.nml, the case file
        one_line(solver(mycase, "-o", tmp_path / "mycase", "--quiet", *flag), 2, "case file")
        one_line(solver(mycase, "-o", mycase, "--quiet", *flag), 2, "case file")
    one_line(cli("plot", raw, "-o", raw), 2, "is an input")
    assert hashes(tmp_path) == before
    assert "the user's own comments" in mycase.read_text()


# ----------------------------------------------------------------------------- 3. solver, full disk


def test_solver_on_a_full_disk_exits_4_and_the_stream_says_it_is_cut(tmp_path):
    nml = case_file(tmp_path, t_end=0.2)
    out = tmp_path / "out.sphraw"
    done = solver(nml, "-o", tmp_path / "full.sphraw", "--quiet")
    assert done.returncode == 0, done.stderr
    # the header (20 bytes and the resolved namelist) and two whole frames fit, the third does not
    header = 20 + len((tmp_path / "full.sphraw.nml").read_bytes())
    n = sph2p.open(tmp_path / "full.sphraw").last().n
    # (frame 0 has no carried rates, the later frames of the symplectic run have them)
    limit = header + raw_frame_size(n) + int(1.5 * raw_frame_size(n, carry=True))
    line = one_line(solver(nml, "-o", out, "--quiet", preexec=fsize_limit(limit)), 4, "frame 2")
    assert "complete" in line and str(out) in line
    assert not lock_path(out).exists()
    res = sph2p.open(out)
    assert len(res) == 2 and res.truncated and "no end record" in res.truncated
    info = json.loads(cli("info", out, "--json").stdout)
    assert info["complete"] is False and info["frames"] == 2 and "cut short" in info["truncated"]
    r = cli("convert", out, tmp_path / "out.h5")
    assert r.returncode == 0 and "warning" in r.stderr and "cut short" in r.stderr
    assert len(sph2p.open(tmp_path / "out.h5")) == 2
    full = sph2p.open(tmp_path / "full.sphraw")
    assert (
        full.truncated is None
        and json.loads(cli("info", tmp_path / "full.sphraw", "--json").stdout)["complete"]
    )


# ----------------------------------------------------------------------------- 4. resume, full disk


def test_resume_on_a_full_disk_leaves_the_file_as_it_was(tmp_path):
    need_core()
    out = tmp_path / "run.h5"
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    before = hashes(tmp_path)
    size = out.stat().st_size
    longer = tiny("t_end=0.2")
    for room in (0, 1000, 20000):  # no room, a little, less than a frame and its metadata
        r = cli("run", CASE, *longer, "-o", out, "-q", "--resume", preexec=fsize_limit(size + room))
        one_line(r, 4, "no room to write frame")
        assert hashes(tmp_path) == before  # byte for byte: .h5 and .xmf, no lock left behind
    res = sph2p.open(out)
    assert len(res) == 4 and res.times[-1] == 0.05
    r = cli("run", CASE, *longer, "-o", out, "-q", "--resume")  # with room: it continues
    assert r.returncode == 0, r.stderr
    assert sph2p.open(out).times[-1] == 0.2


# ----------------------------------------------------------------------------- 5. two writers


def test_a_second_run_on_the_same_output_is_refused_naming_the_first(tmp_path):
    need_core()
    out = tmp_path / "run.h5"
    # long enough (about 5 s) to outlast the second run, the writer check and `info` (each starts
    # a Python process); at t_end = 0.5 the faster core had finished before `info` looked
    slow = ["still_water", "--set", "dx=0.05", "t_end=2", "dt_out=0.2", "--threads", "1", "-q"]
    first = subprocess.Popen(
        [sys.executable, "-m", "sph2p", "run", *slow, "-o", str(out)],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 60
        while not (lock_path(out).exists() and out.exists()) and time.time() < deadline:
            time.sleep(0.05)
        assert lock_path(out).exists()
        second = cli("run", *slow, "-o", out, "--overwrite")
        line = one_line(second, 2, "another run is writing it")
        assert f"pid {first.pid} " in line and "started" in line
        with pytest.raises(OutputBusyError, match=f"pid {first.pid}"):
            H5Writer(out, {"name": "x"}, 3, overwrite=True)
        info = cli("info", out)
        assert info.returncode == 0 and f"pid {first.pid}" in info.stdout  # the writer is shown
    finally:
        _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert not lock_path(out).exists()
    res = sph2p.open(out)
    assert len(res) == 11 and res.times[-1] == 2.0  # the first run's file, whole


def _wait_for(pattern: str, folder: Path, frames: int, timeout: float = 60.0) -> Path:
    """The file matching ``pattern`` in ``folder`` once it holds ``frames`` complete frames."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        for f in folder.glob(pattern):
            with contextlib.suppress(OSError, sph2p.Sph2pError):  # mid-write: look again
                if len(sph2p.open(f)) >= frames:
                    return f
        time.sleep(0.05)
    raise AssertionError(f"no {pattern} of {frames} frames after {timeout} s")


@pytest.mark.parametrize("entry", ["cli", "solver"])
def test_a_killed_overwrite_keeps_the_earlier_result_byte_for_byte(entry, tmp_path):
    """An --overwrite run writes beside the earlier result and puts its file
    over it only when it has ended whole. SIGKILL and SIGTERM mid-run leave the earlier result
    (and its .xmf or .nml) byte-identical; SIGTERM names the unfinished run's own file, which is
    readable; the next --overwrite sweeps what the killed run left and replaces the result."""
    need_core()
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:  # as in the signal test below
        signal.signal(signal.SIGINT, signal.default_int_handler)
    # the earlier result: the hydrostatic tank (130 particles); the overwriting run: the still
    # tank at dx = 0.05, t_end = 2 s (about 5 s of running at one thread: room for the signal)
    slow = {"dx": 0.05, "t_end": 2.0, "dt_out": 0.1}
    if entry == "cli":
        out = tmp_path / "keep.h5"
        assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
        args = [sys.executable, "-m", "sph2p", "run", "still_water", "--set"]
        args += [f"{k}={v}" for k, v in slow.items()] + ["--threads", "1", "-q"]
        temp, kept = "keep.h5.{pid}.*.tmp", tmp_path / "keep.unfinished.h5"
    else:
        out = tmp_path / "keep.sphraw"
        assert solver(case_file(tmp_path), "-o", out, "--quiet").returncode == 0
        still = sph2p.Case.load("still_water").set(**slow)
        nml = tmp_path / "still.nml"
        still.write_namelist(nml)
        args = [solver_exe(), str(nml), "--threads", "1", "--quiet"]
        temp, kept = "keep.sphraw.{pid}.overwrite.tmp", tmp_path / "keep.unfinished.sphraw"
    before = hashes(tmp_path)
    for sig in (signal.SIGKILL, signal.SIGTERM):
        proc = subprocess.Popen(
            [*args, "-o", str(out), "--overwrite"], stderr=subprocess.PIPE, text=True
        )
        try:
            _wait_for(temp.format(pid=proc.pid), tmp_path, 2)  # well under way beside it
        finally:
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=60)
        assert proc.returncode in (-sig, 128 + sig), (proc.returncode, err)
        now = hashes(tmp_path)
        assert {k: now.get(k) for k in before} == before  # byte for byte, .xmf / .nml included
        assert sph2p.open(out).case["name"] == CASE
        if sig == signal.SIGTERM:
            assert proc.returncode == 128 + sig and "unchanged" in err and kept.name in err, err
            assert len(sph2p.open(kept)) >= 1 and sph2p.open(kept).case["name"] == "still_water"
    # the SIGKILL left its temporary file (it cannot be caught) and its lock; a finished
    # --overwrite sweeps both and replaces the result
    if entry == "cli":
        r = cli(
            "run", "still_water", "--set", "dx=0.05", "t_end=0.1", "-o", out, "--overwrite", "-q"
        )
    else:
        short = tmp_path / "short.nml"
        sph2p.Case.load("still_water").set(**{**slow, "t_end": 0.1}).write_namelist(short)
        r = solver(short, "-o", out, "--overwrite", "--quiet")
    assert r.returncode == 0, r.stderr
    assert _leftovers(tmp_path) == [], _leftovers(tmp_path)
    assert sph2p.open(out).case["name"] == "still_water"


def test_a_killed_runs_lock_is_stale_and_replaced(tmp_path):
    need_core()
    out = tmp_path / "run.h5"
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    # a lock as a run killed with SIGKILL leaves it: the file, but nobody holding its flock
    lock_path(out).write_text("sph2p output lock\npid=999999\nhost=elsewhere\nstarted=x\n")
    r = cli("run", CASE, *tiny("t_end=0.1"), "-o", out, "-q", "--resume")
    assert r.returncode == 0, r.stderr
    assert not lock_path(out).exists() and sph2p.open(out).times[-1] == 0.1


# ----------------------------------------------------------------------------- 6. refused resume


def test_a_refused_resume_changes_nothing(tmp_path):
    need_core()
    out = tmp_path / "run.h5"
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    with h5py.File(out, "a") as f:  # a kill during a frame leaves a cut-short group
        f.create_group("frames/000004").attrs["time"] = 0.07
    before = hashes(tmp_path)
    one_line(cli("run", CASE, *tiny("t_end=0.03"), "-o", out, "-q", "--resume"), 2, "t_end")
    one_line(cli("run", CASE, *tiny("alpha=0.1"), "-o", out, "-q", "--resume"), 2, "alpha")
    assert hashes(tmp_path) == before
    with h5py.File(out, "r") as f:
        assert json.loads(f.attrs["case"])["t_end"] == 0.05 and "000004" in f["frames"]


# ---------------------------------------------------------------------------- 7. read while written


def test_info_on_a_file_being_written_always_reads(tmp_path):
    out = tmp_path / "w.h5"
    writer = textwrap.dedent(f"""
        import time
        import numpy as np
        from sph2p.io import FLOAT_FIELDS, H5Writer
        n = 100_000  # 6 MB frames: long enough writes to be caught in the middle
        w = H5Writer({str(out)!r}, {{"name": "w"}}, n)
        d = {{k: np.random.default_rng(0).random(n) for k in FLOAT_FIELDS}}
        d["phase"] = np.ones(n, np.int8)
        t0, k = time.time(), 0
        while time.time() - t0 < 3.0:
            w.write_frame(0.1 * k, k, d)
            k += 1
        w.close()
        print(k)
    """)
    proc = subprocess.Popen([sys.executable, "-c", writer], stdout=subprocess.PIPE, text=True)
    ok, errors = 0, []
    try:
        while not out.exists() and proc.poll() is None:
            time.sleep(0.01)
        t0 = time.time()
        while time.time() - t0 < 2.5:  # without the frame lock about 1 in 8 opens failed
            try:
                res = sph2p.open(out)
                if len(res):
                    res.last()
                ok += 1
            except sph2p.Sph2pError as e:
                errors.append(str(e))
    finally:
        written = int(proc.communicate(timeout=60)[0])
    assert proc.returncode == 0 and written >= 3
    assert ok >= 5 and not errors, errors[:3]
    assert len(sph2p.open(out)) == written


# ----------------------------------------------------------------------------- 8. --threads


def test_threads_are_bounded(tmp_path):
    need_core()
    nml = case_file(tmp_path)
    cap = resources.max_threads()
    assert cap >= 256
    for n in ("100000", "99999999999", "-1"):
        one_line(cli("run", CASE, *TINY[:-2], "--threads", n, "--no-output"), 2, "--threads")
        one_line(solver(nml, "-o", tmp_path / "x.sphraw", "--threads", n), 2, "--threads")
    with pytest.raises(sph2p.CaseError, match="threads"):
        sph2p.Simulation(sph2p.Case.load(CASE).set(dx=0.1, t_end=0.01)).run(threads=10**6)
    assert resources.check_threads(cap) == cap


# ---------------------------------------------------------------------------- 9. memory, large tank


BIG_TANK = ["--set", "tank_width=14", "tank_height=14", "dx=0.001"]


def test_a_large_tank_with_little_water_is_refused_under_a_memory_limit(tmp_path):
    need_core()
    c = sph2p.Case.load(CASE).set(tank_width=14, tank_height=14, dx=0.001)
    need = resources.memory_estimate(c.params, c.estimate())
    # the geometry scratch covers the water block's box (1000 x 500 sites), not the 14000^2 tank
    assert need["geometry_scratch"] < 20e6 and need["grid"] > 300e6
    # full of air, the box is the whole lattice: 13 bytes per site and 16 per air site
    wet = sph2p.Case.load(CASE).set(tank_width=4, tank_height=4, dx=0.001, fill_air=True)
    assert resources.memory_estimate(wet.params, wet.estimate())["geometry_scratch"] >= 29 * 16e6
    r = cli("run", CASE, *BIG_TANK, "--no-output", preexec=as_limit(700 * 2**20))
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert "more than memory allows" in last and "address-space limit" in last
    assert "internal error" not in r.stderr and "Error allocating" not in r.stderr


def test_the_core_lays_out_a_large_tank_in_little_memory(tmp_path):
    """The scratch of geometry_fluid used to be 32 bytes per site of the tank (512 MB here); now
    it is 9 per site of the block box, so 300 MB of address space are plenty."""
    need_core()
    nml = tmp_path / "big.nml"
    sph2p.Case.load(CASE).set(tank_width=4, tank_height=4, dx=0.001).write_namelist(nml)
    code = textwrap.dedent(f"""
        import resource, numpy as np
        import sph2p
        from sph2p.driver import core
        from sph2p.case import resolve
        api = core()
        _, counts, rv, iv = resolve(sph2p.Case.load({str(nml)!r}).params)
        n = counts["total"]
        used = int(open("/proc/self/status").read().split("VmSize:")[1].split()[0]) * 1024
        resource.setrlimit(resource.RLIMIT_AS, (used + 300 * 2**20, resource.RLIM_INFINITY))
        a = [np.zeros(n) for _ in range(8)]
        ph = np.zeros(n, dtype=np.int32)
        ierr, msg = api.init_particles(rv, iv, *a, ph)
        print(int(ierr), n, int(np.count_nonzero(ph == 1)), bool(np.isfinite(a[4]).all()))
    """)
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert r.returncode == 0, r.stderr[-2000:]
    ierr, _n, water, finite = r.stdout.split()
    assert ierr == "0" and int(water) == 1000 * 500 and finite == "True"


# ----------------------------------------------------------------------------- 10. a huge run


def test_a_huge_run_prints_its_size_and_time_first(tmp_path):
    need_core()
    r = cli("run", CASE, "--set", "dx=1e-4", "--no-output", preexec=as_limit(2 * 2**30))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 2, r.stderr
    assert "50,080,000 particles" in lines[0] and "estimated" in lines[0] and "days" in lines[0]
    assert "more than memory allows" in lines[1]
    c = sph2p.Case.load(CASE).set(dx=1e-4)
    est = resources.run_estimate(c.params, c.estimate(), threads=1)
    # c0 = 10 sqrt(g 0.5) = 22.1 m/s, dt = 0.3 (the symplectic integrator's automatic cfl)
    # * 1.3e-4 / 22.1 = 1.76e-6 s: 5.7e5 steps to t = 1 s
    assert abs(est["steps"] - 567_878) <= 1
    assert (
        resources.size_notice(sph2p.Case.load(CASE).params, sph2p.Case.load(CASE).estimate())
        is None
    )


# ---------------------------------------------------------------------------- 11. forged raw header


def test_a_forged_raw_header_allocates_nothing(tmp_path):
    text = b"&sph2p name='forged' /\n".ljust(129 - 20, b" ")
    forged = tmp_path / "forged.sphraw"
    forged.write_bytes(RAW_MAGIC + struct.pack("<iii", 2, 2**30, len(text)) + text)
    assert forged.stat().st_size == 129
    before = hashes(tmp_path)
    r = cli("convert", forged, tmp_path / "f.h5", preexec=as_limit(1 * 2**30))
    one_line(r, 2, "no complete frame")
    assert hashes(tmp_path) == before  # no f.h5 either
    info = json.loads(cli("info", forged, "--json", preexec=as_limit(1 * 2**30)).stdout)
    assert info["n_particles"] == 2**30 and info["frames"] == 0 and info["complete"] is False


# ----------------------------------------------------------------------------- 12. internal errors


def _crafted(tmp_path: Path) -> list[Path]:
    out = []

    def make(name, build):
        p = tmp_path / f"{name}.h5"
        with h5py.File(p, "w") as f:
            build(f)
        out.append(p)

    n = 3

    def frame(f, name="000000", **over):
        g = f.create_group(f"frames/{name}")
        g.attrs["time"], g.attrs["step"], g.attrs["complete"] = 0.0, 0, 1
        for k in (*FLOAT_FIELDS, "phase"):
            g.create_dataset(k, data=np.zeros(n))
        for k, v in over.items():
            del g[k]
            g.create_dataset(k, data=v)
        return g

    def base(f, case='{"name": "c"}'):
        f.attrs["case"], f.attrs["n_particles"] = case, n

    make("frames_dataset", lambda f: (base(f), f.create_dataset("frames", data=[1, 2])))
    make("case_list", lambda f: (base(f, "[1, 2]"), f.create_group("frames")))
    make(
        "count_text",
        lambda f: (base(f), f.attrs.__setitem__("n_particles", "many"), f.create_group("frames")),
    )
    make("time_text", lambda f: (base(f), frame(f).attrs.__setitem__("time", "noon")))
    make("x_text", lambda f: (base(f), frame(f, x=np.array([b"a", b"b", b"c"]))))
    make("phase_float", lambda f: (base(f), frame(f, phase=np.array([0.5, 1.5, 2.5]))))
    make(
        "x_group",
        lambda f: (
            base(f),
            frame(f, x=np.zeros(n)),
            f["frames/000000"].__delitem__("x"),
            f["frames/000000"].create_group("x"),
        ),
    )
    make("odd_name", lambda f: (base(f), frame(f, name="latest")))
    return out


def test_absurd_values_and_crafted_files_are_case_errors(tmp_path, capsys):
    need_core()
    one_line(cli("run", CASE, "--set", "dx=1e-300", "--no-output"), 2, "dx")
    out = tmp_path / "noconc.h5"
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    one_line(cli("plot", out, "--field", "conc", "-o", tmp_path / "c.png"), 2, "concentration")
    assert not (tmp_path / "c.png").exists()
    from sph2p.cli import main

    for p in _crafted(tmp_path):
        for args in (["info", str(p)], ["plot", str(p), "-o", str(tmp_path / "x.png")]):
            capsys.readouterr()
            status = main(args)  # in-process: the same handlers as the command, faster
            err = capsys.readouterr().err
            assert status in (0, 2), (p.name, status, err)
            assert "internal error" not in err and "Traceback" not in err, (p.name, err)
            if status == 2:
                assert len(err.strip().splitlines()) == 1 and p.name in err, err


# ----------------------------------------------------------------------------- 13. solver errors


def test_every_solver_error_is_one_line_with_the_cli_status(tmp_path):
    bad = tmp_path / "bad.nml"
    bad.write_text('&sph2p\n  name = "bad"\n  dx = "abc"\n/\n')
    one_line(
        solver(bad, "-o", tmp_path / "a.sphraw"), 2, 'dx = "abc" (line 3): expected a real number'
    )
    bad.write_text("&sph2p\n  dxx = 0.1\n/\n")
    one_line(solver(bad, "-o", tmp_path / "b.sphraw"), 2, "unknown parameter dxx")
    one_line(solver(tmp_path / "missing.nml"), 2, "does not exist")
    one_line(solver(bad, "--frobnicate"), 2, "unknown option")
    fails = case_file(tmp_path, "fails.nml", rho_max_ratio=1.0001)
    out = tmp_path / "fails.sphraw"
    line = one_line(solver(fails, "-o", out, "--quiet"), 3, "rho_max_ratio")
    assert "step 1" in line
    res = sph2p.open(out)  # the last good state and the message are in the stream
    assert res.truncated is None and "rho_max_ratio" in res.failed and len(res) == 2
    big = case_file(tmp_path, "big.nml", dx=0.0005)  # 4e6 particles: 272 MB of arrays
    one_line(
        solver(big, "-o", tmp_path / "big.sphraw", preexec=as_limit(200 * 2**20)),
        4,
        "cannot allocate",
    )
    assert not list(tmp_path.glob("*.lock"))


# ----------------------------------------------------------------------------- 14. temporary files


def _tmp_env(tmp_path: Path) -> dict:
    (tmp_path / "tmp").mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(tmp_path / "tmp")}


def _leftovers(tmp_path: Path) -> list[str]:
    left = [p.name for p in tmp_path.glob("*.tmp")] + [p.name for p in tmp_path.glob("*.lock")]
    left += [p.name for p in tmp_path.glob(".*.tmp")]
    root = tmp_path / "tmp"
    left += [str(p.relative_to(root)) for p in root.glob("sph2p-tmp-*/run-*")]
    return left


def test_temporary_files_are_removed_on_sigterm_and_swept_after_sigkill(tmp_path):
    need_core()
    env = _tmp_env(tmp_path)
    # t_end = 1 s (about 2 s of running after the second frame): room for the signal to arrive
    # on a loaded machine (at 0.3 s a run once ended before it)
    slow = ["still_water", "--set", "dx=0.05", "t_end=1", "dt_out=0.02", "--threads", "1", "-q"]
    # a shell that starts the suite in the background (nohup ... &) hands it SIGINT ignored, and
    # the runs would inherit that: give them the default
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    # 128 + the signal, as the CLI's documentation says (SIGHUP 129, as sph2p-solver)
    for sig, status in (
        (signal.SIGTERM, 128 + signal.SIGTERM),
        (signal.SIGINT, 130),
        (signal.SIGHUP, 128 + signal.SIGHUP),
    ):
        out = tmp_path / f"{sig.name}.h5"
        proc = subprocess.Popen(
            [sys.executable, "-m", "sph2p", "run", *slow, "-o", str(out)],
            env=env,
            stderr=subprocess.PIPE,
            text=True,
        )
        _wait_frames(out, 2)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == status, err
        assert "resume" in err and "Traceback" not in err
        assert _leftovers(tmp_path) == [], _leftovers(tmp_path)
        assert len(sph2p.open(out)) >= 2
    out = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, "-m", "sph2p", "run", *slow, "-o", str(out)], env=env)
    _wait_frames(out, 2)
    proc.kill()
    proc.wait(timeout=30)
    left = _leftovers(tmp_path)
    # the dead run's lock is left (SIGKILL cannot be caught); the driver keeps no temporary
    # folder since the case crosses to the core as arrays
    assert "killed.h5.lock" in left, left
    for d in (tmp_path / "tmp").glob("sph2p-tmp-*/run-*"):
        os.utime(d, (time.time() - 3600, time.time() - 3600))  # older than the sweep's guard
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / f"killed.xmf.{dead.pid}.abcd.tmp").write_text("half an xmf")
    r = cli("run", *slow, "-o", out, "--resume", env=env)
    assert r.returncode == 0, r.stderr
    assert _leftovers(tmp_path) == [], _leftovers(tmp_path)
    assert sph2p.open(out).times[-1] == 1.0


def test_a_failed_xdmf_write_leaves_no_temporary_file(tmp_path, monkeypatch):
    w = H5Writer(tmp_path / "x.h5", {"name": "x"}, 3)
    before = xdmf_path(tmp_path / "x.h5").read_bytes()

    # the XDMF grows in place (one grid and the tail per frame): the disk fills in the middle of
    # that write, after part of it is on the disk; the appender must put the file back
    real_pwrite, calls = os.pwrite, []

    def full(fd, data, offset):
        calls.append(offset)
        if len(calls) == 1:
            real_pwrite(fd, bytes(data[: len(data) // 2]), offset)
            raise OSError(28, "No space left on device")
        return real_pwrite(fd, data, offset)

    monkeypatch.setattr(os, "pwrite", full)
    with pytest.raises(OutputError, match="No space left"):
        w.write_frame(0.0, 0, _frame(3))
    monkeypatch.undo()
    w.close()
    assert _leftovers(tmp_path) == [] and xdmf_path(tmp_path / "x.h5").read_bytes() == before
    assert len(sph2p.open(tmp_path / "x.h5")) == 1  # the frame itself is complete in the .h5


def _wait_frames(path: Path, k: int, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        time.sleep(0.05)
        if path.exists():
            try:
                if len(sph2p.open(path)) >= k:
                    return
            except sph2p.Sph2pError:
                pass
    raise AssertionError(f"{path}: fewer than {k} frames after {timeout} s")


def test_memory_limit_error_names_the_largest_part(monkeypatch):
    c = sph2p.Case.load(CASE).set(dx=0.001)  # 5e5 particles, about 0.3 GB
    monkeypatch.setattr(resources, "available_memory", lambda threads=0: (10 * 2**20, "a test"))
    with pytest.raises(MemoryLimitError) as e:
        resources.check_memory(c)
    assert "core state" in str(e.value) and "increase dx" in str(e.value)
    assert "10 MB available under a test" in str(e.value)


def test_solver_with_no_room_at_all_exits_4_not_a_case_error(tmp_path):
    """A file-size limit of 0 (or 100) bytes: the case is read in memory (a scratch copy on the
    disk once failed there and was reported as the case file's 'End of file', exit 2); the run
    then stops at its first write with exit 4 and one line, and leaves nothing behind."""
    nml = case_file(tmp_path)
    for limit in (0, 100):
        out = tmp_path / f"lim{limit}" / "o.sphraw"
        out.parent.mkdir()
        one_line(solver(nml, "-o", out, "--quiet", preexec=fsize_limit(limit)), 4, "disk is full")
        assert list(out.parent.iterdir()) == []


def test_a_new_run_with_no_room_leaves_nothing_and_says_so(tmp_path):
    """`sph2p run` on a nearly full disk exits 4 with one line in sph2p's
    words and leaves no file. The limits: no room for the header (4 KB, 8 KB: the header of
    the 1 m tank at its default dx is larger) and room for the header but not frame 0 (60 KB);
    the line says what is left ("nothing"), not "its 0 complete frames". The same with
    --overwrite of an earlier result, which stays byte for byte."""
    need_core()
    run = ["run", CASE, "--set", "t_end=0.05", "--threads", "1", "-q"]
    for kb in (4, 8, 60):
        out = tmp_path / f"new{kb}" / "o.h5"
        out.parent.mkdir()
        line = one_line(cli(*run, "-o", out, preexec=fsize_limit(kb * 1024)), 4, "no room")
        assert "nothing" in line and "0 complete" not in line, line
        assert list(out.parent.iterdir()) == []
    out = tmp_path / "old" / "o.h5"
    out.parent.mkdir()
    assert cli("run", CASE, *TINY, "-o", out, "-q").returncode == 0
    before = hashes(out.parent)
    r = cli(*run, "-o", out, "--overwrite", preexec=fsize_limit(60 * 1024))
    line = one_line(r, 4, "no room to write frame 000000")
    assert "new run's file beside it is removed" in line and "unchanged" in line, line
    assert hashes(out.parent) == before
