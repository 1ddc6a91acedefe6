"""The ``sph2p`` command line, run as ``python -m sph2p`` in a subprocess (exit statuses, one-line
errors, no tracebacks). Runs of the solver itself skip without the compiled core."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import sph2p
from sph2p.io import FLOAT_FIELDS, H5Writer, write_raw

TINY = "hydrostatic"


def cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sph2p", *args],
        check=False,
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )


def assert_clean_error(r: subprocess.CompletedProcess, status: int, needle: str) -> None:
    assert r.returncode == status, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr  # one line
    assert needle in lines[0]


def need_case():
    if TINY not in sph2p.list_cases():
        pytest.skip(f"bundled case {TINY} not found")


@pytest.fixture
def h5file(tmp_path):
    n = 6
    rng = np.random.default_rng(1)
    w = H5Writer(
        tmp_path / "syn.h5", {"name": "syn", "dx": 0.1, "tank_width": 1.0, "tank_height": 1.0}, n
    )
    for k in range(2):
        d = {f: rng.random(n) for f in FLOAT_FIELDS}
        d["phase"] = np.array([0, 0, 1, 1, 2, 2])
        w.write_frame(0.1 * k, 10 * k, d)
    return tmp_path / "syn.h5"


def test_list():
    r = cli("list")
    assert r.returncode == 0, r.stderr
    for name in sph2p.list_cases():
        assert name in r.stdout
    r = cli("list", "--json")
    assert json.loads(r.stdout) == sph2p.list_cases()


def test_params():
    need_case()
    r = cli("params", TINY, "--set", "dx=0.05")
    assert r.returncode == 0, r.stderr
    for name in ("dx", "t_end", "cfl", "h_over_dx", "block_shape(1)"):
        assert name in r.stdout
    assert "0.05*" in r.stdout  # the override is shown and marked
    r = cli("params", TINY, "--json")
    assert json.loads(r.stdout)["name"] == TINY


def test_params_case_file(tmp_path):
    p = tmp_path / "c.nml"
    p.write_text(
        "&sph2p name='fromfile', block_shape(1)='rect', block_x1(1)=0.5, block_y1(1)=0.5 /\n"
    )
    r = cli("params", str(p))
    assert r.returncode == 0, r.stderr
    assert "fromfile" in r.stdout


@pytest.mark.parametrize(
    ("setting", "needle"),
    [
        ("dxx=0.1", "did you mean 'dx'"),
        ("dx=-1", "dx"),
        ("t_end=0", "t_end"),
        ("cfl=abc", "cfl"),
        ("kernel=gauss", "kernel"),
        ("block_x1(1)=9", "block_x1"),
        ("nonsense", "NAME=VALUE"),
    ],
)
def test_bad_set_exit_2(setting, needle):
    need_case()
    assert_clean_error(cli("params", TINY, "--set", setting), 2, needle)
    # run refuses before doing anything (no core needed to reject a bad case)
    assert_clean_error(cli("run", TINY, "--set", setting, "--no-output"), 2, needle)


def test_unknown_case_exit_2():
    assert_clean_error(cli("params", "no_such_case"), 2, "no_such_case")


def test_bad_case_file_exit_2(tmp_path):
    p = tmp_path / "bad.nml"
    p.write_text("&sph2p dx = 'x' /\n")
    assert_clean_error(cli("run", str(p)), 2, "dx")


def test_argparse_errors_exit_2():
    r = cli("run")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = cli("frobnicate")
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_info_and_plot(h5file, tmp_path):
    r = cli("info", str(h5file))
    assert r.returncode == 0, r.stderr
    assert "frames" in r.stdout and "syn" in r.stdout
    info = json.loads(cli("info", str(h5file), "--json").stdout)
    assert info["frames"] == 2 and info["n_particles"] == 6
    png = tmp_path / "fig.png"
    r = cli("plot", str(h5file), "--frame", "0", "--field", "p", "-o", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = tmp_path / "run.gif"
    r = cli("plot", str(h5file), "--field", "phase", "-o", str(gif))
    assert r.returncode == 0, r.stderr
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")  # an animation of the frames
    assert_clean_error(cli("plot", str(h5file), "--frame", "5", "-o", str(png)), 2, "--frame")
    assert_clean_error(cli("plot", str(h5file), "--field", "temp", "-o", str(png)), 2, "temp")


def test_corrupt_output_exit_2(tmp_path, h5file):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(h5file.read_bytes()[:500])
    assert_clean_error(cli("info", str(bad)), 2, "bad.h5")
    assert_clean_error(cli("info", str(tmp_path / "missing.h5")), 2, "missing.h5")


def test_convert(tmp_path):
    n = 4
    fr = {f: np.arange(n, dtype=float) for f in (*FLOAT_FIELDS, "conc")}
    fr["phase"] = np.array([0, 1, 1, 2])
    raw = write_raw(tmp_path / "r.sphraw", "&sph2p name='r' /\n", [(0.0, 0, fr), (0.5, 9, fr)])
    out = tmp_path / "r.h5"
    r = cli("convert", str(raw), str(out))
    assert r.returncode == 0, r.stderr
    assert len(sph2p.open(out)) == 2


# ----------------------------------------------------------------------------- with the core

# a few hundred particles, < 1 s; one thread: OpenMP threads only contend on a tiny case
SMALL = ["--set", "dx=0.05", "t_end=0.04", "dt_out=0.02", "--threads", "1"]


def test_run_json(tmp_path):
    pytest.importorskip("sph2p._core")
    need_case()
    out = tmp_path / "run.h5"
    r = cli("run", TINY, "-o", str(out), *SMALL, "--json")
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout)
    for key in ("n_particles", "n_steps", "wall_s", "particle_steps_per_s", "t_end", "output"):
        assert key in stats
    assert stats["t_end"] == 0.04 and stats["output"] == str(out)
    assert stats["n_steps"] > 0 and stats["particle_steps_per_s"] > 0
    assert stats["threads"] == 1 and stats["threads_mean"] == 1.0  # one thread asked: no governor
    assert out.with_suffix(".xmf").is_file()
    fixed = [*SMALL[:-1], "2", "--fixed-threads"]  # two threads on every call, as asked
    r = cli("run", TINY, "--no-output", *fixed, "--json")
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout)
    assert stats["threads_mean"] == 2.0 and stats["thread_switches"] == 0
    r = cli("run", TINY, "-o", str(out), *SMALL, "--quiet", "--profile", "--overwrite")
    assert r.returncode == 0 and "forces" in r.stdout
    r = cli("run", TINY, "-o", str(out), *SMALL, "--quiet", "--resume", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["n_steps"] == 0  # already complete


def test_run_unwritable_output_exit_2(tmp_path):
    pytest.importorskip("sph2p._core")
    need_case()
    r = cli("run", TINY, "-o", str(tmp_path / "no" / "dir" / "x.h5"), *SMALL, "--quiet")
    assert_clean_error(r, 2, "does not exist")


def test_plot_of_a_frame_with_a_nan_position_draws_the_rest(tmp_path):
    """A damaged or crafted output with a NaN coordinate: plot draws the other particles and
    says how many it left out (matplotlib refused NaN axis limits: an internal error, exit 1)."""
    n = 10
    path = tmp_path / "nan.h5"
    w = H5Writer(path, {"name": "nan"}, n)
    d = {k: np.random.default_rng(0).random(n) for k in FLOAT_FIELDS}
    d["x"][3] = np.nan
    d["phase"] = np.ones(n, np.int8)
    w.write_frame(0.0, 0, d)
    w.close()
    for field in ("p", "phase"):
        r = cli("plot", str(path), "--field", field, "-o", str(tmp_path / f"{field}.png"))
        assert r.returncode == 0, r.stderr
        assert (tmp_path / f"{field}.png").stat().st_size > 0
    from sph2p.plots import snapshot

    fig = snapshot(sph2p.open(path).frame(0), "p")
    assert "1 particles with a non-finite position left out" in fig.axes[0].get_title()


@pytest.mark.parametrize(
    "key, value", [("dx", "abc"), ("tank_width", "wide"), ("tank_height", None), ("dx", 1e400)]
)
def test_plot_of_a_file_with_a_damaged_case_value_draws_the_particles(key, value, tmp_path):
    """A file whose case record holds a string, null or inf where a length
    belongs was an internal error (exit 1: "could not convert string to float"); the picture
    now takes its extent and marker size from the particles. The axes must hold every particle
    (the fallback extent is the particles' bounding box and two spacings)."""
    n = 10
    path = tmp_path / "bad.h5"
    case = {"name": "bad", "dx": 0.1, "tank_width": 1.0, "tank_height": 1.0, key: value}
    w = H5Writer(path, case, n)
    rng = np.random.default_rng(1)
    d = {k: rng.random(n) for k in FLOAT_FIELDS}
    d["x"] = 3.0 + d["x"]  # beyond the record's tank: the extent must come from the particles
    d["phase"] = np.ones(n, np.int8)
    w.write_frame(0.0, 0, d)
    w.close()
    r = cli("plot", str(path), "-o", str(tmp_path / "bad.png"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "bad.png").stat().st_size > 0
    from sph2p.plots import snapshot

    ax = snapshot(sph2p.open(path).frame(0), "p").axes[0]
    (xlo, xhi), (ylo, yhi) = ax.get_xlim(), ax.get_ylim()
    assert (
        xlo <= d["x"].min() and xhi >= d["x"].max() and ylo <= d["y"].min() and yhi >= d["y"].max()
    )


def test_the_profile_parts_add_up_to_no_more_than_the_run(tmp_path):
    """`--profile`'s parts are disjoint stretches of the run's wall time, so they add up to at most
    `wall_s` (the rest is 'other'). The dam break's surge rebuilds its lists every few steps (about
    230 builds in 0.1 s): the rebuilds were counted twice, once inside the displacement check that
    calls them, and the parts came to 1.19 times the run (9.39 s against 7.91 s to t = 0.3 s)."""
    pytest.importorskip("sph2p._core")
    need_case()
    r = cli(
        "run",
        "dam_break",
        "--set",
        "t_end=0.1",
        "--no-output",
        "--threads",
        "1",
        "--json",
        "--profile",
        "--quiet",
    )
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout[r.stdout.index("{") :])
    parts = {k: v for k, v in stats["profile"].items() if k != "other"}
    assert stats["info"]["list_builds"] > 100
    # 1 ms: the rounding of the timers, summed over the parts
    assert sum(parts.values()) <= stats["wall_s"] + 1e-3, (parts, stats["wall_s"])


@pytest.mark.parametrize("target", [".", "./", "/", "", "sub/"])
def test_an_output_that_is_a_folder_or_empty_is_one_line_and_exit_2(tmp_path, target):
    """`-o .`, `./`, `/`, `''` and `sub/` were internal errors ("PosixPath('.') has an empty
    name"), and `-o sub/` wrote a file named `sub`: for `run`, `convert` and sph2p-solver each is
    exit 2 with one line saying what to give instead, and nothing is written."""
    import shutil

    pytest.importorskip("sph2p._core")
    need_case()
    (tmp_path / "sub").mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    needle = "output file name is empty" if target == "" else "is a directory, not an output file"
    r = cli("run", TINY, *SMALL, "--quiet", "-o", target, cwd=tmp_path)
    assert_clean_error(r, 2, needle)
    r = cli("convert", "in.sphraw", target, cwd=tmp_path)
    assert_clean_error(r, 2, needle if target else "empty")
    exe = shutil.which("sph2p-solver")
    if exe is not None:
        from sph2p.case import case_path

        nml = case_path(TINY)
        s = subprocess.run(
            [exe, str(nml), "-o", target, "--quiet"],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            check=False,
        )
        assert s.returncode == 2 and len(s.stderr.strip().splitlines()) == 1, s.stderr
        assert ("empty" if target == "" else "is a directory") in s.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
