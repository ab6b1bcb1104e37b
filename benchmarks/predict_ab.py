"""Paired A/B of the controllers' ``predict``: this working tree against another git revision.

``python benchmarks/predict_ab.py --baseline 878a56b`` exports ``baselines`` and ``agents`` at the
baseline revision (``git archive``) into a temporary directory as the packages
``baselines_baseline`` and ``agents_baseline`` (all use this tree's ``rip_gym``; the baseline's
``agents`` uses this tree's ``baselines``), and, for each policy of both (PD, LQR and EID-LQR on
``RIPTrack-v1``; the energy swing-up with each of them as its catch policy, with its default law,
without the margin's adaptation and with the rigid-arm conversion, on ``RIPSwingUp-v1``; and the
shipped agents of ``models/`` named in ``AGENTS``, as ``agents.control.AgentPolicy`` of each
revision around the same trained model and base controller, on ``RIPTrack-v1``):

* checks that the two give bit-equal actions and memories, step for step, on closed-loop
  roll-outs: a vector env of 24 episodes in each of the ``nominal``, ``uncertain`` and ``noisy``
  scenarios, each policy driving its own env, reset alike, with the same known-input volts on a
  third of the steps, episodes restarted by ``episode_start``; and on a single env, its
  observations one at a time;
* then times one ``predict`` on a single observation, its memory carried along (as
  ``benchmarks/speed.py`` does), in alternating runs of the two, so that the machine's drift hits
  both alike.

It prints each policy's median time of the two and the median ratio of the paired runs (this
tree / the baseline; below 1 is faster). With ``--json PATH`` it also writes the record,
atomically. Exit status 1 if any roll-out differs.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vector_step_ab import bit_equal, check_revision, export_baseline  # this script's folder is on sys.path

REPOSITORY = Path(__file__).resolve().parent.parent
BASELINE_PACKAGE = "baselines_baseline"
AGENTS_PACKAGE = "agents_baseline"
AGENTS = {
    "PPO": "ppo", "SAC": "sac", "PPO residual on EID-LQR": "residual_ppo",
    "PPO residual known to tuned EID-LQR's EID": "residual_ppo_informed",
}
"""Report name -> the shipped agent (a folder of ``models/``) of the A/B's agent cases."""
NUM_ENVS = 24
SCENARIOS = ("nominal", "uncertain", "noisy")
SWING_UP_LAWS = {"default": {}, "fixed margin": {"adapt_margin": False}, "rigid arm": {"linearize_arm": False}}


def cases(policies: Any) -> dict[str, tuple[str, Any]]:
    """Policy name -> (env id, ``build(env)``) for the ``policies`` module of either package."""
    catch = {"PD": "pd", "LQR": "lqr", "EID-LQR": "eid_lqr"}
    built: dict[str, tuple[str, Any]] = {
        "PD": ("rip_gym/RIPTrack-v1", policies.PDPolicy.from_env),
        "LQR": ("rip_gym/RIPTrack-v1", policies.LQRPolicy.from_env),
        "EID-LQR": ("rip_gym/RIPTrack-v1", policies.EIDLQRPolicy.from_env),
    }
    for catch_name, catch_key in catch.items():
        for law, options in SWING_UP_LAWS.items():
            def build(env: Any, catch_key: str = catch_key, options: dict = options) -> Any:
                return policies.EnergySwingUpPolicy.from_env(env, catch=catch_key, **options)
            built[f"swing-up ({law}) + {catch_name}"] = ("rip_gym/RIPSwingUp-v1", build)
    return built


def agent_cases(control: Any) -> dict[str, tuple[str, Any, Any]]:
    """Report name -> (env id, ``build(env)`` of this tree, ``build(env)`` of the baseline) for
    the agents of ``AGENTS``: this tree's ``agents.models.agent_policy`` of the loaded model, and
    the baseline's ``AgentPolicy`` (``control``: its ``agents.control``) around the same model,
    base controller, scale, period and voltage limit."""
    from agents.models import agent_policy, load_agent

    built: dict[str, tuple[str, Any, Any]] = {}
    for label, folder in AGENTS.items():
        model, config, _ = load_agent(REPOSITORY / "models" / folder)

        def build_tree(env: Any, model: Any = model, config: Any = config) -> Any:
            return agent_policy(model, config, env)

        def build_baseline(env: Any, build_tree: Any = build_tree) -> Any:
            policy = build_tree(env)
            voltage_limit = float(env.unwrapped.config.params.voltage_limit)
            return control.AgentPolicy(
                policy.agent, policy.base, policy.scale, voltage_limit, policy.period,
                informed_base=policy.informed_base,
            )

        built[label] = ("rip_gym/RIPTrack-v1", build_tree, build_baseline)
    return built


def _same_step(a: tuple[np.ndarray, Any], b: tuple[np.ndarray, Any]) -> bool:
    """Whether two ``predict`` results are bit-equal: actions and memories (None for PD's)."""
    memories = (a[1] is None and b[1] is None) or (
        a[1] is not None and b[1] is not None and bit_equal(a[1], b[1])
    )
    return bit_equal(a[0], b[0]) and memories


def same_rollouts(env_id: str, build_baseline: Any, build_tree: Any, steps: int, known_inputs: bool = True) -> bool:
    """Whether the two policies give bit-equal actions and memories on the roll-outs of the
    module docstring (``steps`` per vector env, and as many on a single env); ``known_inputs``:
    whether ``predict`` takes them (the agents' does not)."""
    same = True
    for scenario in SCENARIOS:
        envs = [
            gym.make_vec(env_id, num_envs=NUM_ENVS, vectorization_mode="vector_entry_point", scenario=scenario)
            for _ in range(2)
        ]
        policies = [build_baseline(envs[0]), build_tree(envs[1])]
        observations = [env.reset(seed=7)[0] for env in envs]
        states: list[Any] = [None, None]
        starts: list[Any] = [None, None]
        rng = np.random.default_rng(3)
        for step in range(steps):
            known = {"known_input": rng.normal(0.0, 0.5, NUM_ENVS)} if known_inputs and step % 3 == 0 else {}
            results = [
                policy.predict(observation, state, start, **known)
                for policy, observation, state, start in zip(policies, observations, states, starts)
            ]
            same &= _same_step(results[0], results[1])
            states = [result[1] for result in results]
            for k, (env, result) in enumerate(zip(envs, results)):
                observations[k], _, terminated, truncated, _ = env.step(result[0])
                starts[k] = terminated | truncated
    single = [gym.make(env_id, scenario="uncertain") for _ in range(2)]
    policies = [build_baseline(single[0]), build_tree(single[1])]
    observations = [env.reset(seed=11)[0] for env in single]
    states = [None, None]
    for _ in range(steps):
        results = [
            policy.predict(observation, state) for policy, observation, state in zip(policies, observations, states)
        ]
        same &= _same_step(results[0], results[1])
        states = [result[1] for result in results]
        for k, (env, result) in enumerate(zip(single, results)):
            observations[k], _, terminated, truncated, _ = env.step(result[0])
            if terminated or truncated:
                observations[k], states[k] = env.reset()[0], None
    return bool(same)


def timed_runs(env_id: str, build_baseline: Any, build_tree: Any, runs: int, calls: int) -> dict[str, list[float]]:
    """Alternating runs of one scalar ``predict`` of each (``speed._median_step_seconds``: from the
    policy's fresh memory, carried along), on the observation of a single env after its reset
    (hanging, for the swing-up: its swinging phase) [us per call]."""
    from speed import _median_step_seconds

    env = gym.make(env_id, scenario="nominal")
    observation, _ = env.reset(seed=0)
    policies = {"baseline": build_baseline(env), "tree": build_tree(env)}
    times: dict[str, list[float]] = {"baseline": [], "tree": []}
    for _ in range(runs):
        for name, policy in policies.items():
            times[name].append(_median_step_seconds(policy, observation, calls, 1) * 1e6)
    return times


def render(record: dict[str, Any]) -> str:
    """The report of a record of :func:`main`: per policy, whether its roll-outs were bit-equal,
    the median time of each and the median ratio of the paired runs with their range."""
    baseline = record["baseline"]
    lines = [f"scalar predict [us], median of {record['runs']} alternating runs of {record['calls']} calls each"]
    for name, figures in record["policies"].items():
        ratios = [after / before for before, after in zip(figures["baseline_us"], figures["tree_us"])]
        before, after = statistics.median(figures["baseline_us"]), statistics.median(figures["tree_us"])
        lines.append(
            f"{name}: bit-equal roll-outs {figures['same_rollouts']}; {baseline} {before:.1f} us, this tree "
            f"{after:.1f} us, ratio {statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="git revision to compare against")
    parser.add_argument("--runs", type=int, default=8, help="alternating timed runs of each")
    parser.add_argument("--calls", type=int, default=2000, help="predict calls per timed run")
    parser.add_argument("--steps", type=int, default=6000, help="steps of each checked roll-out")
    parser.add_argument("--json", type=Path, default=None, help="also write the record (times per run) here")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.calls < 1 or args.steps < 1:
        parser.error(f"--runs, --calls and --steps must be >= 1; got {args.runs}, {args.calls}, {args.steps}")
    check_revision(parser, args.baseline)
    sys.path.insert(0, str(REPOSITORY))
    import rip_gym  # noqa: F401  (registers the envs)

    import torch

    torch.set_num_threads(1)  # as experiments.common.map_jobs runs it
    figures: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as directory:
        export_baseline(args.baseline, Path(directory), "baselines", BASELINE_PACKAGE)
        export_baseline(args.baseline, Path(directory), "agents", AGENTS_PACKAGE)
        sys.path.insert(0, directory)
        tree = cases(importlib.import_module("baselines.policies"))
        baseline = cases(importlib.import_module(f"{BASELINE_PACKAGE}.policies"))
        pairs = {name: (env_id, baseline[name][1], build_tree, True) for name, (env_id, build_tree) in tree.items()}
        for name, (env_id, build_tree, build_baseline) in agent_cases(
            importlib.import_module(f"{AGENTS_PACKAGE}.control")
        ).items():
            pairs[name] = (env_id, build_baseline, build_tree, False)
        for name, (env_id, build_baseline, build_tree, known_inputs) in pairs.items():
            same = same_rollouts(env_id, build_baseline, build_tree, args.steps, known_inputs)
            times = timed_runs(env_id, build_baseline, build_tree, args.runs, args.calls)
            figures[name] = {"same_rollouts": same, "baseline_us": times["baseline"], "tree_us": times["tree"]}
    from speed import provenance, publish

    record = {
        "baseline": args.baseline, "runs": args.runs, "calls": args.calls, "steps": args.steps,
        "policies": figures, **provenance("predict_ab.py", argv),
    }
    publish(record, render, args.json)
    return 0 if all(figure["same_rollouts"] for figure in figures.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
