"""A run killed with SIGKILL leaves a readable file, and `sph2p run --resume` continues it to the
same final state as an uninterrupted run (the core's state is the arrays, the time and the step
counter; particle order inside a step is a pure function of positions and ids)."""

from __future__ import annotations

import signal
import subprocess
import sys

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
