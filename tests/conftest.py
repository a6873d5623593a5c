"""Shared fixtures. Statistical tolerances are derived in each test, not here."""

from __future__ import annotations

import pytest

import steradian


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
