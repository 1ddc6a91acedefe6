"""Walls of any shape, at rest and moving (the solid_* parameters, docs/method.md section 9.3),
against outside references: the hydrostatic pressure rho g (H - y) on a sloping bed and in a
circular container, a column held at rest by a gate, the prescribed motion of a piston's wall
particles, and a resumed run with a moving solid equal to the uninterrupted one."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sph2p
from sph2p.errors import CaseError
from sph2p.motion import table_overrides

RHO, G = 1000.0, 9.81


def _hydro_error(case: sph2p.Case, t_end: float) -> tuple[float, float, int]:
    """E_mean = mean over water of |p - rho g (H - y)| / (rho g H), H the lattice's water level,
    and the largest water speed, after t_end; and the water particle count."""
    sim = sph2p.Simulation(case.set(t_end=t_end, dt_out=t_end))
    w = np.asarray(sim.state()["phase"]) == 1
    level = float(np.asarray(sim.state()["y"])[w].max()) + 0.5 * case["dx"]
    sim.advance(t_end, max_steps=10**8)
    st = sim.state()
    y, p = np.asarray(st["y"])[w], np.asarray(st["p"])[w]
    err = float(np.mean(np.abs(p - RHO * G * (level - y))) / (RHO * G * level))
    speed = float(np.hypot(np.asarray(st["u"])[w], np.asarray(st["v"])[w]).max())
    return err, speed, int(w.sum())


@pytest.mark.parametrize("name", ["hydrostatic_slope", "hydrostatic_circle"])
@pytest.mark.parametrize("scheme", ["paper", "riemann"])
def test_water_at_rest_against_a_slope_and_in_a_circle(name, scheme):
    """After 1 s at dx = 0.02 the pressure is still rho g (H - y) and the water near rest.
    Measured: E_mean 0.19-0.67 % and speeds 0.02-0.09 m/s; the rectangular tank gives 0.37-0.56 %
    and 0.05-0.09 m/s here (the start-up ringing of a lattice at rest). 1 % and
    0.15 m/s (7 % of sqrt(g H) = 2.2 m/s) leave room for that ringing; the same solids without
    their ghost layers (wall_model = 'repulsive') give 2.1-4.2 % and 0.17-0.62 m/s, and fail."""
    case = sph2p.Case.load(name).set(scheme=scheme)
    err, speed, n = _hydro_error(case, 1.0)
    assert n > 700
    assert err < 0.01
    assert speed < 0.15


def test_the_lattice_is_cut_along_the_bed():
    """No water site lies in or on the sloping bed, and the water fills what is above it: the
    count is the lattice sites above the line y = 0.3 - 0.2 x and below 0.5 m (counted here)."""
    case = sph2p.Case.load("hydrostatic_slope").set(dx=0.02)
    st = sph2p.Simulation(case).state()
    w = np.asarray(st["phase"]) == 1
    x, y = np.asarray(st["x"])[w], np.asarray(st["y"])[w]
    d = (y - (0.3 - 0.2 * x)) / np.hypot(1.0, 0.2)  # signed distance from the bed
    assert d.min() > 0
    g = (np.arange(50) + 0.5) * 0.02
    gx, gy = np.meshgrid(g, g)
    # sites on the line (ten of them) are the bed's: d > 1e-6 dx, the core's round-off margin
    dist = (gy - (0.3 - 0.2 * gx)) / np.hypot(1.0, 0.2)
    expect = int(np.sum((dist > 2e-8) & (gy < 0.5)))
    assert w.sum() == expect


def _gate_case(**kw) -> sph2p.Case:
    """The dam-break column (L = 0.146 m, 2L high) held by a 'rect' gate 0.03 m thick at x = L."""
    L = 0.146
    case = sph2p.Case.load("dam_break").set(dx=L / 20, dt_out=0.05)
    case.set(
        "solid_shape(1)='rect'",
        f"solid_x0(1)={L}",
        f"solid_x1(1)={L + 0.03}",
        "solid_y0(1)=0.0",
        "solid_y1(1)=0.4",
    )
    return case.set(**kw) if kw else case


def test_a_gate_holds_the_column_until_it_is_lifted():
    """A gate lifted at t0 = 0.1 s: before t0 the column stands still (front at L - dx/2, speeds
    below 2 % of sqrt(2 g L) = 1.7 m/s: the tank walls alone ring at 0.04 m/s); after it the water
    runs out under the gate (the front passes 1.5 L by t = 0.25 s: the free collapse of
    Koshizuka & Oka reaches Z = 2.2 at T = 1.6)."""
    L = 0.146
    case = _gate_case()
    case.set(
        "solid_motion(1)='ramp'",
        "solid_v(1)=1.5",
        "solid_ramp(1)=0.01",
        "solid_t0(1)=0.1",
        t_end=0.25,
    )
    sim = sph2p.Simulation(case)
    w = np.asarray(sim.state()["phase"]) == 1
    sim.advance(0.1, max_steps=10**8)
    st = sim.state()
    x = np.asarray(st["x"])[w]
    assert x.max() < L
    assert np.hypot(np.asarray(st["u"])[w], np.asarray(st["v"])[w]).max() < 0.034
    sim.advance(0.25, max_steps=10**8)
    assert np.asarray(sim.state()["x"])[w].max() > 1.5 * L


def test_a_piston_follows_its_prescribed_motion():
    """The wall particles of a 'sine' piston are where x0 + a sin(2 pi t / T) puts them, to
    round-off, with the law's velocity; the tank's own wall particles do not move."""
    case = sph2p.Case.load("hydrostatic").set(dx=0.04, t_end=0.3, wall_left=False)
    case.set(
        "solid_shape(1)='rect'",
        "solid_x0(1)=0.0",
        "solid_x1(1)=0.2",
        "solid_y0(1)=0.0",
        "solid_y1(1)=0.7",
        "solid_motion(1)='sine'",
        "solid_ax(1)=0.02",
        "solid_period(1)=0.5",
        "block_x0(1)=0.2",
    )
    sim = sph2p.Simulation(case)
    st0 = sim.state()
    walls = np.asarray(st0["phase"]) == 0
    x0, y0 = np.asarray(st0["x"])[walls].copy(), np.asarray(st0["y"])[walls].copy()
    piston = (x0 > -0.05) & (x0 < 0.25) & (y0 > 1e-9) & (y0 < 0.75)
    assert piston.sum() > 20
    for t in (0.1, 0.2, 0.3):
        sim.advance(t, max_steps=10**8)
        st = sim.state()
        xw, yw = np.asarray(st["x"])[walls], np.asarray(st["y"])[walls]
        uw = np.asarray(st["u"])[walls]
        w = 2 * np.pi / 0.5
        expect = x0[piston] + 0.02 * np.sin(w * t)
        np.testing.assert_allclose(xw[piston], expect, rtol=0, atol=1e-12)
        np.testing.assert_allclose(uw[piston], 0.02 * w * np.cos(w * t), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(yw, y0)
        np.testing.assert_array_equal(xw[~piston], x0[~piston])


def test_a_run_with_a_moving_gate_resumes_bit_for_bit(tmp_path):
    """Run to 0.1 s in one go, and to 0.05 s then --resume to 0.1 s, with the gate moving the
    whole time: the same final state bit for bit (the solids are placed as a pure function of
    time, and the lists are rebuilt at the output times in both runs)."""
    base = _gate_case().set("solid_motion(1)='ramp'", "solid_v(1)=1.5", "solid_ramp(1)=0.02")
    full, cut = tmp_path / "full.h5", tmp_path / "cut.h5"
    sph2p.run(base.copy().set(t_end=0.1), output=full, progress=False, threads=1)
    sph2p.run(base.copy().set(t_end=0.05), output=cut, progress=False, threads=1)
    sph2p.run(base.copy().set(t_end=0.1), output=cut, progress=False, threads=1, resume=True)
    a, b = sph2p.open(full).last(), sph2p.open(cut).last()
    assert a.time == b.time and a.step == b.step
    for f in ("x", "y", "u", "v", "rho", "p"):
        np.testing.assert_array_equal(a[f], b[f])


@pytest.mark.parametrize(
    ("sets", "words"),
    [
        (["solid_shape(1)='polygon'", "solid_first(1)=1", "solid_last(1)=2"], "3 vertices"),
        (["solid_shape(1)='polyline'", "solid_first(1)=0", "solid_last(1)=2"], "solid_first"),
        (["solid_shape(1)='rect'", "solid_x1(1)=-1"], "solid_x1 > solid_x0"),
        (["solid_shape(1)='circle'"], "radius > 0"),
        (
            [
                "solid_shape(1)='rect'",
                "solid_x1(1)=0.1",
                "solid_y1(1)=0.1",
                "solid_motion(1)='ramp'",
                "solid_t0(1)=2",
                "solid_t1(1)=1",
            ],
            "later than solid_t0",
        ),
    ],
)
def test_a_malformed_solid_is_refused_with_its_name(sets, words):
    case = sph2p.Case.load("hydrostatic")
    with pytest.raises(CaseError, match=words):
        case.set(*sets)


def test_a_sensor_in_a_rolling_tank_moves_with_it():
    """probe_solid: sensor 1 of sloshing_roll sits in the tank's left wall; at any time it is
    where the rigid rotation theta = a sin(2 pi (t - t0)/T) about (0.5, 0.07) m puts it (the law
    of docs/method.md section 9.3, computed here), and it reads what a fixed sensor placed there
    reads (the same particles, the same points)."""
    from sph2p import probes as P

    case = sph2p.Case.load("sloshing_roll").set(dx=0.008)
    r = case.resolved()
    sensor = P.probes_of(r)[0]
    assert sensor.solid == 1
    a, period, t0 = 0.0698132, 1.6295, 0.19
    sim = sph2p.Simulation(case)
    for t in (0.1, t0 + period / 4, t0 + 0.6 * period):
        th = a * math.sin(2 * math.pi * (t - t0) / period) if t > t0 else 0.0
        rx, ry = sensor.x - 0.5, sensor.y - 0.07
        expect = (
            0.5 + math.cos(th) * rx - math.sin(th) * ry,
            0.07 + math.sin(th) * rx + math.cos(th) * ry,
        )
        got = P.solid_placer(r, 1, t)(np.array([[sensor.x, sensor.y]]))[0]
        np.testing.assert_allclose(got, expect, rtol=0, atol=1e-12)
        sim.advance(t, max_steps=10**8)
        st = sim.state()
        fixed = P.Probe(2, "pressure", float(got[0]), float(got[1]), 0.0, 1)
        moving, still = P.measure([sensor, fixed], st, r, time=t)
        assert moving == still
    assert np.isfinite(still)  # wet: the sensor sits at the still-water level


def test_the_load_on_a_solid_is_the_hydrostatic_thrust_and_weight(tmp_path):
    """force_x / moment probes: the water at rest behind the gate of dam_break_gate pushes it with
    rho g H^2 / 2 = 441.45 N/m, at H/3 above the bed (moment -rho g H^3 / 6 about the gate's foot);
    the water in the circular container weighs rho g A on it, A its particles' area. Measured
    0.5 % (thrust), 2.0 % (moment) and 2.1 % (weight): the Shepard reading at the wall sits
    about h/2 inside the fluid near the bed and the surface (an O(h/H) error, 0.1 % and 0.5 % at
    half the spacing); 1.5 %, 4 % and 4 % allow it and fail a sign, a factor or a missed face.
    The thrust is also what the case's own probe 5 writes into the output at t = 0."""
    from sph2p import probes as P

    case = sph2p.Case.load("dam_break_gate").set("solid_motion(1)='fixed'", dx=0.015)
    r = case.resolved()
    st = sph2p.Simulation(case).state()
    fx, fy, mz = P.solid_load(st, r, 1, 0.0, (0.6, 0.0))
    thrust = 0.5 * RHO * G * 0.3**2
    assert fx == pytest.approx(thrust, rel=0.015)
    assert mz == pytest.approx(-RHO * G * 0.3**3 / 6, rel=0.04)
    assert abs(fy) < 1e-6 * thrust  # a vertical gate: no vertical load
    out = tmp_path / "gate.h5"
    sph2p.run(case.copy().set(t_end=0.02, dt_out=0.01), output=out, progress=False, threads=1)
    series = {s.probe.kind: s for s in sph2p.read_probes(out)}
    assert series["force_x"].unit == "N/m"
    assert series["force_x"].value[0] == pytest.approx(thrust, rel=0.015)

    case = sph2p.Case.load("hydrostatic_circle").set(dx=0.02)
    st = sph2p.Simulation(case).state()
    w = np.asarray(st["phase"]) == 1
    area = float((np.asarray(st["mass"])[w] / np.asarray(st["rho"])[w]).sum())
    fx, fy, _ = P.solid_load(st, case.resolved(), 1, 0.0)
    assert fy == pytest.approx(-RHO * G * area, rel=0.04)
    assert abs(fx) < 1e-3 * RHO * G * area  # symmetric


def _rest_to_rest(t, a, period):
    """A law at rest at both ends: a (1 - cos(2 pi t / T)) / 2 over one period, its velocity and
    acceleration."""
    w = 2 * np.pi / period
    return a * (1 - np.cos(w * t)) / 2, a * w * np.sin(w * t) / 2, a * w * w * np.cos(w * t) / 2


def test_a_motion_table_follows_its_samples_and_converges_to_the_law():
    """solid_motion = 'table': the piston's wall particles follow a C1 cubic through samples of a
    law at rest at both ends (x = a (1 - cos(2 pi t / T)) / 2, a = 2 cm, T = 0.5 s). At the
    samples the positions are the samples (to round-off); between them the error against the
    law falls with the sample spacing at order >= 2.5 (a cubic Hermite with centred slopes:
    order 3 for the position), and the velocity matches the law's within 1 % of its peak at 65
    samples. Measured through the core's own placement (the API's solid_place)."""
    from sph2p.probes import solid_placer

    a, period = 0.02, 0.5
    base = sph2p.Case.load("hydrostatic").set(dx=0.04, wall_left=False)
    base.set(
        "solid_shape(1)='rect'",
        "solid_x0(1)=0.0",
        "solid_x1(1)=0.2",
        "solid_y0(1)=0.0",
        "solid_y1(1)=0.7",
        "block_x0(1)=0.2",
    )
    pts = np.array([[0.2, 0.3], [0.0, 0.0]])
    errors = []
    for n in (17, 33, 65):
        ts = np.linspace(0.0, period, n)
        xs = _rest_to_rest(ts, a, period)[0] + 0.2  # positions, counted from the first sample
        case = base.copy().set(**table_overrides(1, list(ts), list(xs), table=base.params))
        for t in ts[::4]:
            got = solid_placer(case.params, 1, float(t))(pts)
            np.testing.assert_allclose(
                got[:, 0] - pts[:, 0], xs[list(ts).index(t)] - xs[0], rtol=0, atol=1e-15
            )
        tt = np.linspace(0.0, period, 97)[1:-1] + 1e-3
        moved = np.array([solid_placer(case.params, 1, float(t))(pts)[0, 0] - 0.2 for t in tt])
        errors.append(float(np.abs(moved - _rest_to_rest(tt, a, period)[0]).max()))
    order = math.log2(errors[1] / errors[2])
    assert errors[2] < 2e-5 and order >= 2.5, (errors, order)
    # the velocity the ghosts mirror against: the wall particles' u at mid-stroke
    case = base.copy().set(t_end=0.125, dt_out=0.125)
    ts = np.linspace(0.0, period, 65)
    case.set(
        **table_overrides(1, list(ts), list(_rest_to_rest(ts, a, period)[0]), table=case.params)
    )
    sim = sph2p.Simulation(case)
    walls = np.asarray(sim.state()["phase"]) == 0
    x0 = np.asarray(sim.state()["x"])[walls].copy()
    y0 = np.asarray(sim.state()["y"])[walls].copy()
    sim.advance(0.125, max_steps=10**8)
    u = np.asarray(sim.state()["u"])[walls]
    piston = (x0 > -0.05) & (x0 < 0.25) & (y0 > 1e-9) & (y0 < 0.75)  # not the tank's bed
    assert piston.sum() > 20
    peak = a * np.pi / period
    np.testing.assert_allclose(
        u[piston], _rest_to_rest(0.125, a, period)[1], rtol=0, atol=0.01 * peak
    )


def test_a_motion_table_is_read_from_csv_and_refused_when_out_of_order(tmp_path):
    """`sph2p motion-table` turns a CSV (t, y) into the case lines of a 'table' motion, which read
    back as the same samples; samples out of time order are refused by name."""
    import subprocess
    import sys

    csv = tmp_path / "gate.csv"
    csv.write_text("# a gate lifted at 1 m/s after 0.1 s\nt,y\n0,0\n0.1,0\n0.2,0.1\n0.3,0.2\n")
    r = subprocess.run(
        [sys.executable, "-m", "sph2p", "motion-table", str(csv), "--solid", "2"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert "solid_motion(2) = 'table'" in r.stdout and "table_x" not in r.stdout
    text = sph2p.Case.load("dam_break_gate").namelist_text().rstrip().rstrip("/") + r.stdout + "/\n"
    case = sph2p.Case.from_string(text, validate=False)
    assert case["table_t"][:4] == [0.0, 0.1, 0.2, 0.3] and case["table_y"][:4] == [0, 0, 0.1, 0.2]
    assert case["solid_table_last"][1] == 4
    bad = sph2p.Case.load("dam_break_gate")
    over = table_overrides(1, [0.0, 0.2, 0.1], [0.0, 0.0, 0.0], table=bad.params)
    with pytest.raises(CaseError, match=r"table_t\(3\) = 0.1: must be later than table_t\(2\)"):
        bad.set(**over)
