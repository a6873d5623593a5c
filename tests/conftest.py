"""Shared fixtures. Statistical tolerances are derived in each test, not here."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

import steradian

# Property-based tests draw the same examples on every run (a landing's CI run must not depend on
# luck); HYPOTHESIS_PROFILE=explore draws fresh ones, to look for new counterexamples.
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# Manufacturers' luminaire files are not shipped (tests/data/luminaires/SOURCES.md): their module runs
# under `make check-real-luminaires` only, where a missing file fails instead of skipping.
collect_ignore = [] if os.environ.get("STERADIAN_REAL_LUMINAIRES") else ["test_datasheet_real.py"]


@pytest.fixture
def mi_rgb():
    """Mitsuba with the llvm_ad_rgb variant and steradian's plugins."""
    return steradian.set_variant("llvm_ad_rgb")


@pytest.fixture
def mi_scalar():
    """Mitsuba with the scalar_rgb variant and steradian's plugins."""
    return steradian.set_variant("scalar_rgb")


@pytest.fixture(params=["scalar_rgb", "llvm_ad_rgb", "llvm_ad_mono", "llvm_ad_spectral"])
def mi_any(request):
    """Mitsuba in each variant steradian supports."""
    return steradian.set_variant(request.param)
