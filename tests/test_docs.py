"""The README's parameter table is generated from the schema and must not drift from it."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_parameter_table_is_current():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_readme_params.py"), "--check"], check=False)
    assert r.returncode == 0, "README.md is out of date: run python tools/gen_readme_params.py"
