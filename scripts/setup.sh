#!/usr/bin/env bash
# Install everything weave-sim needs on a fresh Debian machine:
#  * a recent LLVM shared library for Dr.Jit's CPU backend (LLVM 14/15 crash in its
#    code generation), through apt when none of version >= 16 is present;
#  * the virtual environment .venv/ with the package and its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."

have_llvm() {
    ls /usr/lib/*-linux-gnu/libLLVM-1[6-9]*.so* /usr/lib/*-linux-gnu/libLLVM-[2-9][0-9]*.so* \
       /usr/lib/*-linux-gnu/libLLVM.so.1[6-9]* /usr/lib/*-linux-gnu/libLLVM.so.[2-9][0-9]* >/dev/null 2>&1
}
if ! have_llvm; then
    echo "setup: no LLVM >= 16 shared library; installing libllvm19 with apt" >&2
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libllvm19
fi

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"
.venv/bin/weave-sim --help >/dev/null
echo "setup: .venv ready ($(.venv/bin/python --version))"
