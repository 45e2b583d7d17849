"""A cold numba cache compiled in two processes at once (the first run on a machine, issue 11).

Compiling the decision kernels takes ~14 s on one core of this 2-core machine when numba's on-disk
cache is cold (a fresh clone before ``make venv``, another CPU model, a numba upgrade); from the cache
they load in ~0.5 s.  numba compiles on the calling thread and holds the GIL while it does, so threads
do not help; processes do, because the cache is a directory of files that every process reads: a child
process compiles one half of the entry kernels (and their callees) into the cache while this process
compiles the other half, then this process loads the child's half from the cache.

``GROUPS`` lists every kernel that Python code calls, with the argument types ``decide()`` passes
(``tests/decision/test_precompile.py`` checks them against the types a real warm-up compiles, and
that the two groups together leave nothing for ``warmup()`` to compile).  A wrong or missing entry
costs time, never correctness: ``warmup()`` still runs real decisions afterwards and compiles whatever
is missing there.

Edge code (it starts a process and waits on it, bounded): called by ``decide.warmup``, never by
``decide()``.  ``python -m service.decision._precompile GROUP`` is the child's entry point.
"""

from __future__ import annotations

import importlib
import logging
import os
import subprocess
import sys
import time

from . import _kernels

__all__ = ["GROUPS", "kernels", "compile_group", "cold_groups", "warm_cache"]

log = logging.getLogger("usv_colav.decision")

#: seconds to wait for the child before carrying on without it (warmup() then compiles what is missing)
CHILD_TIMEOUT_S = 600.0


def _groups() -> dict[str, list[tuple[str, str, tuple]]]:
    """group -> [(module, kernel, argument types)], balanced by compile time on this machine
    (~7 s each, measured with numba's compile events; the expensive ones first)."""
    from numba import types as t

    f8, i8 = t.float64, t.int64

    def a(dtype, ndim, readonly=False):
        return t.Array(dtype, ndim, "C", readonly=readonly)

    A1, A2, A3 = a(f8, 1), a(f8, 2), a(f8, 3)
    I1, I2, I3 = a(i8, 1), a(i8, 2), a(i8, 3)
    B1, B2, B3 = a(t.boolean, 1), a(t.boolean, 2), a(t.boolean, 3)
    S1, S2 = a(t.int8, 1), a(t.int8, 2)
    return {
        # this process: the cuckoo block (~4-5 s with its callees), the emergency, the exact fitness,
        # time-to-clear
        "here": [
            ("_kernels", "_cuckoo_block", (i8, A2, A1, A3, A3, I2, I2, I3, B3, A3, I2, I2,
                                           A1, A1, A1, A1, A1, A1, A2, A1)),
            ("_kernels", "_emergency", (A2, A2, I1, A1, A1, A2, i8, A1)),
            ("_kernels", "_exact_penalised", (A2, A1, A2, A1, A1)),
            ("_kernels", "_safety", (A2, A1, A2, i8, A1)),
            ("_kernels", "_per_target", (f8, f8, A1, A2, A1)),
            ("_resolve_kernel", "_ttc_of", (A1, A1, A2, I1, S1, S1, A1, A1, A1)),
        ],
        # the child: the band scan (~3.1 s), the problem set-up, the mesh screen and the refinement that
        # calls it
        "child": [
            ("_kernels", "_scan_bands", (f8, f8, i8, i8, A1, A1, f8, A1, A1, A2, A1)),
            ("_setup_kernel", "_setup_flags", (A2, A1, S1, A2, S2, A2, B2)),
            ("_setup_kernel", "_actors", (B1, S1, S1, B1, B1, B1, i8, B2)),
            ("_kernels", "_mesh_screen", (A1, A1, A1, A2, A1, I1)),
            ("_kernels", "_refine", (A1, f8, A1, a(f8, 2, readonly=True), A1, A2, A1)),
            ("_setup_kernel", "_clear", (A2, A2, S1, S1, A1, B1, B1)),
            ("_setup_kernel", "_cpa_after", (A1, A1, A1, A1, f8, f8, A1, A1)),
            ("_setup_kernel", "_solver_inputs", (A2, A2, B1, S1, B1, S1, S1, A1, S1, B1, I1)),
        ],
    }


GROUPS = ("here", "child")


def kernels(group: str):
    """(dispatcher, argument types) of ``group``'s kernels."""
    out = []
    for mod, name, sig in _groups()[group]:
        m = importlib.import_module(f"{__package__}.{mod}")
        out.append((getattr(m, name), sig))
    return out


def compile_group(group: str) -> float:
    """Compile (or load from the cache) ``group``'s kernels in this process; the seconds taken."""
    t0 = time.perf_counter()
    for disp, sig in kernels(group):
        disp.compile(sig)
    return time.perf_counter() - t0


def _cached(disp, sig) -> bool:
    """Whether numba's on-disk cache holds ``disp`` at ``sig`` for this machine (numba's own index
    lookup, without loading the code); False when that cannot be told."""
    try:
        cache = disp._cache
        index = cache._cache_file._load_index()       # {} when stale (source changed) or absent
        return cache._index_key(sig, disp.targetctx.codegen()) in index
    except Exception:  # pragma: no cover - numba internals moved: assume cold
        return False


def cold_groups() -> list[str]:
    """The groups with at least one kernel that is not in the cache (empty without numba)."""
    if not _kernels.HAVE_NUMBA:
        return []
    return [g for g in GROUPS if not all(_cached(d, s) for d, s in kernels(g))]


def warm_cache(timeout_s: float = CHILD_TIMEOUT_S) -> str:
    """Fill numba's cache with every kernel, the child's half in a second process when it is cold;
    returns what was done: "none" (no numba), "cached", "here" (one process) or "parallel"."""
    cold = cold_groups()
    if not cold:
        return "cached" if _kernels.HAVE_NUMBA else "none"
    if "child" not in cold:
        compile_group("here")
        return "here"
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    try:
        child = subprocess.Popen([sys.executable, "-m", f"{__package__}._precompile", "child"], env=env,
                                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    except OSError as exc:   # no second process (e.g. a sandbox): all of it here, one after the other
        log.warning("event=precompile_child_failed error=%r", exc)
        compile_group("here")
        return "here"
    try:
        compile_group("here")
        try:
            _, err = child.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            child.kill()
            _, err = child.communicate()
            log.warning("event=precompile_child_timeout seconds=%.0f", timeout_s)
            return "here"
    finally:
        if child.poll() is None:     # this process failed or was interrupted: leave no compiler behind
            child.kill()
            child.wait()
    if child.returncode != 0:
        log.warning("event=precompile_child_failed rc=%s stderr=%r", child.returncode,
                    (err or b"").decode(errors="replace")[-500:])
        return "here"
    return "parallel"


def _main(argv: list[str]) -> int:
    if len(argv) != 1 or argv[0] not in GROUPS:
        sys.stderr.write(f"usage: python -m {__package__}._precompile {{{','.join(GROUPS)}}}\n")
        return 2
    import warnings

    warnings.simplefilter("ignore")        # numba's cache notes are the parent's business
    compile_group(argv[0])
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
