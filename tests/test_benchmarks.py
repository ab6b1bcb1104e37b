"""Smoke tests of ``benchmarks/speed.py`` on a few sub-envs: its sections run on the env as it is
(its tables and layouts), and the RK4 loop it times is the transition's RK4. The figures
themselves are timings and are not checked."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from rip_gym import _transition as tr
from rip_gym.dynamics import _rk4

SPEED_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "speed.py"


@pytest.fixture(scope="module")
def speed():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("benchmarks_speed", SPEED_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rk4_columns_step_is_the_models_rk4_step(speed) -> None:  # type: ignore[no-untyped-def]
    """One step of the timed RK4 loop, episode by episode, is ``rip_gym.dynamics._rk4`` with
    each episode's model coefficients (the first TABLE_MODEL rows of the env's table)."""
    inputs = speed.rk4_inputs(num_envs=12)
    states, volts, table, h = inputs["states"], inputs["volts"], inputs["coefficients"], float(inputs["h"])
    stepped = states.copy()
    speed._rk4_columns(stepped, volts, table, h, 1)
    for k in range(states.shape[0]):
        model = tuple(float(value) for value in table[: tr.TABLE_MODEL, k])
        expected = _rk4(*states[k], volts[k], 0.0, 0.0, h, model)
        assert stepped[k].tolist() == list(expected)


def test_rk4_loop_and_step_split_run_on_a_few_envs(speed) -> None:  # type: ignore[no-untyped-def]
    rk4 = speed.rk4_loop(speed.rk4_inputs(num_envs=12), steps=2)
    split = speed.step_split(12)
    figures = [rk4["loop_ns"], rk4["step_latency_ns"], *split.values()]
    assert all(math.isfinite(value) and value > 0.0 for value in figures), (rk4, split)
    assert rk4["lanes"] in (2, 4, 8)
    assert set(split) == {"step_ns", "compiled_call_ns", "transition_ns", "physics_ns", "outputs_ns"}


@pytest.mark.parametrize(
    ("loop_ns", "heading"),
    [(30.0, "runs at the latency of one iteration"), (19.0, "runs at the throughput of its operations")],
)
def test_rk4_section_says_what_the_figures_show(speed, loop_ns: float, heading: str) -> None:  # type: ignore[no-untyped-def]
    """The report calls the RK4 loop latency-bound only when it is slower than its operations'
    throughput by more than the margin (here 30 and 19 ns against 22 ns)."""
    rk4 = {
        "loop_ns": loop_ns, "operations_limit_ns": 22.0, "step_latency_ns": 85.0, "lanes": 8,
        "rescheduled": {"loop_ns": 16.0, "llvm_options": list(speed.RESCHEDULING_LLVM_OPTIONS)},
    }
    _, section_heading, _, text = speed._rk4_section(rk4)
    assert section_heading.endswith(heading)
    assert f"**{loop_ns:.1f} ns**" in text and "16.0 ns" in text
