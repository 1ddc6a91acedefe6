"""Single-phase physics against outside references: mass exact and momentum conserved by the pair
forces; the hydrostatic pressure rho g (H - y) of a still tank; the dam-break surge front against
the Koshizuka & Oka (1996) experiment."""

from __future__ import annotations

import numpy as np
import sph2p
from conftest import run_case, water
from sph2p import analytic


def test_mass_exact_and_momentum_conserved_by_pair_forces():
    """A free water block (no walls, no gravity) given random velocities: every pair force is
    antisymmetric and the predictor-corrector is linear in the rates, so total momentum is conserved
    to round-off while the block deforms, and masses never change."""
    case = sph2p.Case.load("hydrostatic").set(
        dx=0.02, gravity=0.0, c0_water=20.0, t_end=0.05,
        wall_left=False, wall_right=False, wall_bottom=False, wall_top=False,
        block_x0={1: 0.3}, block_x1={1: 0.7}, block_y0={1: 0.3}, block_y1={1: 0.7},
    )
    sim = sph2p.Simulation(case)
    rng = np.random.default_rng(7)
    w = water(sim)
    sim.arrays["u"][w] = rng.normal(0, 0.2, w.sum())
    sim.arrays["v"][w] = rng.normal(0, 0.2, w.sum())
    m0 = sim.mass.copy()
    px0, py0 = (sim.mass * sim.u)[w].sum(), (sim.mass * sim.v)[w].sum()
    scale = (sim.mass * np.hypot(sim.u, sim.v))[w].sum()
    while sim.t < 0.05:
        sim.advance(0.05, max_steps=10000, threads=1)
    assert sim.step > 100
    np.testing.assert_array_equal(sim.mass, m0)  # masses are never touched
    px, py = (sim.mass * sim.u)[w].sum(), (sim.mass * sim.v)[w].sum()
    # round-off of ~1e3 particles x 1e2 steps on O(1) terms: ~1e-12 of the momentum scale
    assert abs(px - px0) < 1e-10 * scale and abs(py - py0) < 1e-10 * scale
    # the motion was real: the velocities changed substantially
    assert np.abs(sim.u[w] - 0).mean() > 0.01


def test_hydrostatic_pressure_after_one_second():
    """Still tank of side 1 m half full, dx = 0.02: after 1 s the pressure is rho g (H - y)."""
    sim = run_case("hydrostatic", 1.0, dx=0.02)
    w = water(sim)
    pe = analytic.hydrostatic_pressure(sim.y[w], 0.5, rho_water=1000.0, g=9.81)
    err = np.mean(np.abs(sim.p[w] - pe)) / (1000.0 * 9.81 * 0.5)
    # measured 0.7-0.9 % at 0.9-1 s (4 % at dx = 0.04: the free-surface layer of truncated kernels
    # is a larger share of the depth); 2 % leaves room for the start-up ringing and still flags
    # a missing gradient correction (1.4 %+) or a broken wall term (>= 6 %)
    assert err < 0.02
    # the tank stays still: spurious speeds well below the gravity-wave speed sqrt(g H) = 2.2 m/s
    assert np.hypot(sim.u, sim.v)[w].max() < 0.1
    # nothing leaks: all water inside the tank
    assert sim.x[w].min() > 0 and sim.x[w].max() < 1.0 and sim.y[w].min() > 0


def test_dam_break_front_against_koshizuka_oka():
    """Surge front Z = z/L against T = t sqrt(2g/L), dx = L/20, up to T = 3."""
    L, g = 0.146, 9.81
    case = sph2p.Case.load("dam_break").set(dx=L / 20, t_end=0.27)
    sim = sph2p.Simulation(case)
    ref = analytic.koshizuka_oka_front()
    T_ref, Z_ref = np.asarray(ref["T"]), np.asarray(ref["Z"])
    Ts, Zs = [0.0], [1.0]
    for t in np.arange(0.01, 0.27 + 1e-9, 0.01):
        sim.advance(t, max_steps=100000, threads=1)
        front = analytic.dam_break_front({"x": sim.x, "y": sim.y, "phase": sim.phase}, L / 20)
        Ts.append(t * np.sqrt(2 * g / L))
        Zs.append(front / L)
    Z_sim = np.interp(T_ref, Ts, Zs)
    rel = (Z_sim - Z_ref) / Z_ref
    # Inviscid SPH on a frictionless bed runs ahead of the experiment, whose gate takes time to lift
    # (physics.md 14.1); published SPH lies 5-15 % ahead at T = 2-3. Band: -10 % .. +20 %.
    assert np.all(rel > -0.10), rel
    assert np.all(rel < 0.20), rel
    print(np.round(rel, 3))
    assert Zs[-1] > 3.0  # the front did travel (experiment: 3.6 at T = 3.1)


def test_paper_repulsive_walls_hold_the_water():
    """wall_model = 'repulsive' (the paper's Monaghan-Kos/Rogers walls alone) keeps the water in
    the tank; its hydrostatic error is several times the ghost walls' (README, method choices)."""
    sim = run_case("hydrostatic", 0.5, dx=0.04, wall_model="repulsive")
    w = water(sim)
    assert sim.x[w].min() > -0.02 and sim.x[w].max() < 1.02 and sim.y[w].min() > -0.02
    pe = analytic.hydrostatic_pressure(sim.y[w], 0.5, rho_water=1000.0, g=9.81)
    err = np.mean(np.abs(sim.p[w] - pe)) / (1000.0 * 9.81 * 0.5)
    # measured 5-25 % (the stand-off of about a particle spacing raises the surface and the first
    # layer rings); the bound only says the column stands and is not flung about
    assert err < 0.35, err
