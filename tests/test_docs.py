"""The docs say what exists: the parameter tables of docs/parameters.md and docs/internals.md are
generated from the schema (tools/gen_params.py) and must not drift from it; every relative link
and every repository file name written in README.md and docs/*.md exists; the README is short,
with its results on the first screen; CI runs the README's test command as written there."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def stale_files() -> list[str]:
    """The generated files tools/gen_params.py would rewrite (run apart: it reads the source
    tree)."""
    r = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "gen_params.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode in (0, 1), r.stderr
    return [line.split()[1] for line in r.stdout.splitlines() if line.startswith("stale: ")]


def test_parameter_tables_are_current():
    stale = [f for f in stale_files() if f in ("docs/parameters.md", "docs/internals.md")]
    assert not stale, f"{stale} out of date: run python tools/gen_params.py"


def test_every_parameter_is_documented():
    from sph2p import schema

    for doc in ("docs/parameters.md", "docs/internals.md"):
        text = (ROOT / doc).read_text(encoding="utf-8")
        for p in schema.PARAMS:
            assert f"`{p.name}" in text, f"{p.name} missing from {doc}"


# --- The user's clone holds only the project: no pointer outside it -------------------------------

# What a user reads or runs: the README, the docs, the case files and their notes, the package.
USER_FACING = ("README.md", "docs/*.md", "cases/**/*.md", "cases/*.nml", "python/**/*.py")
# A pointer to the developers' shared folder beside the checkout, which a user's clone does not
# have: as a path in prose ("../shared", "shared/reference") or as joined path parts in code.
OUTSIDE = re.compile(r"\.\./shared|shared/reference|[\"']shared[\"']\s*[/,]\s*[\"']reference[\"']")
# Files another branch is rewriting (the replacement lines are in the docs branch's report). Remove
# a name once its file is clean: the test fails while a listed file is clean, so the exemption
# cannot outlive its reason.
PENDING: set[str] = set()


def user_facing_files() -> list[str]:
    """The tracked user-facing files (git ls-files; the same globs on disk outside a checkout)."""
    try:
        r = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "-z", "--"] + [":(glob)" + g for g in USER_FACING],
            capture_output=True,
            text=True,
            check=True,
        )
        files = [f for f in r.stdout.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        files = []
    if not files:
        files = [p.relative_to(ROOT).as_posix() for g in USER_FACING for p in ROOT.glob(g)]
    return sorted(set(files))


def pointers_outside(files: list[str]) -> dict[str, list[str]]:
    """file -> 'line: text' of every line that points outside the project."""
    hits: dict[str, list[str]] = {}
    for f in files:
        for n, line in enumerate((ROOT / f).read_text(encoding="utf-8").splitlines(), 1):
            if OUTSIDE.search(line):
                hits.setdefault(f, []).append(f"{n}: {line.strip()}")
    return hits


def test_outside_pattern_catches_the_forms_in_use():
    for text in (
        "see ``../shared/reference/physics.md``",
        "as read in `shared/reference/paper.md`",
        'parent / ".." / "shared" / "reference" / "data"',
        "join('..', 'shared', 'reference')",
    ):
        assert OUTSIDE.search(text), text
    for text in (
        "a shared lock",
        "the shared block boundary",
        "shared(m, s, h)",
        "cases/data/README.md",
    ):
        assert not OUTSIDE.search(text), text


def test_no_user_facing_file_points_outside_the_project():
    files = user_facing_files()
    # the scan must see what it guards, or it would pass on an empty list
    assert {"README.md", "docs/method.md", "python/sph2p/__init__.py"} <= set(files), files[:10]
    assert any(f.endswith(".nml") for f in files)
    hits = pointers_outside(files)
    bad = {f: lines for f, lines in hits.items() if f not in PENDING}
    assert not bad, (
        "pointers outside the project (a user's clone has no ../shared/):\n"
        + "\n".join(f"{f}:{line}" for f, lines in bad.items() for line in lines)
    )
    clean = sorted(PENDING - set(hits))
    assert not clean, f"{clean} no longer point outside the project: remove them from PENDING"


# --- The method page and the links of the docs ----------------------------------------------------


def test_method_names_every_physics_parameter():
    """docs/method.md says which parameters control each part of the method: every parameter
    except the run's bookkeeping (group 'run': name, dx, t_end, dt_out) must appear in it."""
    from sph2p import schema

    text = (ROOT / "docs" / "method.md").read_text(encoding="utf-8")
    # named as code: `name` or a code span that starts with it (`name = value`)
    missing = [
        p.name
        for p in schema.PARAMS
        if p.group != "run" and not re.search(rf"`{re.escape(p.name)}\b", text)
    ]
    assert not missing, f"docs/method.md does not name {missing}"


def github_anchors(markdown: str) -> set[str]:
    """The anchors GitHub gives the headings of a Markdown text (lower case, punctuation dropped,
    spaces to hyphens, -1, -2 ... for repeats)."""
    out: set[str] = set()
    seen: dict[str, int] = {}
    in_code = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("#"):
            continue
        title = line.lstrip("#").strip().lower()
        slug = "".join(c for c in title if c.isalnum() or c in "-_ ").replace(" ", "-")
        k = seen.get(slug, 0)
        seen[slug] = k + 1
        out.add(slug if k == 0 else f"{slug}-{k}")
    return out


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def test_relative_links_of_the_docs_resolve():
    """Every relative link (file and #anchor) in the README, docs/ and the cases' notes leads
    somewhere in the project."""
    docs = [f for f in user_facing_files() if f.endswith(".md")]
    broken = []
    for doc in docs:
        path = ROOT / doc
        text = path.read_text(encoding="utf-8")
        prose = re.sub(r"```.*?```", "", text, flags=re.DOTALL)
        for target in LINK.findall(re.sub(r"`[^`\n]*`", "", prose)):
            if re.match(r"[a-z]+:", target):
                continue  # http(s), mailto: outside the project by intent
            file_part, _, anchor = target.partition("#")
            dest = (path.parent / file_part).resolve() if file_part else path
            if not dest.exists():
                broken.append(f"{doc}: {target} (no such file)")
            elif (
                anchor
                and dest.suffix == ".md"
                and anchor not in github_anchors(dest.read_text(encoding="utf-8"))
            ):
                broken.append(f"{doc}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


# --- The README a newcomer reads, and the file names of the docs ----------------------------------

README_MAX_LINES = 150
"""The README is an entry page: what it is, how to install and run, the results, where to read
on."""
FIRST_SCREEN = 40
"""Lines of a first screen: the results table must start within them."""


def test_readme_is_short_with_the_results_on_the_first_screen():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"
    head = lines[:FIRST_SCREEN]
    assert "## Results" in head, "the results section must open within the first screen"
    table = [n for n, line in enumerate(head) if line.startswith("| ")]
    assert len(table) >= 5, "the results table must start on the first screen"
    rows = [line for line in lines if line.startswith("| ") and "---" not in line]
    # at most 10 rows below the header (the headline results; the rest is in docs/validation.md)
    assert len(rows) - 1 <= 10, len(rows)
    assert "<!-- BEGIN" not in "\n".join(lines), "generated blocks belong in docs/"


def docs_pages() -> list[str]:
    return ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in ROOT.glob("docs/*.md"))]


TOP_DIRS = r"(?:\.ci|fortran|python|cases|docs|tests|tools|scripts)"
REPO_PATH = re.compile(rf"(?<![\w./-])({TOP_DIRS}/[\w./*-]*)")
"""A path into the repository as the docs write it (from a top-level folder; globs allowed)."""
BARE_NAME = re.compile(r"(?<![\w./-])([\w-]+\.(?:py|f90|inc|nml|toml|sh|build|options|csv))\b")
"""A bare file name of a kind the repository holds (source, case, data)."""
EXAMPLE_NAMES = {"case.nml", "script.py", "probes.csv", "motion.csv"}
"""Names the docs use for the user's own files in examples (not files of the repository)."""


def missing_file_names(text: str, tracked: set[str]) -> list[str]:
    """The repository paths and bare file names written in ``text`` that name no file."""
    names = {Path(t).name for t in tracked}
    bad = []
    for m in REPO_PATH.finditer(text):
        t = m.group(1).rstrip(".,:;)")
        found = (
            any(Path(x).match(t) for x in tracked) if "*" in t else (ROOT / t.rstrip("/")).exists()
        )
        if not found:
            bad.append(t)
    for m in BARE_NAME.finditer(text):
        if m.group(1) not in names and m.group(1) not in EXAMPLE_NAMES:
            bad.append(m.group(1))
    return bad


def tracked_files() -> set[str]:
    try:
        r = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, text=True, check=True
        )
        files = {f for f in r.stdout.split("\0") if f}
    except (OSError, subprocess.CalledProcessError):
        files = set()
    # outside a checkout (or for files not yet added): what is on disk
    return files | {p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*") if p.is_file()}


def test_file_name_check_catches_what_is_missing():
    tracked = {"fortran/sph2p_api.f90", "cases/dam_break.nml"}
    text = "see `fortran/sph2p_gone.f90`, `sph2p_nothere.inc`, `cases/*.nml` and case.nml"
    assert missing_file_names(text, tracked) == ["fortran/sph2p_gone.f90", "sph2p_nothere.inc"]


def test_every_file_name_in_the_docs_exists():
    tracked = tracked_files()
    pages = docs_pages()
    assert {"README.md", "docs/validation.md", "docs/parameters.md", "docs/method.md"} <= set(pages)
    bad = {
        doc: missing
        for doc in pages
        if (missing := missing_file_names((ROOT / doc).read_text(encoding="utf-8"), tracked))
    }
    assert not bad, f"file names in the docs that name no file: {bad}"


def test_no_issue_numbers_in_source_docs_or_cases():
    """The tree says the requirement itself, never 'issue N' (a user's clone has no tracker)."""
    pattern = re.compile(r"\bissues? #?[0-9]+", re.IGNORECASE)
    roots = ("python", "fortran", "docs", "tools", "cases", "tests", "scripts", ".ci")
    files = [ROOT / "README.md"] + [
        p for r in roots for p in (ROOT / r).rglob("*") if p.is_file() and p.suffix != ".png"
    ]
    this = Path(__file__).resolve()
    hits = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in files
        if p.resolve() != this
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
        if pattern.search(line)
    ]
    assert not hits, hits


# --- CI runs the README's test command ------------------------------------------------------------


def readme_blocks(text: str | None = None) -> list[str]:
    """The README's ```bash blocks, in order."""
    if text is None:
        text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```bash\n(.*?)```", text, flags=re.DOTALL)


def readme_test_command() -> str:
    lines = [
        line.strip()
        for b in readme_blocks()
        for line in b.splitlines()
        if "pytest" in line and "setup.sh --test" in line
    ]
    assert len(lines) == 1, lines
    return lines[0]


def test_ci_runs_the_readme_test_command_as_written():
    command = readme_test_command()
    assert "--durations=20" in command  # the slowest tests listed in every run
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    ci_lines = [line.strip() for line in ci.splitlines() if not line.lstrip().startswith("#")]
    assert command in ci_lines, f".ci/run does not run {command!r}"


def test_validation_page_has_the_block_reproduce_rewrites():
    """`sph2p reproduce --doc docs/validation.md` rewrites the block between these markers."""
    from sph2p.studies.reproduce import DOC_BEGIN, DOC_END

    text = (ROOT / "docs" / "validation.md").read_text(encoding="utf-8")
    assert text.count(DOC_BEGIN) == 1 and text.count(DOC_END) == 1
    assert text.index(DOC_BEGIN) < text.index(DOC_END)
