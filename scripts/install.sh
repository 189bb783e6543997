#!/usr/bin/env bash
# Installs mlr on a fresh Debian 12 or 13 machine: the Debian packages listed in
# scripts/debian-packages.txt (with sudo unless root), then the Python package with
# pip into the active Python (a virtual environment, or a Python that allows it).
set -euo pipefail
cd "$(dirname "$0")/.."

mapfile -t packages < <(grep -v '^\s*#' scripts/debian-packages.txt | grep -v '^\s*$')
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

python="${PYTHON:-python3}"
if "$python" -c 'import sys, sysconfig, os; sys.exit(0 if sys.prefix == sys.base_prefix and os.path.exists(os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED")) else 1)'; then
  echo "$python is managed by Debian (PEP 668): activate a virtual environment first," >&2
  echo "  python3 -m venv ~/mlr-env && . ~/mlr-env/bin/activate" >&2
  exit 1
fi
# compiled through ccache where it is installed: scripts/test.sh's build of the same
# library then reuses these objects (scripts/compiler_cache.sh)
. scripts/compiler_cache.sh
# scikit-build-core compiles with Python's own compiler (sysconfig: g++, or
# x86_64-linux-gnu-g++) unless CC and CXX name one; ccache's hash includes the compiler's
# name, so pip's build names those a plain CMake build picks, as scripts/test.sh's does
export CC="${CC:-cc}" CXX="${CXX:-c++}"
echo "installing mlr with $("$python" --version) (pip install .[test])"
"$python" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
"$python" -m pip install -q ".[test]"
echo "installed: $("$python" -c 'import mlr; print("mlr", mlr.__version__, mlr.cpu_info())')"
