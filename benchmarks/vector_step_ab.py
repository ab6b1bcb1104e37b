"""Paired A/B of the native vector env's step: this working tree against another git revision.

``python benchmarks/vector_step_ab.py --baseline 8f46b11`` exports ``rip_gym`` at the baseline
revision (``git archive``) into a temporary directory as the package ``rip_gym_baseline``, builds
both vector envs (``RIPTrack`` with the ``nominal`` scenario, N sub-envs, random actions, episodes
ending and resetting at their steady rate) in this one process, checks that they produce the same
steps bit for bit, and then times them in alternating short runs, so that the machine's drift
hits both alike. It prints each run's time per env step, the median ratio (this tree / the
baseline; below 1 is faster) and the ratio of the two fastest runs (on a busy host, the runs least
slowed by other work). One process and alternation make it far less noisy than comparing
two runs of ``benchmarks/speed.py``. With ``--single`` it does the same for the single env
(``RIPTrackEnv`` in the ``TimeLimit`` that ``gym.make`` adds; its other wrappers are the same code
in both): its time per step. With ``--json PATH`` it also writes the record (each run's times, the
revisions, LLVM's CPU and the library's LLVM options), atomically.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

REPOSITORY = Path(__file__).resolve().parent.parent
BASELINE_PACKAGE = "rip_gym_baseline"


def check_revision(parser: argparse.ArgumentParser, revision: str) -> None:
    """Exit through ``parser.error`` unless ``revision`` names a commit of this repository (before
    anything is exported or run)."""
    found = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{revision}^{{commit}}"], cwd=REPOSITORY,
                           capture_output=True, text=True)
    if found.returncode != 0:
        parser.error(f"--baseline: expected a git revision of {REPOSITORY}, got {revision!r}")


def export_baseline(revision: str, directory: Path, package: str = "rip_gym", name: str = BASELINE_PACKAGE) -> None:
    """The package ``package`` at ``revision`` as the package ``name`` under ``directory``."""
    archive = subprocess.run(
        ["git", "archive", revision, package], cwd=REPOSITORY, check=True, capture_output=True
    ).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        if hasattr(tarfile, "data_filter"):  # Python >= 3.10.12
            tar.extractall(directory, filter="data")
        else:
            tar.extractall(directory)  # our own repository's archive
    rename_package(directory, name, package)


def rename_package(directory: Path, name: str, package: str = "rip_gym") -> Path:
    """The copy of ``package`` in ``directory`` renamed ``name``, its imports of itself included,
    so that it imports beside the real one; returns its folder."""
    folder = directory / name
    (directory / package).rename(folder)
    for source in folder.rglob("*.py"):
        text = source.read_text()
        text = re.sub(rf"\b{package}\b(?=[.:\s])", name, text)
        source.write_text(text)
    return folder


def make(vector_class: Any, num_envs: int) -> Any:
    """A ``vector_class`` env of ``num_envs`` sub-envs in the ``nominal`` scenario, episodes of up
    to 20 s (also :class:`SingleAsBatch`, with ``num_envs`` 1)."""
    return vector_class(num_envs=num_envs, max_episode_steps=20_000, scenario="nominal")


def warm_env(vector_class: Any, num_envs: int, seed: int) -> tuple[Any, list[np.ndarray]]:
    """A vector env after 1,000 steps of random actions, and its 64 actions."""
    env = make(vector_class, num_envs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = [rng.uniform(-1.0, 1.0, (num_envs, 1)).astype(np.float32) for _ in range(64)]
    for k in range(1000):
        env.step(actions[k % len(actions)])
    return env, actions


class SingleAsBatch:
    """The single env ``env_class(**options)`` in a ``TimeLimit``, with the vector env's calls:
    built with ``num_envs`` 1, actions (1, 1), a new episode (seed-free reset) after one ends, so
    that episodes end and reset at their steady rate; ``step`` returns the vector env's tuple, a
    batch of one."""

    def __init__(self, env_class: Any, num_envs: int, max_episode_steps: int, **options: Any) -> None:
        if num_envs != 1:
            raise ValueError(f"num_envs: expected 1 for the single env, got {num_envs!r}")
        self.num_envs = 1
        self.env = gym.wrappers.TimeLimit(env_class(**options), max_episode_steps)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict]:
        observation, info = self.env.reset(seed=seed)
        return observation[None], info

    def step(self, action: np.ndarray) -> tuple[Any, ...]:
        observation, reward, terminated, truncated, info = self.env.step(action[0])
        if terminated or truncated:
            self.env.reset()
        return observation[None], np.array([reward]), np.array([terminated]), np.array([truncated]), info


def bit_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, dtype and bytes (unlike ``np.array_equal``, -0.0 differs from 0.0 and a NaN
    equals itself)."""
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def same_steps(baseline_class: Any, tree_class: Any, num_envs: int, steps: int = 300) -> bool:
    """Whether both envs, reset alike, give bit-equal observations, rewards, flags and states."""
    baseline, tree = make(baseline_class, num_envs), make(tree_class, num_envs)
    same = bit_equal(baseline.reset(seed=5)[0], tree.reset(seed=5)[0])
    rng = np.random.default_rng(1)
    for _ in range(steps):
        action = rng.uniform(-1.5, 1.5, (num_envs, 1)).astype(np.float32)
        a, b = baseline.step(action), tree.step(action)
        same &= all(bit_equal(x, y) for x, y in zip(a[:4], b[:4]))
        same &= bit_equal(a[4]["state"], b[4]["state"])
    return bool(same)


def ns_per_env_step(env: Any, actions: list[np.ndarray], seconds: float) -> float:
    """Wall time per env step [ns] of stepping ``actions`` over and over for about ``seconds``."""
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions:
            env.step(action)
        steps += len(actions)
    return (time.perf_counter() - start) / steps / env.num_envs * 1e9


def render(record: dict[str, Any]) -> str:
    """The report of a record of :func:`main`: each run's times, the median ratio and the fastest runs'."""
    baseline, n = record["baseline"], record["num_envs"]
    runs = list(zip(record["baseline_ns"], record["tree_ns"]))
    ratios = [after / before for before, after in runs]
    lines = [f"bit-equal steps: {record['same_steps']}"]
    for (before, after), ratio in zip(runs, ratios):
        lines.append(f"{baseline}: {before:.1f} ns  this tree: {after:.1f} ns  ratio {ratio:.3f}")
    lines.append(
        f"median ratio (this tree / {baseline}) over {len(ratios)} alternating runs, N = {n}: "
        f"{statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})"
    )
    # on a busy host the fastest run of each is the one least slowed by others
    fastest_before, fastest_after = min(record["baseline_ns"]), min(record["tree_ns"])
    lines.append(
        f"fastest runs: {baseline} {fastest_before:.1f} ns, this tree {fastest_after:.1f} ns, ratio "
        f"{fastest_after / fastest_before:.3f}"
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="git revision to compare against")
    parser.add_argument("--num-envs", type=int, default=1024, help="sub-envs N")
    parser.add_argument("--runs", type=int, default=8, help="alternating runs of each")
    parser.add_argument("--seconds", type=float, default=0.5, help="duration of one run [s]")
    parser.add_argument("--single", action="store_true", help="the single env instead (N = 1)")
    parser.add_argument("--json", type=Path, default=None, help="also write the record (times per run) here")
    args = parser.parse_args(argv)
    if args.num_envs < 1 or args.runs < 1 or args.seconds <= 0:
        parser.error(
            f"--num-envs and --runs must be >= 1 and --seconds > 0; got {args.num_envs}, {args.runs}, "
            f"{args.seconds}"
        )
    check_revision(parser, args.baseline)
    sys.path.insert(0, str(REPOSITORY))
    with tempfile.TemporaryDirectory() as directory:
        export_baseline(args.baseline, Path(directory))
        sys.path.insert(0, directory)
        # this tree first: it registers the env ids, which the baseline's import then leaves alone
        tree_class = importlib.import_module("rip_gym.vector").RIPTrackVectorEnv
        baseline_class = importlib.import_module(f"{BASELINE_PACKAGE}.vector").RIPTrackVectorEnv
        if args.single:
            args.num_envs = 1
            tree_class = functools.partial(SingleAsBatch, importlib.import_module("rip_gym.env").RIPTrackEnv)
            baseline_class = functools.partial(
                SingleAsBatch, importlib.import_module(f"{BASELINE_PACKAGE}.env").RIPTrackEnv
            )
        same = same_steps(baseline_class, tree_class, args.num_envs)
        baseline, tree = warm_env(baseline_class, args.num_envs, 0), warm_env(tree_class, args.num_envs, 0)
        befores, afters = [], []
        for _ in range(args.runs):
            befores.append(ns_per_env_step(*baseline, args.seconds))
            afters.append(ns_per_env_step(*tree, args.seconds))
    from speed import provenance, publish  # benchmarks/ is on sys.path when this script runs

    from rip_gym._compile import library_llvm_options, library_vector_width

    record = {
        "baseline": args.baseline, "num_envs": args.num_envs, "single": args.single, "same_steps": same,
        "baseline_ns": befores, "tree_ns": afters,
        **provenance("vector_step_ab.py", argv, library_llvm_options=list(library_llvm_options()),
                     library_vector_width=library_vector_width()),
    }
    publish(record, render, args.json)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
