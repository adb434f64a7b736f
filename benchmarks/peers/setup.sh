#!/usr/bin/env bash
# The conformance harness's own environment (a benchmark dependency, never CI's or a user's):
# rlberry 0.7.3 and rlberry-scool from the registry, rlberry-research from a snapshot of
# https://github.com/rlberry-py/rlberry-research (a checkout or an archive's folder, the
# first argument), numba for its backward induction, and this checkout of pgexplore.
#   bash benchmarks/peers/setup.sh PATH/TO/rlberry-research [VENV]   (VENV default .venv-peers)
set -euo pipefail
src=${1:?"usage: setup.sh PATH/TO/rlberry-research [VENV]"}
venv=${2:-.venv-peers}
here=$(cd "$(dirname "$0")/../.." && pwd)
python3.11 -m venv "$venv"
"$venv/bin/pip" install -q rlberry==0.7.3 numba
"$venv/bin/pip" install -q --no-deps rlberry-scool==0.7.3 "$src"
# pgexplore needs gymnasium >= 1 where rlberry 0.7.3 asks for 0.29: the harness runs both
# on gymnasium 1 (run.py shims the one call rlberry makes that 1.0 removed).
"$venv/bin/pip" install -q -e "$here"
"$venv/bin/python" -c "import rlberry_research, pgexplore; print('peers: ready')"
