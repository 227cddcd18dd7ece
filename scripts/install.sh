#!/usr/bin/env bash
# Installs what rockfill needs from Debian's packages (Debian 12; run as root). Does nothing
# when everything is already there.
set -euo pipefail
PKGS=(build-essential cmake libeigen3-dev libboost-python-dev python3-dev python3-numpy
      python3-matplotlib python3-pandas python3-pytest python3-scipy python3-vtk9 googletest libgtest-dev yade
      python3-distributed python3-hypothesis python3-sklearn python3-pyflakes
      chromium chromium-driver python3-selenium)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install: all ${#PKGS[@]} packages present"
  exit 0
fi
echo "install: apt-get install ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
echo "install: done"
