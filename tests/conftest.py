"""Shared helpers of the physics tests: run a bundled case with overrides to a time and return the
Simulation. Physics tests use threads=1 so their cost is predictable on the 2-core CI machine."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest


@pytest.fixture(scope="session")
def api():
    """The f2py module of the core (tests needing it are skipped if it is not built)."""
    core = pytest.importorskip("sph2p._core")
    return core.sph2p_api


def run_case(name: str, t: float, threads: int = 1, **overrides):
    """Simulation of bundled case ``name`` with ``overrides``, advanced to time ``t`` (s)."""
    import sph2p

    case = sph2p.Case.load(name).set(**overrides)
    sim = sph2p.Simulation(case)
    while sim.t < t - 1e-12:
        sim.advance(t, max_steps=100000, threads=threads)
    return sim


def water(sim):
    return sim.phase == 1


def air(sim):
    return sim.phase == 2


def speed(sim):
    return np.hypot(sim.u, sim.v)


def stop_after_frames(proc, path, frames: int = 4, sig=signal.SIGTERM, wait: float = 120.0):
    """Wait until the run of ``proc`` has at least ``frames`` complete frames in ``path`` (its
    header or a frame may be mid-write), then send it ``sig`` and wait for it to end; the run must
    not have finished first. A process still alive at the end is killed."""
    import sph2p

    deadline = time.monotonic() + wait
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            if path.exists() and path.stat().st_size > 0:
                try:
                    if len(sph2p.open(path)) >= frames:
                        break
                except sph2p.Sph2pError:  # the header or the first frame may be mid-write
                    pass
        assert proc.poll() is None, "the run finished before it could be stopped"
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
