"""Fixtures shared by the decision core's tests."""

from __future__ import annotations

import pytest

from service.decision import seamanship


@pytest.fixture(autouse=True)
def _fresh_resolution_grids():
    """``seamanship._GRIDS`` caches the resolution grid by box (issue 8): every test builds its own,
    so what a test checks is the grid's construction, not a grid an earlier test - or mutmut's parent
    process, whose memory every mutant's run inherits - left in the cache."""
    seamanship._GRIDS.clear()
    yield
