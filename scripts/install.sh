#!/usr/bin/env bash
# Install what aerloc needs on Debian 12 or 13: the C++ toolchain packages and a Python virtual
# environment (.venv). Idempotent: a second run installs nothing and takes a second.
set -euo pipefail
cd "$(dirname "$0")/.."

apt_packages=(build-essential cmake pkg-config libopencv-dev libeigen3-dev liblcm-dev liblcm-bin
              libglib2.0-dev libgtest-dev libproj-dev zlib1g-dev iproute2 util-linux
              chromium)  # headless, for the live view's screenshot test (tests/integration/test_live_view_screenshot.py)
missing=()
for package in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install: apt packages: ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

python=${PYTHON:-python3}
venv=.venv
stamp=$venv/.installed
if [ ! -x $venv/bin/python ]; then
  echo "install: Python virtual environment in $venv ($($python --version))"
  $python -m venv $venv
fi
if [ ! -f $stamp ] || [ python/requirements.txt -nt $stamp ] || [ python/pyproject.toml -nt $stamp ]; then
  $venv/bin/pip install -q -r python/requirements.txt
  $venv/bin/pip install -q --no-deps -e python
  touch $stamp
fi
