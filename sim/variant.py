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
from typing import NamedTuple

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


#: The variant a draft of more than one thread colour runs in when none is asked for.
COLOUR_VARIANT = "llvm_ad_rgb"


class VariantChoice(NamedTuple):
    """What :func:`variant_for_draft` decided: the variant and, where the draft's colours chose it,
    the one line that says so (None otherwise)."""

    variant: str
    note: str | None = None


#: Thread colours closer than this in CIELAB (ΔE*ab, CIE 1976) count as one colour: the off-white
#: warp and weft of wif_samples/plain.wif differ by 7.4 and run grey; a tan against a cream (16.7)
#: or a slate grey against it (51.6) is a second colour.
SAME_COLOUR_DELTA_E = 10.0


def thread_colours(draft) -> int:
    """How many colours the draft's threads (warp and weft together) have, colours within
    :data:`SAME_COLOUR_DELTA_E` of one already counted (in order of first use) counting as it."""
    import numpy as np

    from sim.colour import srgb_to_lab

    colours = np.concatenate([np.asarray(draft.warp_colors, dtype=float).reshape(-1, 3),
                              np.asarray(draft.weft_colors, dtype=float).reshape(-1, 3)])
    _, first = np.unique(colours, axis=0, return_index=True)
    kept = []
    for lab in srgb_to_lab(colours[np.sort(first)]):
        if all(np.linalg.norm(lab - other) > SAME_COLOUR_DELTA_E for other in kept):
            kept.append(lab)
    return len(kept)


def variant_for_draft(draft, asked: str | None = None) -> VariantChoice:
    """The variant a sweep of ``draft`` runs in: ``asked`` (``--variant``) when given, else
    ``$WEAVE_SIM_VARIANT`` when set, else :data:`COLOUR_VARIANT` (RGB: the draft's colours traced
    per channel) for a draft whose threads are not all one colour (:func:`thread_colours`), else
    :data:`DEFAULT_VARIANT`. A draft of one colour, even a strong one, stays monochrome.

    Parameters
    ----------
    draft : weave.draft.Draft, str or Path
        The draft, or its WIF file.
    asked : str, optional
        The variant the user gave.
    """
    if asked:
        return VariantChoice(asked)
    if os.environ.get("WEAVE_SIM_VARIANT"):
        return VariantChoice(os.environ["WEAVE_SIM_VARIANT"])
    if isinstance(draft, (str, os.PathLike)):
        from weave.wif import read_wif

        draft = read_wif(draft)
    n = thread_colours(draft)
    if n <= 1:
        return VariantChoice(DEFAULT_VARIANT)
    return VariantChoice(COLOUR_VARIANT, f"colour: the draft has {n} thread colours, so the sweep runs in "
                                         f"{COLOUR_VARIANT} (--variant {DEFAULT_VARIANT} for grey)")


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
