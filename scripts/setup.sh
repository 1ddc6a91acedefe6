#!/usr/bin/env bash
# Install sph2p from this checkout into the current Python (a venv if one is active).
#   scripts/setup.sh          the package, the `sph2p` command and the `sph2p-solver` program
#   scripts/setup.sh --test   the same plus what the tests need (pytest, hypothesis, meshio, ruff)
# Needs a Fortran compiler: when gfortran is missing it is installed with apt-get (as root, or
# through sudo); elsewhere install gfortran yourself (e.g. `brew install gcc`, `conda install gfortran`).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

if ! command -v gfortran >/dev/null 2>&1; then
  echo "setup: gfortran not found; installing it with apt-get" >&2
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gfortran >/dev/null
  elif command -v sudo >/dev/null 2>&1; then
    sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gfortran >/dev/null
  else
    echo "setup: sph2p needs gfortran; install it (Debian/Ubuntu: apt-get install gfortran)" >&2
    exit 1
  fi
fi

extra=""
if [ "${1:-}" = "--test" ]; then extra="[test]"; fi
"$PY" -m pip install --quiet --disable-pip-version-check ".${extra}"
echo "setup: sph2p installed ($("$PY" -c 'import sph2p; print(sph2p.__version__)')); try: sph2p list" >&2
