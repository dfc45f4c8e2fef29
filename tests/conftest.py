"""Shared test setup: headless pygame, and where the original ViVAE reference data lives."""

import os
from pathlib import Path

import pytest
from hypothesis import settings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

# No per-example time limit (Hypothesis' default is 200 ms): tests bound work, not seconds, so
# that a slower machine passes them too.
settings.register_profile("vivae-hyper", deadline=None)
settings.load_profile("vivae-hyper")

#: ../shared/vivae-reference beside the checkout (absent outside the team's machines).
REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "vivae-reference"


@pytest.fixture
def reference() -> Path:
    """The original simulator's scenarios and runs; skips the test when they are absent."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE}")
    return REFERENCE
