#!/bin/sh
# The system part of the ray tracer (channel.model: sionna_rt): Dr.Jit compiles its kernels
# with the shared libLLVM, and needs version 16 or newer (the LLVM 14/15 of Debian bookworm
# abort on the first radio map). Called by `make install` with the venv's python, after pip
# installed sionna-rt; installs Debian's libllvm19 when no recent enough libLLVM is found.
set -eu
PYTHON=${1:-python3}
found() {
    "$PYTHON" -c 'from hpfcan.radio.models.sionna_rt import find_libllvm as f; import sys; sys.exit(f() is None)'
}
if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] || found; then
    exit 0
fi
AS_ROOT=""
if [ "$(id -u)" != 0 ]; then
    # not root: a password-less sudo will do (CI images), anything else gets the message below
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then AS_ROOT="sudo -n"; else AS_ROOT="no"; fi
fi
if command -v apt-get >/dev/null 2>&1 && [ "$AS_ROOT" != no ]; then
    echo "installing libllvm19 (Dr.Jit needs LLVM >= 16 for sionna_rt)"
    $AS_ROOT apt-get update -qq >/dev/null
    $AS_ROOT env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y --no-install-recommends libllvm19 >/dev/null
    found && exit 0
fi
echo "error: sionna_rt needs libLLVM >= 16: run 'sudo apt-get install libllvm19' (Debian 12)," >&2
echo "       or set DRJIT_LIBLLVM_PATH to a libLLVM-16+ shared library" >&2
exit 1
