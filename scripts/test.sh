#!/usr/bin/env bash
# The whole test suite: installs what is missing, lints the Python code (scripts/lint.sh), builds,
# runs the C++ tests (CTest) and the Python tests (pytest, including the cross-checks against
# stock YADE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
bash scripts/lint.sh
bash scripts/build.sh
(cd build && ctest --output-on-failure)
/usr/bin/python3 -m pytest -q
