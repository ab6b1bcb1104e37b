"""Paired A/B of the plant table's row length: rows in distinct L1 sets against rows 4 kB apart.

The native vector env keeps its plant table (``rip_gym._transition.coefficient_table``) in rows of
``row_length(N)`` elements, so that the RK4 loop's 12 rows fall in different sets of the L1 cache;
rows of exactly N elements are a multiple of 4 kB apart for N = 1024 or 8192, and all fall in one.
``python benchmarks/table_rows_ab.py --num-envs 8192`` measures what that is worth with one compiled
copy of the code, so that only the table's layout differs (``vector_step_ab.py`` compares two
compiled copies, which differ by about 5 % with identical code). Two vector envs (``RIPTrack``, the
``nominal`` scenario, random actions, episodes ending and resetting at their steady rate) are
warmed up alike; one then gets a copy of its table in rows of N elements. It checks that both
step bit for bit alike, then times in alternating short runs:

* ``physics``: the compiled physics (``_advance``: amplifier, RK4, encoders, velocity filter) alone
  on a copy of the warm state, called over and over;
* ``step``: the whole vector-env step.

It prints each part's median ratio (rows in distinct sets / rows of N; below 1 is faster) with its
range, and with ``--json PATH`` writes the record (each run's times), atomically.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))

import speed  # noqa: E402
from vector_step_ab import bit_equal, make, ns_per_env_step, warm_env  # noqa: E402

from rip_gym import _transition as tr  # noqa: E402
from rip_gym.vector import RIPTrackVectorEnv  # noqa: E402

PARTS = ("physics", "step")


def with_rows_of_n(env: Any) -> Any:
    """``env`` with a copy of its plant table in rows of exactly ``num_envs`` elements."""
    env._coefficients = np.ascontiguousarray(env._coefficients[:, : env.num_envs])
    return env


def same_steps(num_envs: int, steps: int = 300) -> bool:
    """Whether two envs, reset alike, one of them with rows of N, give bit-equal steps and states."""
    distinct, flat = make(RIPTrackVectorEnv, num_envs), make(RIPTrackVectorEnv, num_envs)
    same = bit_equal(distinct.reset(seed=5)[0], with_rows_of_n(flat).reset(seed=5)[0])
    rng = np.random.default_rng(1)
    for _ in range(steps):
        action = rng.uniform(-1.5, 1.5, (num_envs, 1)).astype(np.float32)
        a, b = distinct.step(action), flat.step(action)
        same &= all(bit_equal(x, y) for x, y in zip(a[:4], b[:4]))
        same &= bit_equal(a[4]["state"], b[4]["state"])
    return bool(same)


def physics_call(env: Any) -> Any:
    """One call of the compiled physics on a copy of ``env``'s state (its own table), repeatable."""
    inputs = speed.transition_inputs(env)
    inputs["commands"][tr.COMMAND_VOLTAGE] = np.random.default_rng(2).uniform(-5.0, 5.0, env.num_envs)
    arguments = (*inputs.values(), np.empty((2, env.num_envs)))
    return lambda: tr._advance(*arguments)


def render(record: dict[str, Any]) -> str:
    """The report: per part, each run's times, the median ratio and its range."""
    lines = [f"git {record['git']}, N = {record['num_envs']}, steps bit-equal: {record['same_steps']}"]
    for part in PARTS:
        distinct, flat = record[part]["distinct_ns"], record[part]["rows_of_n_ns"]
        ratios = [a / b for a, b in zip(distinct, flat)]
        lines.append(
            f"{part}: median ratio (rows in distinct sets / rows of N) over {len(ratios)} alternating runs "
            f"{statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f}); medians "
            f"{statistics.median(distinct):.1f} and {statistics.median(flat):.1f} ns per env step"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=8192, help="sub-envs N (more than 8: the chunk loops)")
    parser.add_argument("--runs", type=int, default=30, help="alternating runs of each part")
    parser.add_argument("--seconds", type=float, default=0.5, help="duration of one run of the step [s]")
    parser.add_argument("--json", type=Path, default=None, help="also write the record (times per run) here")
    args = parser.parse_args(argv)
    if args.num_envs <= tr._FEW or args.runs < 1 or args.seconds <= 0:
        parser.error(
            f"--num-envs must be > {tr._FEW}, --runs >= 1 and --seconds > 0; got {args.num_envs}, {args.runs}, "
            f"{args.seconds}"
        )
    same = same_steps(args.num_envs)
    distinct, actions = warm_env(RIPTrackVectorEnv, args.num_envs, 0)
    flat = with_rows_of_n(warm_env(RIPTrackVectorEnv, args.num_envs, 0)[0])
    calls = {"distinct": physics_call(distinct), "rows_of_n": physics_call(flat)}
    record: dict[str, Any] = {"num_envs": args.num_envs, "same_steps": same,
                              "row_length": int(distinct._coefficients.shape[1])}
    times: dict[str, dict[str, list[float]]] = {part: {"distinct_ns": [], "rows_of_n_ns": []} for part in PARTS}
    for _ in range(args.runs):
        for side, env in (("distinct", distinct), ("rows_of_n", flat)):
            seconds = speed._best_seconds_per_call(calls[side], 20, 3)
            times["physics"][f"{side}_ns"].append(seconds / args.num_envs * 1e9)
            times["step"][f"{side}_ns"].append(ns_per_env_step(env, actions, args.seconds))
    record.update(times)
    record.update(speed.provenance("table_rows_ab.py", argv))
    speed.publish(record, render, args.json)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
