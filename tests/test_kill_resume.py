"""A run killed with SIGKILL leaves a readable file, and `sph2p run --resume` continues it to the
same final state as an uninterrupted run (the core's state is the arrays, the time and the step
counter; particle order inside a step is a pure function of positions and ids)."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import sph2p
from conftest import stop_after_frames

ARGS = ["still_water", "--set", "dx=0.05", "t_end=0.3", "dt_out=0.02", "--threads", "1", "--quiet"]


def cli(*args):
    return [sys.executable, "-m", "sph2p", *args]


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    pytest.importorskip("sph2p._core")
    full = tmp_path / "full.h5"
    subprocess.run(cli("run", *ARGS, "-o", str(full)), check=True, timeout=600)

    cut = tmp_path / "cut.h5"
    proc = subprocess.Popen(cli("run", *ARGS, "-o", str(cut)))
    stop_after_frames(proc, cut, 4, signal.SIGKILL, wait=300)  # a few frames, then no warning
    killed = sph2p.open(cut)  # readable up to its last complete frame
    assert 4 <= len(killed) < len(sph2p.open(full))

    subprocess.run(cli("run", *ARGS, "-o", str(cut), "--resume"), check=True, timeout=600)
    a, b = sph2p.open(full).last(), sph2p.open(cut).last()
    assert a.time == b.time and a.step == b.step
    for f in ("x", "y", "u", "v", "rho", "p"):
        np.testing.assert_array_equal(a[f], b[f])  # the same steps: identical, not just close


@pytest.mark.parametrize("scheme", ["paper", "riemann"])
def test_a_converted_raw_stream_resumes_exactly_or_is_refused(tmp_path, scheme):
    """sph2p-solver to t = 0.08 s, `sph2p convert`, `sph2p run --resume` to 0.16 s: the last
    frame equals an uninterrupted `sph2p run` bit for bit (the raw frames carry the integrator's
    rates; before, such a resume ended 4.6e-4 m and 56 Pa off without a word). A file whose last
    frame lacks the rates is refused with exit 2 naming --inexact-resume, and continues with it."""
    import shutil

    import h5py

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    base = {"dx": 0.0146, "dt_out": 0.04, "scheme": scheme, "integrator": "symplectic"}
    nml = tmp_path / "db.nml"
    sph2p.Case.load("dam_break").set(**base, t_end=0.08).write_namelist(nml)
    longer = ["dam_break", "--set", *(f"{k}={v}" for k, v in base.items()), "t_end=0.16"]
    longer += ["--threads", "1", "--quiet"]
    raw, h5, ref = tmp_path / "db.sphraw", tmp_path / "db.h5", tmp_path / "ref.h5"
    assert (
        subprocess.run([exe, str(nml), "-o", str(raw), "--threads", "1", "--quiet"]).returncode == 0
    )
    assert subprocess.run(cli("convert", str(raw), str(h5)), capture_output=True).returncode == 0
    stripped = tmp_path / "stripped.h5"
    shutil.copy(h5, stripped)
    r = subprocess.run(
        cli("run", *longer, "-o", str(h5), "--resume"), capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert subprocess.run(cli("run", *longer, "-o", str(ref)), capture_output=True).returncode == 0
    a, b = sph2p.open(h5), sph2p.open(ref)
    assert a.times[-1] == b.times[-1] == 0.16
    for f in ("x", "y", "u", "v", "rho", "p"):
        assert np.array_equal(a.last()[f], b.last()[f]), f
    with h5py.File(stripped, "a") as f:  # what an older solver's stream converted to
        del f["frames"][sorted(f["frames"])[-1]]["carry"]
    r = subprocess.run(
        cli("run", *longer, "-o", str(stripped), "--resume"), capture_output=True, text=True
    )
    assert r.returncode == 2 and "--inexact-resume" in r.stderr and len(r.stderr.splitlines()) == 1
    r = subprocess.run(
        cli("run", *longer, "-o", str(stripped), "--resume", "--inexact-resume"),
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert sph2p.open(stripped).times[-1] == 0.16


def test_convert_of_a_stream_still_being_written_is_a_consistent_prefix(tmp_path):
    """`sph2p convert` of a .sphraw that sph2p-solver is still writing: it converts the frames that
    were complete when it read the stream, says how many, and marks the HDF5 partial (it once said
    67 frames and wrote 60, and exited 0 with nothing marking the file). The frames converted are
    the stream's own, bit for bit; once the solver has ended, a conversion is whole. The run (4 s
    of a 560-particle tank, about 8 s here) outlasts the wait for 5 frames and the conversion."""
    import shutil

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    nml = tmp_path / "sw.nml"
    sph2p.Case.load("still_water").set(dx=0.05, t_end=4.0, dt_out=0.02).write_namelist(nml)
    raw, h5 = tmp_path / "sw.sphraw", tmp_path / "sw.h5"
    proc = subprocess.Popen([exe, str(nml), "-o", str(raw), "--threads", "1", "--quiet"])
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            time.sleep(0.05)
            with contextlib.suppress(sph2p.Sph2pError, OSError):
                if len(sph2p.open(raw)) >= 5:
                    break
        r = subprocess.run(cli("convert", str(raw), str(h5)), capture_output=True, text=True)
        assert proc.poll() is None, "the solver ended before the conversion: nothing was tested"
    finally:
        proc.wait(timeout=120)
    assert r.returncode == 0, r.stderr
    conv = sph2p.open(h5)
    k = len(conv)
    assert k >= 5 and f"{k} complete frames" in r.stderr and "partial" in r.stderr, r.stderr
    assert conv.partial and f"{k} complete frames" in conv.partial
    whole = sph2p.open(raw)
    assert len(whole) == 201 and whole.truncated is None
    for i in (0, k - 1):
        for f in ("x", "y", "u", "v", "rho", "p"):
            assert np.array_equal(conv.frame(i)[f], whole.frame(i)[f]), (i, f)
    r = subprocess.run(cli("convert", str(raw), str(h5), "--overwrite"), capture_output=True)
    assert r.returncode == 0 and len(sph2p.open(h5)) == 201 and not sph2p.open(h5).partial
