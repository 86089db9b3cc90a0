"""Shared fixtures: the public data beside the checkout, and the Mitsuba variant."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from helpers import MECHO, SHARED_DATA


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` (CI always has it); skip, saying why, when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"public test data not found at {SHARED_DATA} (tests that read it need ../shared beside the repo)")
    return SHARED_DATA


@pytest.fixture(scope="module")
def mecho(shared_data):
    """The measured Mecho shade fabric (:data:`helpers.MECHO`) as read by ``fit.klems.read_klems``."""
    from fit.klems import read_klems

    return read_klems(shared_data / MECHO)


@pytest.fixture(scope="module")
def rgb():
    """Mitsuba in llvm_ad_rgb with the plugin registered, for one test module (its variant restored after)."""
    import mitsuba as mi

    from sim.variant import set_variant

    previous = mi.variant()
    mi_rgb = set_variant("llvm_ad_rgb")
    from weave_sim import render

    render.register()
    yield mi_rgb
    if previous:
        set_variant(previous)


@pytest.fixture(scope="session")
def mi():
    """Mitsuba with the CPU variant (``$WEAVE_SIM_VARIANT`` overrides, e.g. cuda_ad_mono)."""
    from sim.variant import set_variant

    return set_variant(os.environ.get("WEAVE_SIM_VARIANT", "llvm_ad_mono"))
