"""The image's promises that no CI engine builds (issue 11, Build 7; ``make docker-smoke`` builds it
where an engine exists): a pinned base, no plotting by default, the kernels baked for a generic CPU
before the non-root user takes over, the AIS and Zenoh listeners left on loopback - and that
``NUMBA_CPU_NAME=generic`` really keys numba's cache on no CPU model or feature."""

from __future__ import annotations

import ast
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _final_stage() -> tuple[list[str], list[str]]:
    """(every instruction, those of the last stage), comments dropped."""
    text = ROOT.joinpath("Dockerfile").read_text()
    joined = re.sub(r"\\\n\s*", " ", text)               # continuation lines as one instruction
    lines = [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    froms = [i for i, ln in enumerate(lines) if ln.startswith("FROM ")]
    return lines, lines[froms[-1]:]


def test_base_pinned_and_no_plotting_by_default():
    lines, _ = _final_stage()
    base = next(ln for ln in lines if ln.startswith("ARG PYTHON_IMAGE="))
    # a patch release on a named Debian release, not a floating 3.11-slim
    assert re.fullmatch(r"ARG PYTHON_IMAGE=python:3\.\d+\.\d+-slim-[a-z]+", base), base
    assert 'ARG EXTRAS=""' in lines


def test_kernels_baked_for_a_generic_cpu_then_non_root():
    _, final = _final_stage()
    env_i = next(i for i, ln in enumerate(final) if ln.startswith("ENV ") and "NUMBA_CPU_NAME=generic" in ln)
    warm_i = next(i for i, ln in enumerate(final) if ln.startswith("RUN ") and "usv-colav warm-up" in ln)
    user_i = next(i for i, ln in enumerate(final) if ln.startswith("USER "))
    assert env_i < warm_i < user_i, final
    assert "NUMBA_CACHE_DIR=" in final[env_i] and final[user_i] != "USER root"
    env = final[env_i]
    # the listeners stay on the shipped config's loopback: with --network host a 0.0.0.0 default in the
    # image opened the unauthenticated NMEA input and Zenoh on every interface (a newcomer's review)
    assert "0.0.0.0" not in "\n".join(final), final


@pytest.mark.skipif(platform.machine() != "x86_64", reason="the image is built for x86-64")
def test_generic_cpu_name_keys_the_cache_on_no_cpu_model():
    """numba's on-disk cache index is keyed on codegen.magic_tuple() = (triple, CPU name, features):
    with NUMBA_CPU_NAME=generic both the name and the feature list are the same on every x86-64."""
    probe = ("from numba.core.registry import cpu_target\n"
             "print(repr(cpu_target.target_context.codegen().magic_tuple()))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120,
                         env={**os.environ, "NUMBA_CPU_NAME": "generic"}).stdout
    triple, cpu, features = ast.literal_eval(out.strip())
    assert triple.startswith("x86_64") and cpu == "generic" and features == "", out
