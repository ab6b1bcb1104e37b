"""Tests of ``benchmarks/predict_ab.py`` without exporting a baseline: its roll-out check tells a
policy from itself and from one that differs in the last bit of one action, its report of a
record, and its refusal of bad arguments."""

from __future__ import annotations

import json
import statistics
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import REPOSITORY, load_benchmark

import baselines.policies as policies


@pytest.fixture(scope="module")
def ab():  # type: ignore[no-untyped-def]
    folder = str(REPOSITORY / "benchmarks")
    sys.path.insert(0, folder)  # the script imports vector_step_ab from its folder, first on sys.path when it runs
    try:
        yield load_benchmark("predict_ab")
    finally:
        sys.path.remove(folder)


class _LastBitOff:
    """A policy whose action of row 0 is one ulp off at its ``at``-th call."""

    def __init__(self, policy: Any, at: int) -> None:
        self.policy, self.at, self.calls = policy, at, 0

    def predict(self, *args: Any, **kwargs: Any) -> tuple[np.ndarray, Any]:
        action, state = self.policy.predict(*args, **kwargs)
        self.calls += 1
        if self.calls == self.at:
            action = action.copy()
            action.reshape(-1)[0] = np.nextafter(action.reshape(-1)[0], np.float32(2.0))
        return action, state


@pytest.mark.parametrize("name", ["EID-LQR", "swing-up (default) + EID-LQR"])
def test_the_rollout_check_finds_one_bit_and_only_a_difference(ab, name: str) -> None:  # type: ignore[no-untyped-def]
    env_id, build = ab.cases(policies)[name]
    assert ab.same_rollouts(env_id, build, build, steps=40)
    assert not ab.same_rollouts(env_id, build, lambda env: _LastBitOff(build(env), at=25), steps=40)


def test_every_swing_up_law_and_catch_policy_is_a_case(ab) -> None:  # type: ignore[no-untyped-def]
    names = ab.cases(policies)
    assert len(names) == 3 + 3 * len(ab.SWING_UP_LAWS)
    env_id, build = names["swing-up (rigid arm) + LQR"]
    env = gym.make(env_id)
    policy = build(env)
    assert isinstance(policy.catch_policy, policies.LQRPolicy) and not policy.linearize_arm


def test_the_report_gives_each_policy_its_medians_and_ratio(ab) -> None:  # type: ignore[no-untyped-def]
    record = {"baseline": "abc1234", "runs": 3, "calls": 100, "policies": {
        "PD": {"same_rollouts": True, "baseline_us": [10.0, 12.0, 11.0], "tree_us": [5.0, 6.0, 11.0]},
    }}
    report = ab.render(record)
    assert "median of 3 alternating runs of 100 calls each" in report
    expected = "PD: bit-equal roll-outs True; abc1234 11.0 us, this tree 6.0 us, ratio 0.500 (range 0.500-1.000)"
    assert expected in report


@pytest.mark.parametrize(("argv", "message"), [
    (["--baseline", "HEAD", "--runs", "0"], "got 0, 2000, 6000"),
    (["--baseline", "HEAD", "--steps", "-1"], "got 8, 2000, -1"),
])
def test_bad_arguments_are_refused_before_anything_runs(ab, capsys, argv: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        ab.main(argv)
    assert "--runs, --calls and --steps must be >= 1; " + message in capsys.readouterr().err


def test_the_readme_and_the_history_quote_the_record() -> None:
    """docs/predict-ab.json found every policy's roll-outs bit-equal; the README's paragraph on the
    AMD EPYC host quotes its command, revision and the swing-up + EID-LQR medians, and the
    nineteenth round of docs/speed-history.md the ranges of the medians and ratios and each
    agent's ratio."""
    record = json.loads((REPOSITORY / "docs" / "predict-ab.json").read_text())
    assert all(figures["same_rollouts"] for figures in record["policies"].values())
    assert len(record["policies"]) == 12 + 4 and record["runs"] == 8
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    swing_up = record["policies"]["swing-up (default) + EID-LQR"]
    assert f"`{record['command']}` at git {record['git']}" in readme
    after, before = statistics.median(swing_up["tree_us"]), statistics.median(swing_up["baseline_us"])
    assert f"swing-up + EID-LQR at {after:.1f} µs against {before:.1f} µs" in readme

    def medians(names: list[str], side: str) -> str:
        values = [statistics.median(record["policies"][name][side]) for name in names]
        return f"{min(values):.1f}-{max(values):.1f} µs"

    def ratios(names: list[str]) -> str:
        figures = [record["policies"][name] for name in names]
        values = [
            statistics.median([a / b for b, a in zip(figure["baseline_us"], figure["tree_us"])]) for figure in figures
        ]
        return f"{min(values):.3f}-{max(values):.3f}"

    history = " ".join((REPOSITORY / "docs" / "speed-history.md").read_text().split())
    swing_ups = [name for name in record["policies"] if name.startswith("swing-up")]
    assert f"from {medians(swing_ups, 'baseline_us')} to {medians(swing_ups, 'tree_us')}" in history
    assert f"(median ratios {ratios(swing_ups)} over its nine variants)" in history
    assert f"stayed where they were ({ratios(['PD', 'LQR', 'EID-LQR'])})" in history
    for name, label in (("PPO", "PPO"), ("SAC", "SAC"), ("PPO residual on EID-LQR", "PPO residual"),
                        ("PPO residual known to tuned EID-LQR's EID", "informed PPO residual")):
        assert f"{ratios([name]).split('-')[0]}x ({label})" in history, name
    assert f"`{record['command']}`" in history
    assert f"at git {record['git']} on that host" in history


def test_the_agent_cases_wrap_the_same_model_and_base(ab) -> None:  # type: ignore[no-untyped-def]
    """Each agent case's baseline side is an ``AgentPolicy`` of the given module around the tree
    side's model, base controller, scale, period and informed flag; with this tree's module on
    both sides the roll-outs are bit-equal."""
    import agents.control as control

    built = ab.agent_cases(control)
    assert list(built) == list(ab.AGENTS)
    env_id, build_tree, build_baseline = built["PPO residual known to tuned EID-LQR's EID"]
    env = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    tree, baseline = build_tree(env), build_baseline(env)
    assert baseline.agent is not None and baseline.informed_base and tree.informed_base
    assert (baseline.scale, baseline.period, baseline._gain) == (tree.scale, tree.period, tree._gain)
    assert type(baseline.base) is type(tree.base) and type(baseline) is control.AgentPolicy
    assert ab.same_rollouts(env_id, build_baseline, build_tree, steps=25, known_inputs=False)


def test_a_bad_revision_is_refused_before_anything_runs(ab, capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        ab.main(["--baseline", "no-such-revision-xyz"])
    error = capsys.readouterr().err
    assert "--baseline: expected a git revision of" in error and "got 'no-such-revision-xyz'" in error
