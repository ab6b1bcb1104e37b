"""Tests of ``benchmarks/vectorization_report.py`` without its fresh compilation (about 25 s): the
arguments it compiles the transition with fit the transition's functions as they are, and its
parser files LLVM's remarks under the right function and line."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_benchmark

from rip_gym import _transition as tr


@pytest.fixture(scope="module")
def report():  # type: ignore[no-untyped-def]
    return load_benchmark("vectorization_report")


def test_its_arguments_run_the_transitions_chunk_loops(report) -> None:  # type: ignore[no-untyped-def]
    """``_advance`` and ``_finish_all`` (the cached, compiled functions) take the arguments the
    report compiles them with, on a batch large enough for the chunk loops, and write every output."""
    num_envs = tr._FEW + 3
    advance, finish = report.transition_arguments(num_envs)
    applied, observations, out = advance[-1], finish[-3], finish[-2]
    applied[:], observations[:], out[:] = np.nan, np.nan, np.nan
    tr._advance(*advance)
    tr._finish_all(*finish)
    assert np.isfinite(applied).all() and np.isfinite(observations).all()
    assert np.isfinite(out).all()
    assert finish[2][:, tr.EPISODE_STEPS].tolist() == [1.0] * num_envs


def test_remarks_are_filed_under_their_function_and_line(report) -> None:  # type: ignore[no-untyped-def]
    stderr = "\n".join([
        "=== _advance",
        "remark: _transition.py:196:9: loop not vectorized: cannot identify array bounds",
        "remark: dynamics.py:40:5: vectorized loop (vectorization width: 4, interleaved count: 1)",
        "remark: _transition.py:209:9: vectorized loop (vectorization width: 4, interleaved count: 1)",
        "remark: _transition.py:209:9: vectorized loop (vectorization width: 4, interleaved count: 1)",
        "=== _finish_all",
        "remark: _transition.py:498:9: loop not vectorized: too many memory checks needed. Use #pragma loop",
        "remark: _transition.py:473:9: the cost-model indicates that interleaving is not beneficial",
    ])
    assert report.report(stderr) == {
        "_advance": [
            (196, "loop not vectorized: cannot identify array bounds"),
            (209, "vectorized loop (vectorization width: 4, interleaved count: 1)"),
        ],
        "_finish_all": [(498, "loop not vectorized: too many memory checks needed")],
    }
