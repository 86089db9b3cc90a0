"""Choosing the Mitsuba variant, and the LLVM library Dr.Jit's CPU backend loads.

The variant is a setting (``--variant`` or ``WEAVE_SIM_VARIANT``), never a fork of the
code: ``llvm_ad_mono`` / ``llvm_ad_rgb`` on the CPU, ``cuda_ad_mono`` / ``cuda_ad_rgb``
on an NVIDIA GPU. Dr.Jit's LLVM backend crashes in code generation with LLVM 14/15,
so before Dr.Jit is first imported we point ``DRJIT_LIBLLVM_PATH`` at the newest
``libLLVM`` of version 16 or later found on the system (unless the user set it).
"""

from __future__ import annotations

import glob
import os
import re

DEFAULT_VARIANT = "llvm_ad_mono"
KNOWN_VARIANTS = ("llvm_ad_mono", "llvm_ad_rgb", "cuda_ad_mono", "cuda_ad_rgb",
                  "scalar_mono", "scalar_rgb")


def _llvm_major(path: str) -> int:
    m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else -1


def find_libllvm(min_major: int = 16) -> str | None:
    """Path of the newest system ``libLLVM`` with major version >= ``min_major``, or None."""
    candidates = glob.glob("/usr/lib/*-linux-gnu/libLLVM*.so*") + glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*")
    candidates = [c for c in candidates if _llvm_major(c) >= min_major]
    return max(candidates, key=_llvm_major) if candidates else None


def prepare_llvm() -> None:
    """Set ``DRJIT_LIBLLVM_PATH`` before Dr.Jit loads, unless it is already set."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        path = find_libllvm()
        if path:
            os.environ["DRJIT_LIBLLVM_PATH"] = path


def default_variant() -> str:
    """The variant used when none is given: ``$WEAVE_SIM_VARIANT`` or :data:`DEFAULT_VARIANT`."""
    return os.environ.get("WEAVE_SIM_VARIANT") or DEFAULT_VARIANT


def set_variant(variant: str | None = None):
    """Select the Mitsuba variant and return the ``mitsuba`` module.

    Parameters
    ----------
    variant : str, optional
        One of :data:`KNOWN_VARIANTS`; default ``$WEAVE_SIM_VARIANT`` or ``llvm_ad_mono``.
    """
    from weave.errors import InputError

    variant = variant or default_variant()
    if variant not in KNOWN_VARIANTS:
        raise InputError(f"unknown Mitsuba variant {variant!r}; use one of {', '.join(KNOWN_VARIANTS)}",
                         section="--variant")
    prepare_llvm()
    import mitsuba as mi

    if variant not in mi.variants():
        raise InputError(f"Mitsuba variant {variant!r} is not available in this build "
                         f"(available: {', '.join(mi.variants())})", section="--variant")
    try:
        mi.set_variant(variant)
    except Exception as exc:  # noqa: BLE001 - e.g. no CUDA driver on this machine
        raise InputError(f"cannot start Mitsuba variant {variant!r}: {exc}", section="--variant") from exc
    return mi
