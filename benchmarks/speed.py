"""Env steps per second of rip_gym against Gymnasium's own envs, measured in the same run.

Single env: ``gym.make("rip_gym/RIPTrack-v1")`` (1 kHz, one RK4 step per env step) against
``gym.make("Pendulum-v1")``. Vector env: ``gym.make_vec("rip_gym/RIPTrack-v1", num_envs=N,
vectorization_mode="vector_entry_point")`` against Gymnasium's ``CartPoleVectorEnv`` at the same N.
Both sides step uniformly random actions and reset when an episode ends. Each measurement is
repeated, interleaving the envs, and the median is reported.

Usage::

    python benchmarks/speed.py [--seconds 1.0] [--repeats 5] [--num-envs 1024] [--json FILE]

The issue's floors: single >= 0.8x Pendulum-v1, vector >= 0.3x CartPole vector.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np

import rip_gym

FLOORS = {"single": 0.8, "vector": 0.3}


def single_env_rate(env_id: str, seconds: float, seed: int = 0) -> float:
    """Env steps per second of ``gym.make(env_id)`` stepping random actions."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(4096)]
    for action in actions[:1000]:  # warm-up (compilation, caches)
        if any(env.step(action)[2:4]):
            env.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def vector_env_rate(env_id: str, num_envs: int, seconds: float, seed: int = 0) -> float:
    """Sub-env steps per second of the native vector env (autoreset inside)."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    actions = [envs.action_space.sample() for _ in range(64)]
    for action in actions[:20]:
        envs.step(action)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in actions:
            envs.step(action)
        steps += len(actions)
    rate = steps * num_envs / (time.perf_counter() - start)
    envs.close()
    return rate



def git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="duration of one measurement [s]")
    parser.add_argument("--repeats", type=int, default=5, help="measurements per env (median)")
    parser.add_argument("--num-envs", type=int, default=1024, help="sub-envs of the vector envs")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.repeats < 1 or args.num_envs < 1:
        parser.error(
            f"--seconds must be > 0, --repeats >= 1 and --num-envs >= 1; got {args.seconds}, "
            f"{args.repeats}, {args.num_envs}"
        )

    rates: dict[str, list[float]] = {key: [] for key in ("rip", "pendulum", "rip_vec", "cartpole_vec")}
    for _ in range(args.repeats):  # interleaved, so drifts in machine load hit both sides
        rates["rip"].append(single_env_rate("rip_gym/RIPTrack-v1", args.seconds))
        rates["pendulum"].append(single_env_rate("Pendulum-v1", args.seconds))
        rates["rip_vec"].append(vector_env_rate("rip_gym/RIPTrack-v1", args.num_envs, args.seconds))
        rates["cartpole_vec"].append(vector_env_rate("CartPole-v1", args.num_envs, args.seconds))
    median = {key: statistics.median(values) for key, values in rates.items()}
    ratios = {
        "single": median["rip"] / median["pendulum"],
        "vector": median["rip_vec"] / median["cartpole_vec"],
    }

    print(f"rip_gym {rip_gym.__version__} @ {git_revision()}, Python {platform.python_version()},"
          f" numpy {np.__version__}, gymnasium {gym.__version__}, numba {numba.__version__},"
          f" {os.cpu_count()} CPUs, single-threaded")
    print(f"median of {args.repeats} x {args.seconds:g} s, random actions")
    print(f"{'env':<46}{'env steps/s':>14}")
    print(f"{'rip_gym/RIPTrack-v1 (gym.make)':<46}{median['rip']:>14,.0f}")
    print(f"{'Pendulum-v1 (gym.make)':<46}{median['pendulum']:>14,.0f}")
    print(f"{f'rip_gym/RIPTrack-v1 vector, N = {args.num_envs}':<46}{median['rip_vec']:>14,.0f}")
    print(f"{f'CartPole-v1 vector, N = {args.num_envs}':<46}{median['cartpole_vec']:>14,.0f}")
    failed = False
    for name, ratio in ratios.items():
        verdict = "ok" if ratio >= FLOORS[name] else "BELOW FLOOR"
        failed |= ratio < FLOORS[name]
        reference = "Pendulum-v1" if name == "single" else "CartPole vector"
        print(f"ratio {name}: {ratio:.2f}x {reference} (floor {FLOORS[name]}x) {verdict}")

    if args.json is not None:
        record = {
            "rates": median,
            "ratios": ratios,
            "floors": FLOORS,
            "config": vars(args) | {"json": str(args.json)},
            "git": git_revision(),
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=args.json.parent, delete=False, suffix=".tmp") as handle:
            json.dump(record, handle, indent=2)
        os.replace(handle.name, args.json)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
