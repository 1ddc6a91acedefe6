"""Shared helpers of the physics tests: run a bundled case with overrides to a time and return the
Simulation. Physics tests use threads=1 so their cost is predictable on the 2-core CI machine."""

from __future__ import annotations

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
