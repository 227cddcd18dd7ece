#!/usr/bin/env bash
# Configures and builds rockfill (Release) into build/; the Python module lands in scripts/rockfill/.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j"$(nproc)"
