#!/usr/bin/env bash
# Static check of the Python code: pyflakes (Debian's python3-pyflakes) over scripts/ and tests/;
# any finding (an unused import or variable, an undefined name...) fails.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! /usr/bin/python3 -c "import pyflakes" 2>/dev/null; then
  echo "lint: pyflakes is missing: apt-get install python3-pyflakes (or bash scripts/install.sh)" >&2
  exit 2
fi
/usr/bin/python3 -m pyflakes scripts tests
echo "lint: pyflakes: no findings in scripts/ and tests/"
