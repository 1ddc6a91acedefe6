"""One parameter table (python/sph2p/schema.py) and what is generated from it (tools/gen_params.py):
the generated files are current, and the core's generated checks refuse exactly what Python refuses,
with the same message (parameter, value, what is allowed)."""

from __future__ import annotations

import pytest
from sph2p import CaseError, schema
from test_docs import stale_files

# a valid case to which one bad value is added
BASE = (
    "&sph2p dx=0.05, tank_width=0.4, tank_height=0.3, block_shape(1)='rect', block_x1(1)=0.2,"
    " block_y1(1)=0.2\n"
)


def test_generated_files_are_current():
    stale = stale_files()
    assert not stale, f"{stale} out of date: run python tools/gen_params.py"


def test_option_constants_are_unique_and_follow_the_choices():
    seen = {}
    for p in schema.PARAMS:
        if not p.is_option:
            continue
        for const, code, choice in p.constants():
            assert const not in seen, (const, p.name, seen.get(const))
            seen[const] = p.name
            assert p.code(choice) == code == p.choices.index(choice) + 1


def _bad_values():
    """(parameter, bad value written as Fortran text, bad value as Python): each outside the
    range."""
    out = []
    for p in schema.PARAMS:
        if p.length or p.name == "name":
            continue
        if p.kind == "real" and (p.lo is not None or p.hi is not None):
            v = (p.lo - 0.5) if p.lo is not None else (p.hi + 0.5)
            if v in p.also:
                v -= 0.25
            out.append((p.name, repr(v), v))
        elif p.kind == "int" and p.choices:
            out.append((p.name, "7", 7))
        elif p.kind == "int" and p.lo is not None:
            out.append((p.name, str(int(p.lo) - 1), int(p.lo) - 1))
        elif p.is_option:
            out.append((p.name, "'no_such_option'", "no_such_option"))
    return out


BAD = _bad_values()


def test_every_checked_parameter_has_a_bad_value():
    names = {b[0] for b in BAD}
    for p in schema.PARAMS:
        checked = p.choices or p.lo is not None or p.hi is not None
        if checked and not p.length:
            assert p.name in names, p.name


def _solver_error(tmp_path, extra: str) -> tuple[int, str]:
    """Exit status and message of the standalone solver on BASE + extra (its namelist reader)."""
    import shutil
    import subprocess

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    path = tmp_path / "case.nml"
    path.write_text(BASE + ", t_end = 1e-3, dt_out = 1e-3" + extra + " /\n")
    r = subprocess.run(
        [exe, str(path), "-o", str(tmp_path / "o.sphraw"), "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    first = (r.stderr.strip().splitlines() or [""])[0]  # gfortran's 'ERROR STOP' lines follow
    return r.returncode, first.removeprefix("sph2p-solver: ")


def _base_params() -> dict:
    params = schema.defaults()
    params.update(dx=0.05, tank_width=0.4, tank_height=0.3)
    params["block_shape"][0], params["block_x1"][0], params["block_y1"][0] = "rect", 0.2, 0.2
    return params


def _resolve_error(api, params) -> tuple[int, str]:
    """ierr and message of the API's resolve on the case ``params`` (passed as rv, iv)."""
    rv, iv = schema.to_arrays(params)
    _nf, _nw, ierr, errmsg = api.resolve(rv, iv)
    return int(ierr), bytes(errmsg).decode().strip()


@pytest.mark.parametrize(("name", "text", "value"), BAD, ids=[b[0] for b in BAD])
def test_core_refuses_what_python_refuses_with_the_same_message(api, tmp_path, name, text, value):
    with pytest.raises(CaseError) as exc:
        schema.coerce(schema.BY_NAME[name], value)
    # the namelist reader (standalone solver) and the array path (API) give the message Python gives
    status, msg = _solver_error(tmp_path, f", {name} = {text}")
    assert status == 2 and msg == str(exc.value), (name, msg, str(exc.value))
    p = schema.BY_NAME[name]
    if not p.is_option:  # an unknown option name cannot be put into iv; its code can
        params = _base_params()
        params[name] = value
        rv, iv = schema.to_arrays(params)
        _nf, _nw, ierr, errmsg = api.resolve(rv, iv)
        assert ierr == 1 and bytes(errmsg).decode().strip() == str(exc.value)
    else:
        rv, iv = schema.to_arrays(_base_params())
        iv[schema.IV[name] - 1] = len(p.choices) + 1
        _nf, _nw, ierr, errmsg = api.resolve(rv, iv)
        assert (
            ierr == 1
            and f"{name} = {len(p.choices) + 1}: expected an option code" in bytes(errmsg).decode()
        )


def test_core_refuses_bad_array_elements(tmp_path):
    status, msg = _solver_error(tmp_path, ", block_shape(3) = 'square'")
    assert status == 2 and msg == "block_shape(3) = 'square': expected one of '', 'rect', 'circle'"
    status, msg = _solver_error(tmp_path, ", block_phase(2) = 3")
    assert status == 2 and msg == "block_phase(2) = 3: expected one of 1, 2"


def test_automatic_values_are_accepted_and_resolved(api):
    # alpha = -1 means automatic, a value the range alone (>= 0) would refuse
    params = _base_params()
    assert params["alpha"] == -1.0 and params["c0_air_factor"] == 0.0
    schema.coerce(schema.BY_NAME["alpha"], -1.0)
    from sph2p.case import resolve

    paper = resolve(params)[0]
    assert (paper["alpha"], paper["alpha_air"], paper["c0_air_factor"]) == (0.05, 0.3, 5.0)
    assert paper["c0_air"] == 5.0 * paper["c0_water"] > 0 and paper["h_ref"] > 0
    params["laminar"] = True
    assert (resolve(params)[0]["alpha"], resolve(params)[0]["alpha_air"]) == (0.0, 0.0)
    params.update(laminar=False, scheme="riemann")
    riemann = resolve(params)[0]
    assert (riemann["alpha"], riemann["c0_air_factor"]) == (0.0, 1.0)
    assert riemann["c0_air"] == riemann["c0_water"]
    params.update(alpha=0.2, c0_air_factor=3.0)  # given values stay
    given_ = resolve(params)[0]
    assert (given_["alpha"], given_["c0_air_factor"]) == (0.2, 3.0)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_periodic_sides_need_their_walls_off(api, axis):
    sides = ("wall_left", "wall_right") if axis == "x" else ("wall_bottom", "wall_top")
    params = _base_params()
    params[f"periodic_{axis}"] = True
    ierr, msg = _resolve_error(api, params)
    assert ierr == 1 and f"periodic_{axis}" in msg and sides[0] in msg
    with pytest.raises(CaseError, match=f"periodic_{axis}"):
        schema.validate(params)
    params[sides[0]] = params[sides[1]] = False
    assert _resolve_error(api, params)[0] == 0
    schema.validate(params)


def test_info_and_profile_layout_agree_with_the_core(api):
    _nr, _ni, ninfo, nprof = api.layout()
    assert (ninfo, nprof) == (len(schema.INFO), len(schema.PROFILE))


def test_option_codes_mean_the_same_names_in_the_core(tmp_path):
    """Every option set to a non-default choice, one at a time (several together break the rules
    across parameters): the solver's resolved namelist (codes turned back into names by the
    generated Fortran name lists) names the same choices as Python."""
    import shutil
    import subprocess

    from sph2p.io import _params_from_namelist

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    opts = {
        p.name: (p.choices[-1] if p.choices[-1] != p.default else p.choices[0])
        for p in schema.PARAMS
        if p.is_option and not p.length
    }
    base = BASE + ", t_end = 1e-3, dt_out = 1e-3, block_shape(2) = 'circle', block_r(2) = 0.05"
    base += ", block_x0(2) = 0.3, block_y0(2) = 0.1, laminar = .true."  # (the wall conditions')
    for k, v in opts.items():
        (tmp_path / f"{k}.nml").write_text(base + f", {k} = '{v}' /\n")
        out = tmp_path / f"{k}.sphraw"
        r = subprocess.run(
            [exe, str(tmp_path / f"{k}.nml"), "-o", str(out), "--quiet"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert r.returncode == 0, (k, v, r.stderr[:300])
        back = _params_from_namelist((tmp_path / f"{k}.sphraw.nml").read_text())
        assert back[k] == v, (k, back[k], v, r.stderr[:200])
        assert back["block_shape"][:3] == ["rect", "circle", ""]


def test_solver_error_fields_come_from_the_core_integers():
    """c0 = 1 m/s: the hydrostatic start compresses the dam-break column beyond rho/rho0 = 1.5 in
    the first step (Tait, gamma 7); the error's fields are the core's info integers."""
    import sph2p
    from sph2p import SolverError

    case = sph2p.Case.load("dam_break").set(dx=0.146 / 10, c0_water=1.0)
    sim = sph2p.Simulation(case)
    with pytest.raises(SolverError) as exc:
        sim.advance(0.01, max_steps=10, threads=1)
    e, info = exc.value, sim.last_info
    assert (e.step, e.quantity) == (1, "density") and info["fail_kind"] == 2
    assert e.particle == int(info["fail_particle"]) >= 1
    assert e.phase == "water" and sim.phase[e.particle - 1] == 1  # caller's 1-based index
    assert sim.step == 0 and e.time == 0.0  # the arrays hold the state before the failing step


# options that exclude others: the option, and a setting it conflicts with
CONFLICTS = [
    # the air's transport velocity excludes the two-phase one, XSPH and repulsive walls
    ({"air_transport": 0.2}, {"transport_velocity": True}),
    ({"air_transport": 0.2}, {"xsph": 0.5}),
    ({"air_transport": 0.2}, {"wall_model": "repulsive"}),
    # an ambient pressure needs a closed tank (it would push a free surface out) and ghost walls
    # (which carry it to the walls)
    ({"ambient_pressure": 25.0, "scheme": "riemann"}, {"wall_top": False}),
    ({"ambient_pressure": 25.0, "scheme": "riemann"}, {"wall_left": False}),
    ({"ambient_pressure": 25.0, "scheme": "riemann"}, {"wall_model": "repulsive"}),
    # an option without effect in the case: refused, naming what it needs
    ({"ambient_pressure": 25.0}, {"scheme": "paper"}),
    ({"density_diffusion": "delta"}, {"scheme": "riemann"}),
    ({"wall_slip_top": "free_slip"}, {"laminar": False}),
    ({"wall_velocity_bottom": 0.1, "laminar": True}, {"wall_slip_bottom": "free_slip"}),
]


@pytest.mark.parametrize(("option", "other"), CONFLICTS, ids=lambda d: ",".join(d))
def test_cross_checks_agree_in_python_and_the_core(api, option, other):
    # the core (API path) refuses each conflict with Python's message
    params = _base_params()
    params.update(**option, **other)
    with pytest.raises(CaseError) as exc:
        schema.validate(params)
    ierr, msg = _resolve_error(api, params)
    assert ierr == 1 and msg == str(exc.value), (msg, str(exc.value))


@pytest.mark.parametrize(
    "option",
    [
        {"air_transport": 0.2},
        {"ambient_pressure": 25.0, "scheme": "riemann"},
        # a periodic axis closes its two sides
        {
            "ambient_pressure": 25.0,
            "scheme": "riemann",
            "wall_left": False,
            "wall_right": False,
            "periodic_x": True,
        },
    ],
    ids=lambda d: ",".join(d),
)
def test_the_options_are_accepted_without_the_conflicts(api, option):
    params = _base_params()
    params.update(**option)
    assert _resolve_error(api, params) == (0, ""), _resolve_error(api, params)
    schema.validate(params)


def _rule_names(rule: schema.Rule) -> list[str]:
    """The parameters a rule reads (its own first)."""
    import ast

    names = [rule.param]
    for text in (rule.when, rule.need):
        for node in ast.walk(schema.rule_tree(text)):
            if isinstance(node, ast.Name) and node.id != "set" and node.id not in names:
                names.append(node.id)
    return names


def _candidates(p: schema.Param) -> list:
    if p.kind == "bool":
        return [False, True]
    if p.choices:
        return list(p.choices)
    return sorted({float(p.default), 0.0, 0.2})


def test_every_rule_gives_the_same_verdict_in_python_and_the_core(api):
    """For every rule of schema.RULES a case that breaks it (found by a seeded random search over
    the parameters it reads): Python refuses it, and the core (generated rules_check) with the
    very same message, so the two entry points cannot drift apart."""
    import random

    rng = random.Random(24)
    named = set()
    for rule, when, need in schema._RULE_TREES:
        names = _rule_names(rule)
        for _ in range(2000):
            params = _base_params()
            for n in names:
                params[n] = rng.choice(_candidates(schema.BY_NAME[n]))
            if schema._rule_eval(when, params) and not schema._rule_eval(need, params):
                break
        else:
            pytest.fail(f"no case found that breaks {rule}")
        with pytest.raises(CaseError) as exc:
            schema.validate(params)
        assert _resolve_error(api, params) == (1, str(exc.value)), rule
        named.add(str(exc.value).split(" = ")[0])
    # the search reaches each rule's own message for most (an earlier rule may be broken too)
    assert len(named) >= len({r.param for r in schema.RULES}) - 3, named


@pytest.mark.parametrize(
    "text",
    [
        BASE.rstrip("\n") + ", t_end = 1e-3 /\n&sph2p dx = 0.1 /\n",  # a second group
        BASE.rstrip("\n") + ", t_end = 1e-3, name = '" + "a" * 100 + "' /\n",  # a name too long
        BASE.rstrip("\n") + ", t_end = 1e-3, periodic_x = \n/\n",  # a null value
        BASE.rstrip("\n") + ", t_end = 1e-3, periodic_x = , wall_top = .true. /\n",
    ],
    ids=["two_groups", "long_name", "null_at_end", "null_before_another"],
)
def test_both_readers_refuse_what_gfortran_lets_pass(tmp_path, text):
    """Case files gfortran's namelist read accepts (it reads the first group, cuts a long string,
    keeps the default for a null value): Python refuses each, and so does the solver, with exit
    status 2 and one line."""
    import shutil
    import subprocess

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    path = tmp_path / "c.nml"
    path.write_text(text)
    with pytest.raises(CaseError):
        sph2p_case_load(path)
    r = subprocess.run(
        [exe, str(path), "-o", str(tmp_path / "o.sphraw"), "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def sph2p_case_load(path):
    from sph2p import Case

    return Case.load(path)


# tokens a user (or a slip of the keyboard) puts into a case file; what each mutation inserts
_FUZZ_TOKENS = (
    "=",
    ",",
    "/",
    "&sph2p",
    "'",
    '"',
    ".true.",
    ".false.",
    "T",
    "F",
    "1e400",
    "-0",
    "nan",
    "inf",
    "abc",
    "1.0d0",
    "2*0.1",
    "dx",
    "dx(2)",
    "block_x0(99)",
    "block_x0(0)",
    "foo = 1",
    "!",
    "3",
    "0.1,0.2",
    "'rect'",
    "''",
    "'.flse.'",
    ".tru",
    "true",
    "hydrostatic",
    "'0.1'",
    "1,",
    "1 2",
    "+1",
    "1.",
    ".5",
    "1e-3",
    "1d5",
    "3*",
    "2*'rect'",
    "(1)",
    "&end",
    "&foo",
    "'a''b'",
    "T,F",
)


def _mutants(text: str, seed: int, n: int):
    """``n`` case texts, each ``text`` with 1-3 random edits (a token inserted on a line of its
    own or after a line, a value replaced, a line doubled, a character dropped)."""
    import random

    rng = random.Random(seed)
    lines = text.splitlines()
    for _ in range(n):
        out = list(lines)
        for _ in range(rng.randint(1, 3)):
            k = rng.randrange(len(out))
            op = rng.randrange(5)
            if op == 0:
                out.insert(k, rng.choice(_FUZZ_TOKENS) + " " + rng.choice(_FUZZ_TOKENS))
            elif op == 1 and "=" in out[k]:
                out[k] = out[k].split("=")[0] + "= " + rng.choice(_FUZZ_TOKENS)
            elif op == 2:
                out[k] += " " + rng.choice(_FUZZ_TOKENS)
            elif op == 3:
                out.insert(k, out[k])
            elif out[k]:
                i = rng.randrange(len(out[k]))
                out[k] = out[k][:i] + out[k][i + 1 :]
        yield "\n".join(out) + "\n"


@pytest.mark.parametrize("name", ["hydrostatic", "dam_break_gate", "sloshing_roll"])
def test_a_fuzzed_corpus_gets_one_verdict_from_both_readers(tmp_path, name):
    """`sph2p run` (Python's reader and, through the API, the core's) and
    sph2p-solver (the core's) accept and refuse the same case files. 150 seeded mutants of a
    bundled case each (blocks, solids, probes and a rolling tank among them); a refusal is exit
    2 with one line, or 4 where the solver finds the lattice too large for memory (Python says
    so as a case error). Before the core's lexical check and the solver's GNU runtime mode, 12
    of 200 mutants of the tank alone were read differently (a second value after an indexed
    element, an unquoted string, a quoted logical, text around the group)."""
    import shutil
    import subprocess

    from sph2p.case import case_path

    exe = shutil.which("sph2p-solver")
    if exe is None:
        pytest.skip("sph2p-solver not on PATH")
    base = case_path(name).read_text()
    differ = []
    for k, text in enumerate(_mutants(base, seed=25, n=150)):
        path = tmp_path / f"m{k}.nml"
        path.write_text(text)
        try:
            sph2p_case_load(path)
            python = "accepts"
        except CaseError:
            python = "refuses"
        r = subprocess.run(
            [exe, str(path), "--check", "--quiet"], capture_output=True, text=True, check=False
        )
        assert r.returncode in (0, 2, 4), (r.returncode, r.stderr)
        assert r.returncode == 0 or len(r.stderr.strip().splitlines()) == 1, r.stderr
        solver = "accepts" if r.returncode == 0 else "refuses"
        if python != solver:
            differ.append(f"{path.name}: Python {python}, the solver {solver}: {r.stderr.strip()}")
    assert differ == [], "\n".join(differ)
