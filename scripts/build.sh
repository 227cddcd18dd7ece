#!/usr/bin/env bash
# Configures and builds rockfill (Release) into build/, then installs the Python package and its
# compiled module into Debian's dist-packages (cmake --install), where /usr/bin/python3 and
# yade-double both find it.
set -euo pipefail
cd "$(dirname "$0")/.."
rm -f scripts/rockfill/_rockfill*.so  # earlier versions built the module into the package folder
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build build -j"$(nproc)"
cmake --install build >/dev/null
