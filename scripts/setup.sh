#!/usr/bin/env bash
# Install everything weave-sim needs on a fresh Debian machine:
#  * a recent LLVM shared library for Dr.Jit's CPU backend (LLVM 14/15 crash in its
#    code generation), through apt when none of version >= 16 is present;
#  * Debian's chromium, the browser the catalogue's pages are tested in (Playwright drives
#    the system browser: no browser download);
#  * the virtual environment .venv/ with the package and its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."

have_llvm() {  # any one of the patterns matching is enough (ls would fail on the others)
    local f
    for f in /usr/lib/*-linux-gnu/libLLVM-1[6-9]*.so* /usr/lib/*-linux-gnu/libLLVM-[2-9][0-9]*.so* \
             /usr/lib/*-linux-gnu/libLLVM.so.1[6-9]* /usr/lib/*-linux-gnu/libLLVM.so.[2-9][0-9]*; do
        [ -e "$f" ] && return 0
    done
    return 1
}
APT=()
have_llvm || APT+=(libllvm19)
[ -x /usr/bin/chromium ] || APT+=(chromium)
if [ ${#APT[@]} -gt 0 ]; then
    echo "setup: installing ${APT[*]} with apt (LLVM >= 16 for Dr.Jit; chromium for the page tests)" >&2
    SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${APT[@]}"
fi

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"
.venv/bin/weave-sim --help >/dev/null
echo "setup: .venv ready ($(.venv/bin/python --version))"
