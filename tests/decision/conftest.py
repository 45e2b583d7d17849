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


@pytest.fixture
def numpy_path(monkeypatch):
    """``numpy_path()`` switches every compiled kernel off for the rest of the test, as
    ``USV_COLAV_NO_NUMBA=1`` does at import: the fitness's and solvers' kernels (``_kernels.HAVE_NUMBA``),
    the problem's set-up (``_setup_kernel``), time-to-clear (``_resolve_kernel``).  Switching off
    ``HAVE_NUMBA`` alone left ``Problem`` on its compiled set-up (chosen by ``_setup_kernel.setup``)."""
    from service.decision import _kernels, _resolve_kernel, _setup_kernel

    def force() -> None:
        monkeypatch.setattr(_kernels, "HAVE_NUMBA", False)
        for name in ("setup", "setup_flags", "actors", "clear", "cpa_after", "assess", "classify"):
            monkeypatch.setattr(_setup_kernel, name, None)
        for name in ("ttc", "ttc_of"):
            monkeypatch.setattr(_resolve_kernel, name, None)

    return force
