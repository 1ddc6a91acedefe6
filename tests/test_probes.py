"""Probes (sph2p.probes): pressure sensors and free-surface gauges against the hydrostatics of a
still column, their series in the HDF5 output through both entry points (``sph2p run``,
``sph2p-solver`` + ``sph2p convert``), bit for bit across a kill and a resume, the case checks and
the CSV export's refusal to overwrite."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
import sph2p
from conftest import stop_after_frames
from sph2p import analytic, probes

RHO, G = 1000.0, 9.81
DX = 0.02
H = 0.5  # the water depth of `hydrostatic` (block_y1 = 0.5 in a 1 m tank)
PROBES = {
    # slot: (kind, x, y, size)
    1: ("pressure", 0.5, 0.25, 0.0),  # mid-depth, mid-tank, on the lattice's symmetry lines
    2: ("pressure", 0.4137, 0.1529, 0.0),  # anywhere in a cell (no lattice symmetry)
    3: ("pressure", 0.0, 0.2537, 0.06),  # on the left wall, a 3 dx face along it
    4: ("pressure", 1.0, 0.1, 0.05),  # on the right wall, a face sampled at 6 points
    5: ("gauge", 0.5, 0.0, 0.0),
    6: ("gauge", 0.0, 0.0, 0.0),  # at the wall: its mirror images complete the kernel
    7: ("gauge", 0.731, 0.0, 0.0),
}


def probe_settings(spec=PROBES) -> dict:
    kw: dict = {f"probe_{k}": {} for k in ("kind", "x", "y", "size")}
    for slot, (kind, x, y, size) in spec.items():
        kw["probe_kind"][slot] = kind
        kw["probe_x"][slot] = x
        if kind == "pressure":
            kw["probe_y"][slot] = y
            kw["probe_size"][slot] = size
    return kw


def need_core():
    pytest.importorskip("sph2p._core")


@pytest.fixture(scope="module")
def column(tmp_path_factory):
    """`hydrostatic` at dx = 0.02 to t = 0.3 s with the probes above, and its probe series."""
    need_core()
    out = tmp_path_factory.mktemp("probes") / "column.h5"
    case = sph2p.Case.load("hydrostatic").set(dx=DX, t_end=0.3, dt_out=0.1, **probe_settings())
    sph2p.run(case, output=out, progress=False, threads=1)
    return out, {s.probe.index: s for s in sph2p.read_probes(out)}


def hydrostatic(y: float) -> float:
    return float(analytic.hydrostatic_probe_pressure(y, H, rho=RHO, g=G))


def test_pressure_sensors_read_the_hydrostatic_pressure_at_the_start(column):
    """At t = 0 the particles sit on the lattice (centres (i + 1/2) dx) with p_j = rho g (H - y_j),
    exactly linear in y: the Shepard interpolation of a linear field is exact but for the offset of
    the kernel-weighted centre of the neighbours from the sensor point. Over every point of a cell
    of the lattice that offset is at most 0.0055 dx for Wendland at h = 1.3 dx (interior and
    one-sided supports alike: measured on the lattice), plus 1e-4 dx from the volumes m/rho varying
    with depth (rho/rho0 - 1 = p/(rho0 c0^2)). So rho g 0.01 dx = 2 Pa; the plain (not normalised)
    sum would read half at the walls, 1200 Pa off; h or the kernel wrong by 10 % still reads a
    linear field right, which is why the later frames are checked too."""
    _, series = column
    tol = RHO * G * 0.01 * DX
    for slot in (1, 2, 3, 4):
        _, x, y, size = PROBES[slot]
        s = series[slot]
        assert s.time[0] == 0.0 and s.unit == "Pa" and s.probe.kind == "pressure"
        # a face along a side wall: the mean of a linear field over it is its centre's value
        assert abs(s.value[0] - hydrostatic(y)) < tol, (slot, s.value[0], hydrostatic(y))


def test_pressure_sensors_follow_the_still_column(column):
    """At t = 0.1 .. 0.3 s the column rings slightly (its start-up) and the particles move off the
    lattice: the solver's own pressure error is 0.7-0.9 % of rho g H averaged over the particles at
    1 s (test_physics_singlephase), each sensor averages its ~30 neighbours; 1 % of rho g H
    (49 Pa) bounds both. A probe that took one particle (the nearest) would carry the particles'
    noise (its spread of up to 2 % at a wall) and miss it."""
    _, series = column
    tol = 0.01 * RHO * G * H
    for slot in (1, 2, 3, 4):
        _, _, y, _ = PROBES[slot]
        s = series[slot]
        assert s.time.size == 4 and np.all(np.isfinite(s.value))
        assert np.max(np.abs(s.value - hydrostatic(y))) < tol, (slot, s.value, hydrostatic(y))


def test_gauges_read_the_column_height(column):
    """The water fills y < H = 0.5 m with particle centres at (i + 1/2) dx, the top row at
    H - dx/2. The phase fraction sum W V is the midpoint rule of the kernel's integral over the
    filled half-plane, 1/2 at y = H; its error is that of the lattice sum (sum W V within 1 % of 1
    for h = 1.3 dx), which moves the 1/2 crossing by about 1 % of the profile's width (4h): dx/4
    is then a safe bound, and one that the top row's height (H - dx/2) or the top of its support
    (H - dx/2 + 2h) would fail. Still water compresses by rho g H / (rho0 c0^2) ~ 1 % at the bottom,
    the top sinking by H 0.5 % / 2 ~ dx/15 at most, inside the bound. The gauge at the wall (x = 0)
    sees the fluid's mirror images: without them the fraction would fall to ~1/2 in the bulk and
    the gauge would read far below H."""
    _, series = column
    for slot in (5, 6, 7):
        s = series[slot]
        assert s.unit == "m" and s.probe.kind == "gauge"
        assert np.max(np.abs(s.value - H)) < DX / 4, (slot, s.value)


def test_the_output_stores_the_series_with_their_attributes(column):
    import h5py

    out, series = column
    with h5py.File(out, "r") as f:
        g = f["probes"]["03"]
        assert g.attrs["kind"] == "pressure" and g.attrs["unit"] == "Pa"
        assert g.attrs["x"] == 0.0 and g.attrs["y"] == 0.2537 and g.attrs["size"] == 0.06
        np.testing.assert_array_equal(g["time"][()], [0.0, 0.1, 0.2, 0.3])
        np.testing.assert_array_equal(g["value"][()], series[3].value)
        assert sorted(f["probes"]) == [f"{k:02d}" for k in PROBES]
        assert f["probes"]["05"].attrs["phase"] == 1


def test_air_gauge_and_a_dry_sensor():
    """Two phases at rest (`still_water`: water to 0.5 m, air above to the lid at 1 m): the water
    gauge reads 0.5 m and the air gauge its surface, the lid (1 m), each within dx/4 (as above: the
    lid's mirror images complete the air's kernel there); a sensor above a single-phase column,
    more than 2h from any fluid, reads NaN."""
    need_core()
    dx = 0.05  # 10 rows of water, 10 of air: the lattice fills the layers exactly
    case = sph2p.Case.load("still_water").set(
        dx=dx,
        probe_kind={1: "gauge", 2: "gauge", 3: "pressure"},
        probe_x={1: 0.3, 2: 0.3, 3: 0.5},
        probe_y={3: 0.9},
        probe_phase={2: 2},
    )
    sim = sph2p.Simulation(case)
    frame = sim.state()
    got = probes.measure(probes.probes_of(sim.resolved), frame, sim.resolved)
    assert abs(got[0] - 0.5) < dx / 4 and abs(got[1] - 1.0) < dx / 4, got
    # in air the sensor reads the air's hydrostatic pressure, a few Pa: not NaN
    assert np.isfinite(got[2]) and abs(got[2]) < 0.05 * RHO * G * 0.5
    dry = sph2p.Case.load("hydrostatic").set(
        dx=dx, probe_kind={1: "pressure"}, probe_x={1: 0.5}, probe_y={1: 0.9}
    )
    sim = sph2p.Simulation(dry)
    assert np.isnan(probes.measure(probes.probes_of(sim.resolved), sim.state(), sim.resolved)[0])


# --- crash safety, resume, the second entry point ----------------------------------------------

ARGS = ["hydrostatic", "--threads", "1", "-q", "--set", "dx=0.05", "t_end=2", "dt_out=0.02"]
SET = [
    "probe_kind(1)=pressure",
    "probe_x(1)=0.0",
    "probe_y(1)=0.2",
    "probe_size(1)=0.04",
    "probe_kind(2)=gauge",
    "probe_x(2)=0.5",
]


def cli(*args):
    return [sys.executable, "-m", "sph2p", *map(str, args)]


def series_of(path):
    return [(s.time, s.value) for s in sph2p.read_probes(path)]


def test_killed_and_resumed_run_keeps_its_probe_series_bit_for_bit(tmp_path):
    need_core()
    full = tmp_path / "full.h5"
    subprocess.run(cli("run", *ARGS, *SET, "-o", full), check=True, timeout=300)
    cut = tmp_path / "cut.h5"
    proc = subprocess.Popen(cli("run", *ARGS, *SET, "-o", cut))
    stop_after_frames(proc, cut, 4, signal.SIGKILL, wait=120)
    killed = sph2p.read_probes(cut)  # readable: one row per complete frame
    n = len(sph2p.open(cut))
    assert 4 <= n < len(sph2p.open(full)) and all(s.time.size == n for s in killed)
    subprocess.run(cli("run", *ARGS, *SET, "-o", cut, "--resume"), check=True, timeout=300)
    a, b = series_of(full), series_of(cut)
    assert len(a) == len(b) == 2
    for (ta, va), (tb, vb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(va, vb)  # the same frames: identical, not just close


def test_rows_of_a_frame_cut_short_are_ignored_and_rewritten(tmp_path):
    """A kill between a frame's probe rows and its complete mark (forced here: the last frame's
    mark is removed and a stray row added) leaves rows no reader shows; the resume writes them
    again, as the uninterrupted run did."""
    import h5py

    need_core()
    short = [*ARGS[:6], "t_end=0.1", *ARGS[7:]]
    full = tmp_path / "full.h5"
    subprocess.run(cli("run", *short, *SET, "-o", full), check=True, timeout=300)
    cut = tmp_path / "cut.h5"
    shutil.copy(full, cut)
    with h5py.File(cut, "a") as f:
        last = sorted(f["frames"])[-1]
        del f["frames"][last].attrs["complete"]
        for name in f["probes"]:
            v = f["probes"][name]["value"]
            v.resize((v.shape[0] + 1,))
            v[-1] = 1e30
    frames = len(sph2p.open(full))
    assert [s.value.size for s in sph2p.read_probes(cut)] == [frames - 1] * 2
    assert all(np.all(s.value < 1e29) for s in sph2p.read_probes(cut))
    subprocess.run(cli("run", *short, *SET, "-o", cut, "--resume"), check=True, timeout=300)
    for (ta, va), (tb, vb) in zip(series_of(full), series_of(cut), strict=True):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(va, vb)


def solver_exe() -> str:
    exe = shutil.which("sph2p-solver", path=os.path.dirname(sys.executable)) or shutil.which(
        "sph2p-solver"
    )
    if exe is None:
        pytest.skip("sph2p-solver is not installed (bash scripts/setup.sh)")
    return exe


def _solve(nml, raw) -> subprocess.CompletedProcess:
    """sph2p-solver on case file ``nml`` to ``raw``, one thread, quiet."""
    return subprocess.run(
        [solver_exe(), nml, "-o", raw, "--threads", "1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_convert_stores_the_probes_of_a_solver_run(tmp_path):
    """The standalone program reads the probe parameters from the case file (and ignores them);
    `sph2p convert` measures its frames: the same series as the Python driver's run."""
    need_core()
    case = sph2p.Case.load("hydrostatic").set(dx=0.05, t_end=0.1, dt_out=0.05)
    case.set(*SET)
    nml = tmp_path / "column.nml"
    case.write_namelist(nml)
    raw = tmp_path / "column.sphraw"
    r = _solve(nml, raw)
    assert r.returncode == 0, r.stderr
    h5 = tmp_path / "column.h5"
    subprocess.run(cli("convert", raw, h5), check=True, timeout=300, capture_output=True)
    api = tmp_path / "api.h5"
    sph2p.run(case, output=api, progress=False, threads=1)
    conv, ran = sph2p.read_probes(h5), sph2p.read_probes(api)
    assert sph2p.open(h5).stored_probes()  # stored by convert, not measured on reading
    assert [s.probe for s in conv] == [s.probe for s in ran]
    for a, b in zip(conv, ran, strict=True):
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_array_equal(a.value, b.value)  # the same frames, the same code
    assert abs(conv[1].value[-1] - H) < 0.05 / 4  # and it is the column's height


# --- the case checks, the CSV ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("overrides", "param", "words"),
    [
        (["probe_kind(1)=gauge", "probe_x(1)=1.2"], "probe_x", "must lie inside the tank"),
        (
            ["probe_kind(2)=pressure", "probe_x(2)=0.5", "probe_y(2)=-0.1"],
            "probe_y",
            "must lie inside the tank",
        ),
        (["probe_x(3)=0.5"], "probe_x", "probe 3 has no probe_kind"),
        (["probe_kind(1)=gauge", "probe_x(1)=0.5", "probe_y(1)=0.2"], "probe_y", "does not use"),
        (
            ["probe_kind(1)=pressure", "probe_x(1)=0.0", "probe_y(1)=0.02", "probe_size(1)=0.1"],
            "probe_size",
            "leaves the tank",
        ),
        (["probe_kind(1)=wave"], "probe_kind", "expected one of '', 'pressure', 'gauge'"),
        (["probe_kind(1)=gauge", "probe_phase(1)=3"], "probe_phase", "expected one of 1, 2"),
        (["probe_kind(1)=pressure", "probe_size(1)=-0.01"], "probe_size", ">= 0"),
    ],
)
def test_a_bad_probe_is_refused_naming_the_parameter(overrides, param, words):
    with pytest.raises(sph2p.CaseError) as e:
        sph2p.Case.load("hydrostatic").set(*overrides)
    assert e.value.param == param and param in str(e.value) and words in str(e.value), str(e.value)


def test_the_cli_refuses_a_probe_outside_the_tank(tmp_path):
    r = subprocess.run(
        cli("run", "hydrostatic", "--set", "probe_kind(1)=gauge", "probe_x(1)=2", "-o", "x.h5"),
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        check=False,
    )
    assert r.returncode == 2 and not (tmp_path / "x.h5").exists()
    assert r.stderr.strip().splitlines() == [
        "sph2p: error: probe_x(1) = 2.0: probe 1 must lie inside the tank, 0 <= value <= "
        "tank_width = 1.0 m"
    ]


def test_csv_export_refuses_to_overwrite(column, tmp_path):
    out, series = column
    csv = tmp_path / "probes.csv"
    r = subprocess.run(cli("probes", out, "--csv", csv), capture_output=True, text=True, check=True)
    text = csv.read_text()
    lines = text.splitlines()
    assert lines[0] == "time_s,p01_pressure_Pa,p02_pressure_Pa,p03_pressure_Pa,p04_pressure_Pa," + (
        "p05_gauge_m,p06_gauge_m,p07_gauge_m"
    )
    assert len(lines) == 5 and float(lines[2].split(",")[3]) == series[3].value[1]  # exact text
    r = subprocess.run(cli("probes", out, "--csv", csv), capture_output=True, text=True)
    assert r.returncode == 2 and "exists; give --overwrite" in r.stderr
    assert csv.read_text() == text  # untouched
    with pytest.raises(sph2p.errors.OutputExistsError):
        probes.write_csv(list(series.values()), csv)
    probes.write_csv(list(series.values())[:1], csv, overwrite=True)
    assert csv.read_text().splitlines()[0] == "time_s,p01_pressure_Pa"
    # the data file itself is never a CSV target, even with --overwrite
    r = subprocess.run(cli("probes", out, "--csv", out, "--overwrite"), capture_output=True)
    assert r.returncode == 2 and sph2p.read_probes(out)[0].value.size == 4


def test_probes_print_and_plot(column, tmp_path):
    out, _ = column
    r = subprocess.run(cli("probes", out), capture_output=True, text=True, check=True)
    assert "# probe 3, pressure at (0, 0.2537) m, size 0.06 m (Pa)" in r.stdout
    fig = tmp_path / "p.png"
    r = subprocess.run(cli("plot", out, "--probes", "-o", fig), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_solver_refuses_a_bad_probe_as_python_does_and_convert_warns_of_an_old_one(tmp_path):
    """The probes' checks are the core's (sph2p_case's probes_check): sph2p-solver refuses a probe
    outside the tank with Python's words and exit 2 (before, it ran, and its series were NaN). A
    stream written before that check (its header holds the bad probe) still converts: `sph2p
    convert` says what the case check refuses, and the series are NaN."""
    need_core()
    case = sph2p.Case.load("hydrostatic").set(dx=0.05, t_end=0.05, dt_out=0.05)
    text = case.namelist_text().replace("probe_kind = ''", "probe_kind = 'gauge'", 1)
    bad = text.replace("probe_x = 0.0", "probe_x = 3.0", 1)
    assert "probe_kind = 'gauge'" in bad and "probe_x = 3.0" in bad
    nml = tmp_path / "bad.nml"
    nml.write_text(bad)
    with pytest.raises(sph2p.CaseError) as e:
        sph2p.Case.load(nml)
    said = "probe_x(1) = 3.0: probe 1 must lie inside the tank, 0 <= value <= tank_width = 1.0 m"
    assert said in str(e.value) and e.value.param == "probe_x"
    raw = tmp_path / "bad.sphraw"
    r = _solve(nml, raw)
    assert r.returncode == 2 and r.stderr.strip() == f"sph2p-solver: {said}", r.stderr
    assert not raw.exists()
    # a stream of the same case with the gauge at x = 0.5 m, its header then given x = 3.0 m (the
    # same length of text): what an earlier solver wrote
    good = tmp_path / "good.nml"
    good.write_text(text.replace("probe_x = 0.0", "probe_x = 0.5", 1))
    r = _solve(good, raw)
    assert r.returncode == 0, r.stderr
    data = raw.read_bytes()
    assert data.count(b"PROBE_X= 0.5000") == 1
    raw.write_bytes(data.replace(b"PROBE_X= 0.5000", b"PROBE_X= 3.0000", 1))
    h5 = tmp_path / "bad.h5"
    r = subprocess.run(cli("convert", raw, h5), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "sph2p: warning: probe_x(1) = 3.0: probe 1 must lie inside the tank" in r.stderr
    (s,) = sph2p.read_probes(h5)
    assert s.value.size == 2 and np.all(np.isnan(s.value))


def test_a_file_from_before_probes_gets_its_rows_on_resume(tmp_path):
    """A file whose case has no probe parameters (sph2p before probes) resumed with probes: the
    rows of its earlier frames are measured from them with the first new frame, so the series is
    that of a run that had the probes from the start."""
    import json

    import h5py

    need_core()
    short = [*ARGS[:6], "t_end=0.1", *ARGS[7:]]
    full = tmp_path / "full.h5"
    subprocess.run(cli("run", *short, *SET, "-o", full), check=True, timeout=300)
    old = tmp_path / "old.h5"
    half = [*ARGS[:6], "t_end=0.04", *ARGS[7:]]
    subprocess.run(cli("run", *half, "-o", old), check=True, timeout=300)
    with h5py.File(old, "a") as f:
        case = json.loads(f.attrs["case"])
        f.attrs["case"] = json.dumps({k: v for k, v in case.items() if not k.startswith("probe_")})
        assert "probes" not in f
    assert sph2p.read_probes(old) == []
    subprocess.run(cli("run", *short, *SET, "-o", old, "--resume"), check=True, timeout=300)
    assert sph2p.open(old).stored_probes()
    for (ta, va), (tb, vb) in zip(series_of(full), series_of(old), strict=True):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(va, vb)


def lattice_frame(width: float, depth: float, dx: float) -> dict:
    """Water on the lattice (centres (i + 1/2) dx) filling [0, width] x [0, depth], at rest:
    p = rho g (depth - y), volumes dx^2."""
    xs = np.arange(round(width / dx)) * dx + dx / 2
    ys = np.arange(round(depth / dx)) * dx + dx / 2
    x, y = (a.ravel() for a in np.meshgrid(xs, ys))
    n = x.size
    return {
        "x": x,
        "y": y,
        "p": RHO * G * (depth - y),
        "rho": np.full(n, RHO),
        "mass": np.full(n, RHO * dx * dx),
        "phase": np.ones(n, dtype=np.int8),
    }


@pytest.mark.parametrize("kernel", ["wendland", "cubic"])
@pytest.mark.parametrize("periodic", [False, True])
def test_gauges_on_a_lattice_at_walls_and_across_a_periodic_axis(kernel, periodic):
    """No core needed: a lattice column 0.3 m deep in a 1 m tank, gauges at both sides and inside,
    with walls (mirror images) or a periodic x axis (shifted images), for both kernels: each
    within dx/4 of the depth (the midpoint-rule argument of test_gauges_read_the_column_height)."""
    dx, depth = 0.02, 0.3
    case = sph2p.schema.defaults()
    case.update(dx=dx, kernel=kernel, tank_width=1.0, tank_height=1.0)
    if periodic:
        case.update(periodic_x=True, wall_left=False, wall_right=False)
    frame = lattice_frame(1.0, depth, dx)
    for x in (0.0, 0.003, 0.5, 0.995, 1.0):
        got = probes.surface_height(frame, x, case)
        assert abs(got - depth) < dx / 4, (x, got)
    # pressure on the bottom wall: the Shepard mean is that of the fluid the sensor sees, whose
    # weighted centre lies about h/2 above the wall (method.md, section 19): between rho g
    # (depth - h) and rho g depth, and not the half that an unnormalised sum would give
    h = 1.3 * dx
    p = probes.sensor_pressure(frame, 0.5, 0.0, h=h, dx=dx, kernel=kernel, tank=(1.0, 1.0))
    assert RHO * G * (depth - h) < p < RHO * G * depth
