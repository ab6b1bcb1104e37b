"""Where the compiled transition's time goes: copies of it with one loop left out, timed beside it.

``python benchmarks/ablations.py`` copies this working tree's ``rip_gym`` once per variant (as the
package ``rip_gym_ablation_<k>``, the way ``vector_step_ab.py`` exports its baseline), each with
one edit to ``_transition.py``: most make one loop over a chunk's episodes run no iteration, two
leave columns of ``out`` unwritten, three set another number of episodes per chunk. Two more, run
only when named (``LAYOUT_VARIANTS``), store ``out`` (and the observations) column by column, as a
structure-of-arrays layout would. An unchanged copy is the reference. In one process it times the
transition (``step_batch``), its physics (``_advance``) and its outputs (``_finish_all``) of every
copy on the same state of N episodes (a native vector env of the ``nominal`` scenario, seeded, after
1,000 steps of random actions, as ``speed.py``'s split of the step, with zero commands), in rounds
that take the copies in turn, so that a slow spell of the host hits them alike; each figure is the
fastest round's.

What a loop costs is the reference's time less the variant's. That is an estimate, not a
measurement of the loop alone: a loop that runs no iteration leaves the chunk's columns as it found
them (what follows then computes on other values), and the compiler may drop work whose only reader
was that loop. Compiling the copies takes about half a minute each; a run with every variant about
eleven minutes.

Usage::

    python benchmarks/ablations.py [--num-envs 8192] [--rounds 15] [--calls 100]
        [--variants RK4 store ...] [--json docs/ablations.json]
    python benchmarks/ablations.py --variants store "out stored by columns" \\
        "out and observations stored by columns" --json docs/ablations-store-layout.json
"""

from __future__ import annotations

import argparse
import importlib
import math
import shutil
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

REPOSITORY = Path(__file__).resolve().parent.parent
TRANSITION = "_transition.py"
PARTS = ("physics", "outputs", "transition")
REFERENCE = "none (unchanged)"
_LOOP = "for k in range(m):"
_CHUNK_LINE = "_CHUNK = {}  # episodes per chunk of the batch-first loops"
SEED = 0  # of the warm state's env and its random actions


@dataclass(frozen=True)
class Variant:
    """One edit of ``rip_gym/_transition.py``: ``anchor``, found exactly once, replaced by
    ``replacement``.

    Attributes
    ----------
    name : str
        What the variant leaves out.
    part : str
        The part of the transition the edit is in: ``"physics"``, ``"outputs"`` or, for an edit
        of both, ``"transition"``.
    anchor : str
        Text of the module, indentation included.
    replacement : str
        What takes its place.
    """

    name: str
    part: str
    anchor: str
    replacement: str

    def apply(self, source: str) -> str:
        """``source`` with the edit; ValueError if the anchor is not found exactly once."""
        found = source.count(self.anchor)
        if found != 1:
            raise ValueError(
                f"variant {self.name!r}: expected its anchor once in {TRANSITION}, found it {found} times "
                f"(anchor: {self.anchor!r})"
            )
        return source.replace(self.anchor, self.replacement)


def loop_left_out(name: str, part: str, anchor: str) -> Variant:
    """The variant whose loop, ``anchor`` (its ``for k in range(m):`` line and the start of its
    body), runs no iteration."""
    if _LOOP not in anchor.splitlines()[0]:
        raise ValueError(f"anchor: expected its first line to hold {_LOOP!r}, got {anchor.splitlines()[0]!r}")
    return Variant(name, part, anchor, anchor.replace(_LOOP, "for k in range(0):", 1))


_STORE_LOOP = (  # the store loop of _finish_chunk
    "    for k in range(m):\n        i = k if every_episode else rows[k]\n        _store_outputs(\n"
    "            i, states, estimator, seen, episode, observations, out, t0[k], voltages[k], theta_d[k], "
    "omega_d[k],\n"
    "            accel_d[k], error_theta[k], error_alpha[k], sin_seen[k], cos_seen[k],\n        )\n"
)


VARIANTS = (
    loop_left_out("state load", "physics", "    for k in range(m):\n        th[k], al[k] = flat_states[4 * k]"),
    loop_left_out(
        "estimator load", "physics",
        "    for k in range(m):\n        theta_measured[k], alpha_measured[k] = flat_estimator[4 * k]",
    ),
    loop_left_out("amplifier", "physics", "    for k in range(m):\n        volts[k] = _amplifier("),
    loop_left_out("encoder counts", "physics", "    for k in range(m):\n        counts_per_radian[k] = "),
    loop_left_out("RK4", "physics", "            for k in range(m):\n                c = ("),
    loop_left_out(
        "encoders and filter (noiseless)", "physics",
        "            for k in range(m):\n                _sample(k, th[k], al[k], counts_per_radian,",
    ),
    loop_left_out("finiteness test", "physics", "    for k in range(m):\n        finite = _all_finite("),
    loop_left_out(
        "step count", "physics", "    for k in range(m):\n        flat_episode[2 * k + EPISODE_STEPS] += 1.0"
    ),
    loop_left_out(
        "state commit", "physics", "        for k in range(m):\n            flat_states[4 * k], flat_states[4 * k + 1]"
    ),
    loop_left_out(
        "estimator commit", "physics",
        "        for k in range(m):\n            flat_estimator[4 * k], flat_estimator[4 * k + 1] = theta_measured[k]",
    ),
    loop_left_out(
        "load", "outputs",
        "    for k in range(m):\n        i = k if every_episode else rows[k]\n        th[k], al[k] = states[i, 0]",
    ),
    loop_left_out("catch and phase", "outputs", "    for k in range(m):\n        time, start = _tracking_start("),
    loop_left_out(
        "reference sine and cosine", "outputs", "    for k in range(m):\n        sin_phase[k], cos_phase[k] = _sincos("
    ),
    loop_left_out(
        "observed angle's sine and cosine", "outputs",
        "    for k in range(m):\n        sin_seen[k], cos_seen[k] = _sincos(",
    ),
    loop_left_out(
        "reference, errors, reward, termination", "outputs",
        "    for k in range(m):\n        theta_d[k], omega_d[k], accel_d[k], error_theta[k]",
    ),
    loop_left_out("store", "outputs", _STORE_LOOP),
    Variant(
        "out's state and measurement columns", "outputs",
        "    out[i, 0], out[i, 1], out[i, 2], out[i, 3] = states[i, 0], states[i, 1], states[i, 2], states[i, 3]\n"
        "    out[i, 4], out[i, 5] = estimator[i, 0], estimator[i, 1]\n",
        "",
    ),
    *(
        Variant(f"chunks of {size} episodes, not 512", "transition", _CHUNK_LINE.format(512), _CHUNK_LINE.format(size))
        for size in (128, 256, 1024)
    ),
)


RETIRED_VARIANTS = {
    "out's reward, termination, physics-error and tracking-start columns": (
        "those columns are no longer in out (the step's ends and the episode table hold them)"
    ),
}
"""Variants of earlier revisions of this script that no longer apply to the code, with why: a record
made before (docs/ablations.json) still has them."""


# What _store_outputs writes to each column of out and of the observations, episode k of the chunk.
OUT_COLUMNS = (
    "states[k, 0]", "states[k, 1]", "states[k, 2]", "states[k, 3]", "estimator[k, 0]",
    "estimator[k, 1]", "voltages[k]", "theta_d[k]", "omega_d[k]", "accel_d[k]", "error_theta[k]",
    "error_alpha[k]",
)
OBSERVATION_COLUMNS = (
    "seen[k, 0]", "sin_seen[k]", "cos_seen[k]", "seen[k, 2]", "seen[k, 3]", "theta_d[k]",
    "omega_d[k]", "accel_d[k]",
)


def stored_by_columns(name: str, observations: bool) -> Variant:
    """The variant whose store loop, for a chunk of every episode, stores each column of ``out``
    (and, if ``observations``, of the observations) in a loop of its own, into the chunk's rows
    taken as a table of one row per column: the layout of a structure-of-arrays ``out``, with
    contiguous stores the compiler vectorizes. The same values and bytes are written, but they
    land transposed, so only the copy's timing means anything."""
    loop = "        for k in range(m):\n"
    body = "    if every_episode:\n"
    body += "        by_columns = out.reshape((OUT_SIZE * m,)).reshape((OUT_SIZE, m))\n"
    body += loop + "            episode[k, EPISODE_TRACKING_START] = t0[k]\n"
    body += "".join(
        f"{loop}            by_columns[{j}, k] = {value}\n" for j, value in enumerate(OUT_COLUMNS)
    )
    if observations:
        body += "        observed = observations.reshape((OBSERVATION_SIZE * m,))"
        body += ".reshape((OBSERVATION_SIZE, m))\n"
        body += "".join(
            f"{loop}            observed[{j}, k] = {value}\n"
            for j, value in enumerate(OBSERVATION_COLUMNS)
        )
    else:
        body += loop + "".join(
            f"            observations[k, {j}] = {value}\n"
            for j, value in enumerate(OBSERVATION_COLUMNS)
        )
    indexed = textwrap.indent(_STORE_LOOP, "    ")  # chunks of indexed episodes: the loop as it is
    return Variant(name, "outputs", _STORE_LOOP, body + "    else:\n" + indexed)


LAYOUT_VARIANTS = (
    stored_by_columns("out stored by columns", observations=False),
    stored_by_columns("out and observations stored by columns", observations=True),
)
"""Variants that store the outputs in another layout rather than leave a loop out; run only when
named (``--variants``), beside ``store``, which leaves the store loop out."""


def select(names: Sequence[str] | None) -> list[Variant]:
    """The variants named (all of :data:`VARIANTS` if None); ValueError naming an unknown one and
    the known."""
    if names is None:
        return list(VARIANTS)
    known = {variant.name: variant for variant in (*VARIANTS, *LAYOUT_VARIANTS)}
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"variants: expected names among {sorted(known)}, got unknown {unknown}")
    return [known[name] for name in names]


def export_variant(variant: Variant | None, directory: Path, package: str) -> Path:
    """This working tree's ``rip_gym`` with ``variant``'s edit (none: unchanged) as the package
    ``package`` under ``directory``; returns its folder."""
    import vector_step_ab  # this script's folder is the first entry of sys.path

    shutil.copytree(REPOSITORY / "rip_gym", directory / "rip_gym",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    if variant is not None:
        module = directory / "rip_gym" / TRANSITION
        module.write_text(variant.apply(module.read_text()))
    return vector_step_ab.rename_package(directory, package)


def warm_state(num_envs: int, seed: int = SEED) -> dict[str, np.ndarray]:
    """The inputs of ``step_batch`` at the state of a warm vector env (``speed._warm_vector_env``:
    ``nominal``, reset with ``seed``, 1,000 steps of random actions drawn with it), with zero
    commands (``speed.transition_inputs``)."""
    import speed

    envs, _ = speed._warm_vector_env(speed.ENV_ID, num_envs, seed, scenario=speed.SCENARIO)
    return speed.transition_inputs(envs.unwrapped)


class Subject:
    """One copy of the transition with its own arrays, restored to the warm state before each
    timed run."""

    def __init__(self, transition: ModuleType, state: dict[str, np.ndarray]) -> None:
        import speed

        self.state = state
        self.arrays = {name: value.copy() for name, value in state.items()}
        self.parts, self.written = speed.transition_parts(transition, self.arrays)

    def restore(self) -> None:
        for name in ("states", "estimator", "episode"):
            np.copyto(self.arrays[name], self.state[name])

    def call(self, part: str) -> Callable[[], None]:
        """The call that runs ``part`` of the transition once."""
        if part not in self.parts:
            raise ValueError(f"part: expected one of {PARTS}, got {part!r}")
        return self.parts[part]


def time_subjects(subjects: dict[str, Subject], calls: int, rounds: int) -> dict[str, dict[str, float]]:
    """The fastest round's time per env step [ns] of each part of each subject: in every round each
    subject in turn, each part from the warm state, round r starting with the r-th subject (so that
    none is always first, or always after the same one)."""
    best = {name: dict.fromkeys(PARTS, math.inf) for name in subjects}
    names = list(subjects)
    for r in range(rounds):
        for name in names[r % len(names):] + names[: r % len(names)]:
            subject = subjects[name]
            for part in PARTS:
                call = subject.call(part)
                subject.restore()
                start = time.perf_counter()
                for _ in range(calls):
                    call()
                seconds = (time.perf_counter() - start) / calls
                best[name][part] = min(best[name][part], seconds / subject.arrays["states"].shape[0] * 1e9)
    return best


def savings(record: dict[str, Any], part: str = "transition") -> dict[str, float]:
    """What each variant saved [ns per env step]: the reference's time of ``part`` less the
    variant's."""
    figures = record["figures"]
    return {name: figures[REFERENCE][part] - figures[name][part] for name in record["parts"]}


def untouched_spread(record: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """For the physics and the outputs, the lowest and highest time of that part among the
    variants whose edit is in the other one, which leaves it as it is: the run's noise, to set
    beside the reference's time of it (parts without such variants are left out)."""
    spread = {}
    for part, other in (("physics", "outputs"), ("outputs", "physics")):
        times = [record["figures"][name][part] for name, edited in record["parts"].items() if edited == other]
        if times:
            spread[part] = (min(times), max(times))
    return spread


def markdown(record: dict[str, Any]) -> str:
    """The record's table: each variant's times and what leaving its loop out saved."""
    figures, parts = record["figures"], record["parts"]
    reference = figures[REFERENCE]
    config = record["config"]
    lines = [
        f"Transition of N = {config['num_envs']} episodes (`{config['scenario']}`), ns per env step, fastest of "
        f"{config['rounds']} rounds of {config['calls']} calls (git {record['git']}):",
        "",
        "| variant (left out, or changed) | in | physics | outputs | transition | saved (its part) "
        "| saved (transition) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    saved_transition = savings(record)
    for name, times in figures.items():
        part = parts.get(name)
        saved_part = "" if part is None else f"{reference[part] - times[part]:.1f}"
        saved = "" if part is None else f"{saved_transition[name]:.1f}"
        lines.append(
            f"| {name} | {part or ''} | {times['physics']:.1f} | {times['outputs']:.1f} | {times['transition']:.1f} "
            f"| {saved_part} | {saved} |"
        )
    other = {"physics": "outputs", "outputs": "physics"}
    noise = [
        f"the {part} of the variants that change the {other[part]} took {low:.1f}-{high:.1f} ns against the "
        f"reference's {reference[part]:.1f}"
        for part, (low, high) in untouched_spread(record).items()
    ]
    if noise:
        lines += ["", "The run's noise: " + "; ".join(noise) + "."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=8192, help="episodes N")
    parser.add_argument("--rounds", type=int, default=15, help="rounds over every copy (the fastest counts)")
    parser.add_argument("--calls", type=int, default=100, help="calls per timed run")
    parser.add_argument(
        "--variants", nargs="+", default=None,
        help="only these (names as in VARIANTS or LAYOUT_VARIANTS)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the record here")
    args = parser.parse_args(argv)
    if args.num_envs < 1 or args.rounds < 1 or args.calls < 1:
        parser.error(f"--num-envs, --rounds and --calls must be >= 1; got {args.num_envs}, {args.rounds}, {args.calls}")
    try:
        variants = select(args.variants)
    except ValueError as error:
        parser.error(str(error))
    sys.path.insert(0, str(REPOSITORY))
    import speed

    state = warm_state(args.num_envs)
    subjects: dict[str, Subject] = {}
    with tempfile.TemporaryDirectory() as directory:
        for k, variant in enumerate([None, *variants]):
            package = f"rip_gym_ablation_{k}"
            export_variant(variant, Path(directory) / package, package)
            sys.path.insert(0, str(Path(directory) / package))
            name = REFERENCE if variant is None else variant.name
            print(f"compiling: {name}", file=sys.stderr, flush=True)
            subject = Subject(importlib.import_module(f"{package}._transition"), state)
            for part in PARTS:
                subject.call(part)()
            subjects[name] = subject
        figures = time_subjects(subjects, args.calls, args.rounds)
    record = {
        "figures": figures,
        "parts": {variant.name: variant.part for variant in variants},
        "config": {"num_envs": args.num_envs, "rounds": args.rounds, "calls": args.calls, "scenario": speed.SCENARIO,
                   "seed": SEED},
        **speed.provenance("ablations.py", argv, numpy=np.__version__),
    }
    return speed.publish(record, markdown, args.json)


if __name__ == "__main__":
    sys.exit(main())
