"""The two-process cold compile (``service.decision._precompile``, issue 11).

Its argument types must be the ones ``decide()`` really passes (else the child compiles a kernel
nobody calls and the service compiles the real one alone, cold), and its two groups together must
cover every kernel Python calls.  The end-to-end test runs it on an empty cache directory and checks
that a fresh process then compiles nothing at all.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from service.decision import _kernels, _precompile, _resolve_kernel, _setup_kernel, warmup

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba off: nothing is compiled")


def _entry_kernels():
    """Every dispatcher that a warm-up called from Python (numba lists signatures only for those)."""
    from numba.core.registry import CPUDispatcher

    out = {}
    for mod in (_kernels, _setup_kernel, _resolve_kernel):
        for name, v in vars(mod).items():
            if isinstance(v, CPUDispatcher) and v.signatures and v.py_func.__module__ == mod.__name__:
                out[(mod.__name__.rsplit(".", 1)[1], v.py_func.__name__)] = v   # once (public aliases)
    return out


def test_groups_name_the_types_a_real_warm_up_compiles():
    warmup()
    for g in _precompile.GROUPS:
        for disp, sig in _precompile.kernels(g):
            assert tuple(sig) in disp.overloads, (disp.py_func.__name__, sig, disp.signatures)


ENTRIES = r"""
import json
from service.decision import warmup
warmup()
from tests.decision.test_precompile import _entry_kernels
print(json.dumps(sorted(_entry_kernels())))
"""


def test_groups_cover_every_kernel_python_calls_once():
    """The kernels a real warm-up calls from Python, in a fresh process (here, other tests call some
    kernels directly too)."""
    listed = [(m, n) for g in _precompile.GROUPS for m, n, _ in _precompile._groups()[g]]
    assert len(listed) == len(set(listed))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", ENTRIES], env=env, cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    called = [tuple(x) for x in json.loads(r.stdout.strip().splitlines()[-1])]
    assert sorted(listed) == sorted(called)


def test_a_warm_cache_is_told_apart():
    warmup()
    assert _precompile.cold_groups() == []
    assert _precompile.warm_cache() == "cached"


PROBE = r"""
import json, sys
from numba.core import event
compiled = []
class L(event.Listener):
    def on_start(self, ev): pass
    def on_end(self, ev): compiled.append(ev.data["dispatcher"].py_func.__name__)
event.register("numba:compile", L())
from service.decision import _precompile, warmup
cold = _precompile.cold_groups()
how = _precompile.warm_cache() if sys.argv[1] == "fill" else None
warmup()
print(json.dumps({"cold": cold, "how": how, "compiled": compiled}))
"""


def _probe(mode: str, cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop("USV_COLAV_NO_NUMBA", None)
    r = subprocess.run([sys.executable, "-c", PROBE, mode], env=env, cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_cold_cache_is_filled_by_two_processes_and_then_nothing_compiles(tmp_path):
    first = _probe("fill", tmp_path / "nb")
    assert first["cold"] == ["here", "child"] and first["how"] == "parallel"
    # the child's half came from the cache: this process compiled its own half only
    child = {n for _, n, _ in _precompile._groups()["child"]}
    assert child.isdisjoint(first["compiled"]), sorted(child.intersection(first["compiled"]))
    again = _probe("load", tmp_path / "nb")
    assert again["cold"] == [] and again["compiled"] == []


def test_no_kernel_calls_a_kernel_of_another_file():
    """numba's on-disk cache keys a compiled kernel on its own source file (its stamp and bytecode):
    a kernel that calls one defined in another file keeps the callee's old machine code from the
    cache after that file changes.  Seen: ``_setup`` (in ``_setup_kernel.py``) kept running the old
    ``_classify`` after ``_kernels.py``'s was edited, until the cache was deleted - a fix pulled onto
    a boat would not have taken effect.  So every kernel's callees live in its own file."""
    from numba.core.registry import CPUDispatcher

    seen = 0
    for mod in (_kernels, _setup_kernel, _resolve_kernel):
        for name, v in vars(mod).items():
            if not (isinstance(v, CPUDispatcher) and v.py_func.__module__ == mod.__name__):
                continue
            f = v.py_func
            for n in f.__code__.co_names:
                g = f.__globals__.get(n)
                if isinstance(g, CPUDispatcher):
                    seen += 1
                    assert g.py_func.__code__.co_filename == f.__code__.co_filename, (name, n)
    assert seen >= 10          # the kernels do call one another: the check looked at something
