"""A run killed with SIGKILL leaves a readable file, and `sph2p run --resume` continues it to the
same final state as an uninterrupted run (the core's state is the arrays, the time and the step
counter; particle order inside a step is a pure function of positions and ids)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import sph2p

ARGS = ["still_water", "--set", "dx=0.05", "t_end=0.3", "dt_out=0.02", "--threads", "1", "--quiet"]


def cli(*args):
    return [sys.executable, "-m", "sph2p", *args]


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    pytest.importorskip("sph2p._core")
    full = tmp_path / "full.h5"
    subprocess.run(cli("run", *ARGS, "-o", str(full)), check=True, timeout=600)

    cut = tmp_path / "cut.h5"
    proc = subprocess.Popen(cli("run", *ARGS, "-o", str(cut)))
    deadline = time.time() + 300
    while time.time() < deadline:  # wait for a few complete frames, then kill without warning
        time.sleep(0.2)
        if cut.exists():
            try:
                if len(sph2p.open(cut)) >= 4:
                    break
            except sph2p.Sph2pError:  # the first frame may be mid-write
                pass
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    killed = sph2p.open(cut)  # readable up to its last complete frame
    assert 4 <= len(killed) < len(sph2p.open(full))

    subprocess.run(cli("run", *ARGS, "-o", str(cut), "--resume"), check=True, timeout=600)
    a, b = sph2p.open(full).last(), sph2p.open(cut).last()
    assert a.time == b.time and a.step == b.step
    for f in ("x", "y", "u", "v", "rho", "p"):
        np.testing.assert_array_equal(a[f], b[f])  # the same steps: identical, not just close
