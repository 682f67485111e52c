#!/usr/bin/env bash
# Rewrite the golden bag of tests/test_bag.py after an intended change of
# behaviour: reruns tests/golden/scenario.py (rooms world, 3 robots, 1 task,
# seed 0) and prints the key events the test compares.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"
"$PY" -m flykites.eval.bag --regen-golden tests/golden/rooms_3robots.bag "$@"
