"""Output files: HDF5 layout and round trip, XDMF (read back by meshio), the raw stream of
sph2p-solver, corrupt files, and resume. Only the last tests need the compiled core."""

from __future__ import annotations

import json
import os
import struct

import h5py
import numpy as np
import pytest
import sph2p
from sph2p import BadFileError, CaseError, OutputError
from sph2p.io import FLOAT_FIELDS, H5Writer, raw_frame_size, write_raw, xdmf_path

N = 11
CASE = {"name": "synthetic", "dx": 0.1, "concentration": True, "t_end": 0.2, "dt_out": 0.1}


def make_frame(seed: int, n: int = N) -> dict[str, np.ndarray]:
    """Random float64 fields, including values that do not survive a float32 detour."""
    rng = np.random.default_rng(seed)
    d = {k: rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n) for k in FLOAT_FIELDS}
    d["x"][0] = 1.0 + 2.0**-52  # lost in float32
    d["conc"] = rng.random(n)
    d["phase"] = rng.integers(0, 3, n).astype(np.int32)
    return d


def write_run(path, frames, case=CASE):
    w = H5Writer(path, case, N)
    for t, s, d in frames:
        w.write_frame(t, s, d)
    return w


@pytest.fixture
def frames():
    return [(0.0, 0, make_frame(0)), (0.1, 57, make_frame(1)), (0.2, 120, make_frame(2))]


def test_hdf5_round_trip_is_exact(tmp_path, frames):
    path = tmp_path / "run.h5"
    write_run(path, frames)
    res = sph2p.open(path)
    assert len(res) == 3 and res.format == "hdf5"
    assert res.case == CASE and res.n_particles == N and res.version == sph2p.__version__
    assert res.times.tolist() == [0.0, 0.1, 0.2]
    assert res.steps.tolist() == [0, 57, 120]
    for (t, s, d), fr in zip(frames, res, strict=True):
        assert fr.time == t and fr.step == s
        for k in (*FLOAT_FIELDS, "conc"):
            assert fr[k].dtype == np.float64
            np.testing.assert_array_equal(fr[k], d[k])  # bit-exact: no tolerance on a copy
        assert fr.phase.dtype == np.int8
        np.testing.assert_array_equal(fr.phase, d["phase"])
    assert res.last().index == 2 and res[-1].step == 120
    assert [f.index for f in res[0:2]] == [0, 1]
    with pytest.raises(IndexError):
        res.frame(3)


def test_hdf5_layout(tmp_path, frames):
    path = tmp_path / "run.h5"
    write_run(path, frames, case={**CASE, "concentration": False})
    with h5py.File(path, "r") as f:
        assert json.loads(f.attrs["case"])["name"] == "synthetic"
        assert "sph2p_version" in f.attrs
        assert list(f["frames"]) == ["000000", "000001", "000002"]
        g = f["frames/000001"]
        assert g.attrs["time"] == 0.1 and g.attrs["step"] == 57
        for k in FLOAT_FIELDS:
            assert g[k].dtype == np.float64 and g[k].shape == (N,)
        assert g["phase"].dtype == np.int8
        assert "conc" not in g  # concentration off: no conc dataset
    assert sph2p.open(path).last().conc is None


def test_cut_short_frame_is_ignored(tmp_path, frames):
    path = tmp_path / "run.h5"
    write_run(path, frames[:2])
    with h5py.File(path, "a") as f:  # what a kill in the middle of frame 2 leaves
        g = f.create_group("frames/000002")
        g.attrs["time"] = 0.2
        g.create_dataset("x", data=np.zeros(N))
    res = sph2p.open(path)
    assert len(res) == 2 and res.last().time == 0.1


def test_xdmf_read_by_meshio(tmp_path, frames):
    meshio = pytest.importorskip("meshio")
    path = tmp_path / "run.h5"
    w = H5Writer(path, CASE, N)
    for k, (t, s, d) in enumerate(frames):
        w.write_frame(t, s, d)
        # rewritten after every frame: a reader opening it now sees every frame so far
        with meshio.xdmf.TimeSeriesReader(xdmf_path(path)) as reader:
            assert reader.num_steps == k + 1
    with meshio.xdmf.TimeSeriesReader(xdmf_path(path)) as reader:
        points, cells = reader.read_points_cells()
        np.testing.assert_array_equal(points[:, 0], frames[0][2]["x"])
        np.testing.assert_array_equal(points[:, 1], frames[0][2]["y"])
        np.testing.assert_array_equal(points[:, 2], 0.0)
        assert cells[0].type == "vertex" and len(cells[0].data) == N
        for k in range(reader.num_steps):
            t, point_data, _ = reader.read_data(k)
            t_k, _, d = frames[k]
            assert t == t_k
            for name in ("p", "rho", "u", "v", "mass", "conc"):
                np.testing.assert_array_equal(point_data[name], d[name])
            np.testing.assert_array_equal(point_data["phase"], d["phase"])
            np.testing.assert_array_equal(point_data["velocity"][:, 0], d["u"])


def raw_header_text():
    return "&SPH2P\n NAME='raw',\n DX=  1.0000000000000001E-001,\n CONCENTRATION=T,\n /\n"


def test_raw_reader_and_truncation(tmp_path, frames):
    path = tmp_path / "run.sphraw"
    write_raw(path, raw_header_text(), frames)
    res = sph2p.open(path)
    assert res.format == "sphraw" and len(res) == 3 and res.n_particles == N
    assert res.case["name"] == "raw" and res.case["dx"] == 0.1
    assert res.truncated is None and res.failed is None  # the end record is there
    for (t, s, d), fr in zip(frames, res, strict=True):
        assert (fr.time, fr.step) == (t, s)
        for k in (*FLOAT_FIELDS, "conc"):
            np.testing.assert_array_equal(fr[k], d[k])
        np.testing.assert_array_equal(fr.phase, d["phase"])
    full = path.read_bytes()
    end = 4 + 4 + 8 + 4  # the end record: marker, status, frame count, message length (no message)
    fsize = raw_frame_size(N)
    for cut in (1, end):  # the end record cut: every frame is there, the stream says it is cut
        p = tmp_path / f"end{cut}.sphraw"
        p.write_bytes(full[:-cut])
        r = sph2p.open(p)
        assert len(r) == 3 and r.truncated and "no end record" in r.truncated
    body = full[:-end]
    for cut in (1, 20, fsize // 2, fsize - 1):  # a truncated last frame is ignored
        p = tmp_path / f"cut{cut}.sphraw"
        p.write_bytes(body[:-cut])
        r = sph2p.open(p)
        assert len(r) == 2 and r.truncated
        np.testing.assert_array_equal(r.last().p, frames[1][2]["p"])
    head = tmp_path / "head.sphraw"
    head.write_bytes(body[: len(body) - 3 * fsize])  # header only: zero frames
    assert len(sph2p.open(head)) == 0
    v1 = write_raw(tmp_path / "v1.sphraw", raw_header_text(), frames, version=1)
    r = sph2p.open(v1)  # version 1 (no end record) is still read; it cannot tell a cut
    assert len(r) == 3 and r.truncated is None and r.raw_version == 1


def test_raw_end_record_carries_the_failure(tmp_path, frames):
    msg = "step 9, t = 0.2 s: particle 4 (water): rho out of band"
    path = write_raw(tmp_path / "f.sphraw", raw_header_text(), frames, status=3, message=msg)
    r = sph2p.open(path)
    assert len(r) == 3 and r.truncated is None
    assert "particle 4" in r.failed and r.last().failed == r.failed
    bad = bytearray(path.read_bytes())
    at = len(bad) - len(msg) - 4 - 8  # the end record's frame count (int64)
    bad[at : at + 8] = struct.pack("<q", 7)
    q = tmp_path / "count.sphraw"
    q.write_bytes(bytes(bad))
    with pytest.raises(BadFileError, match="counts 7 frames"):
        sph2p.open(q)


def test_convert_raw_to_hdf5(tmp_path, frames):
    raw = tmp_path / "run.sphraw"
    write_raw(raw, raw_header_text(), frames)
    out = sph2p.convert(raw, tmp_path / "run.h5")
    res = sph2p.open(out)
    assert len(res) == 3 and xdmf_path(out).is_file()
    np.testing.assert_array_equal(res.last().rho, frames[2][2]["rho"])
    np.testing.assert_array_equal(res.last().conc, frames[2][2]["conc"])


def _bad(tmp_path, name, data: bytes):
    p = tmp_path / name
    p.write_bytes(data)
    return p


def test_corrupt_files_raise_output_error(tmp_path, frames):
    good_h5 = tmp_path / "good.h5"
    write_run(good_h5, frames)
    good_raw = tmp_path / "good.sphraw"
    write_raw(good_raw, raw_header_text(), frames)
    h5 = good_h5.read_bytes()
    raw = bytearray(good_raw.read_bytes())
    bad_marker = bytearray(raw)
    hdr = 20 + len(raw_header_text())
    bad_marker[hdr : hdr + 4] = struct.pack("<i", 7)
    bad_version = bytearray(raw)
    bad_version[8:12] = struct.pack("<i", 99)
    cases = [
        _bad(tmp_path, "trunc.h5", h5[: len(h5) // 3]),
        _bad(tmp_path, "noise.h5", os.urandom(4096)),
        _bad(tmp_path, "empty.h5", b""),
        _bad(tmp_path, "head.sphraw", bytes(raw[:14])),
        _bad(tmp_path, "marker.sphraw", bytes(bad_marker)),
        _bad(tmp_path, "version.sphraw", bytes(bad_version)),
        tmp_path / "missing.h5",
    ]
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.create_dataset("x", data=[1.0])
    cases.append(tmp_path / "other.h5")
    for p in cases:
        with pytest.raises(OutputError) as exc:
            sph2p.open(p)
        assert isinstance(exc.value, CaseError)  # bad input: CLI status 2
        assert str(p.name) in str(exc.value) and "\n" not in str(exc.value)


def test_unwritable_output(tmp_path):
    with pytest.raises(BadFileError, match="does not exist"):
        H5Writer(tmp_path / "no" / "such" / "dir.h5", CASE, N)
    with pytest.raises(BadFileError, match="directory"):
        H5Writer(tmp_path, CASE, N)


def test_writer_resume_point(tmp_path, frames):
    path = tmp_path / "run.h5"
    write_run(path, frames[:2])
    with h5py.File(path, "a") as f:
        f.create_group("frames/000002")  # cut short
    w = H5Writer(path, CASE, N, resume=True)
    last = w.resume_point()
    assert (last.time, last.step) == (0.1, 57)
    np.testing.assert_array_equal(last.x, frames[1][2]["x"])
    w.write_frame(*frames[2])
    w.close()
    res = sph2p.open(path)
    assert res.steps.tolist() == [0, 57, 120]
    with pytest.raises(CaseError, match="dx"):
        H5Writer(path, {**CASE, "dx": 0.05}, N, resume=True)
    with pytest.raises(CaseError, match="particles"):
        H5Writer(path, CASE, N + 1, resume=True)


# ----------------------------------------------------------------------------- with the core

TINY = "hydrostatic"


def _tiny_case(**kw):
    pytest.importorskip("sph2p._core")
    if TINY not in sph2p.list_cases():
        pytest.skip(f"bundled case {TINY} not found")
    # dx = 0.05: a few hundred particles, so each run takes a fraction of a second
    return sph2p.Case.load(TINY).set(dx=0.05, t_end=0.06, dt_out=0.02, **kw)


def test_run_writes_frames_at_output_times(tmp_path):
    case = _tiny_case()
    stats = sph2p.run(case, output=tmp_path / "a.h5", progress=False, threads=1)
    res = sph2p.open(tmp_path / "a.h5")
    # output times are k*dt_out and t_end exactly: the core stops on t_stop with a shortened step
    np.testing.assert_array_equal(res.times, [0.0, 0.02, 0.04, 0.06])
    assert res.steps[-1] == stats.step == stats.n_steps > 0
    assert stats.n_particles == res.n_particles
    assert res.case["c0_water"] > 0  # the resolved case is stored, automatic values filled
    fr = res.last()
    assert fr.x.dtype == np.float64 and fr.phase.dtype == np.int8


def test_resume_equals_uninterrupted(tmp_path):
    full = tmp_path / "full.h5"
    sph2p.run(_tiny_case(), output=full, progress=False, threads=1)
    part = tmp_path / "part.h5"
    sph2p.run(_tiny_case().set(t_end=0.04), output=part, progress=False, threads=1)
    with h5py.File(part, "a") as f:  # a kill during the next frame leaves a cut-short group
        f.create_group("frames/000003").attrs["time"] = 0.06
    stats = sph2p.run(_tiny_case(), output=part, progress=False, resume=True, threads=1)
    assert stats.resumed and stats.t_start == 0.04
    a, b = sph2p.open(full), sph2p.open(part)
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.steps, b.steps)
    for k in (*FLOAT_FIELDS, "phase"):
        # bit-exact: the core is deterministic given arrays, t and step, and both runs cut their
        # core calls at the same steps
        np.testing.assert_array_equal(a.last()[k], b.last()[k], err_msg=k)
    again = sph2p.run(_tiny_case(), output=part, progress=False, resume=True, threads=1)
    assert again.n_steps == 0  # already finished: nothing to do


def test_nan_injected_is_caught_and_last_good_frame_kept(tmp_path):
    case = _tiny_case()
    out = tmp_path / "nan.h5"
    with sph2p.Simulation(case) as sim:
        sim.advance(0.01)
        k = int(np.flatnonzero(sim.phase == 1)[3])
        sim.rho[k] = np.nan
        with pytest.raises(sph2p.SolverError) as exc:
            sim.run(out, progress=False, threads=1)
    err = exc.value
    assert err.step is not None and err.time is not None
    assert str(err).count("\n") == 0
    res = sph2p.open(out)
    assert len(res) >= 1 and res.failed
    assert res.last().failed == res.failed


def test_the_xdmf_costs_the_same_for_every_frame(tmp_path):
    """Output cost linear in the frame count: the .xmf is written whole once per run and then grows
    by one grid per frame (it was rewritten whole after every frame, so 1,600 frames cost 57 times
    what 50 did per frame). Counted in bytes, not timed: after frame 1 every frame adds the same
    number of bytes (but for its time's digits), whatever the count before it; and the file is a
    valid XDMF of every frame."""
    path = tmp_path / "many.h5"
    w = H5Writer(path, CASE, N)
    rng = np.random.default_rng(3)
    d = {k: rng.random(N) for k in FLOAT_FIELDS}
    d["phase"] = np.ones(N, np.int8)
    d["conc"] = rng.random(N)
    added = []
    for k in range(400):
        before = w._xmf.bytes_written
        w.write_frame(0.001 * k, k, d)
        added.append(w._xmf.bytes_written - before)
    w.close()
    assert w._xmf.rewrites == 1
    # one grid per frame, of the same size but for the digits of its time (up to 17) and name
    assert max(added[1:]) - min(added[1:]) <= 32, sorted(set(added))
    assert xdmf_path(path).stat().st_size < 2 * 400 * added[-1]
    from xml.etree import ElementTree

    grids = ElementTree.parse(xdmf_path(path)).getroot().iter("Grid")
    assert sum(1 for g in grids if g.get("GridType") != "Collection") == 400
