"""Machine instructions per env step of the native vector env against CartPole's, counted by valgrind.

Where ``benchmarks/speed.py`` measures time, this script counts the instructions the processor
executes, which the host's drift in speed does not touch. Each count comes from two runs of a
child process under ``valgrind --tool=callgrind``: one does the warm-up of ``speed.py`` (1,000
random-action steps, episodes ending and resetting at their steady rate), the other the warm-up
and ``--steps`` more. The difference of their totals over ``steps x N`` is one env step's
instructions, with the imports and warm-up cancelled; a first, uncounted run compiles everything
into a scratch numba cache, so that no counted run compiles. The count is split by where the
instructions ran: numba's compiled code (no object file), numpy, libm, the C library, Python.

* ``rip``: ``RIPTrack-v1`` with the ``nominal`` scenario as a native vector env of N sub-envs;
* ``cartpole``: ``gym.make_vec("CartPole-v1", num_envs=N, vectorization_mode="vector_entry_point")``;
* ``rk4``: the RK4 loop alone (``speed._rk4_columns`` over one chunk of episodes of that env),
  per episode and RK4 step.

``--sides rip`` counts ours alone (two of the six counted valgrind runs): the counts, unlike the
times, hardly move between runs, so two such runs, before and after an edit of the working tree,
compare it on a noisy host. ``--variants NAME ...`` also counts ours with each named variant of
``benchmarks/ablations.py`` (a copy of this working tree's ``rip_gym`` with one loop of the
transition made to run no iteration, or another edit; two more runs each): what leaving out a
loop saves, counted rather than timed. As with the times there, the loops after one left out
compute on the values it left, and the episodes, their ends and restarts, can take another course.

Valgrind's virtual CPU has no AVX-512: numba compiles for it and numpy dispatches to it, so both
sides run their AVX2 code (4 float64 lanes); on an AVX-512 host their native counts can differ.
The children run with a scratch numba cache (nothing compiled for valgrind's CPU is kept), one
OpenBLAS thread (valgrind runs threads one at a time, so an idle thread's spinning would count) and
a fixed string hash seed (so that both runs of a pair do the same dictionary work). It takes about
7 minutes on 2 cores.

Usage::

    python benchmarks/instructions.py [--num-envs 8192] [--steps 200] [--rk4-steps 2000]
        [--sides rip cartpole rk4] [--variants NAME ...] [--json docs/instructions.json]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any


SIDES = ("rip", "cartpole", "rk4")
_ENV_NAMES = {"rip": "rip_gym `nominal`", "cartpole": "CartPole"}  # the report's column headings
GROUPS = ("compiled (numba)", "numpy", "libm", "C library", "Python", "other")
COMPILED_GROUP = GROUPS[0]
SEED = 0  # of the warm-up's resets and random actions
COMPILED_OBJECT = "???"  # valgrind's name for code outside any object file: numba's JIT code
_NAMED = re.compile(r"^\((?P<id>\d+)\)(?: (?P<name>.*))?$")
_COST = re.compile(r"^[0-9+\-*]\S*\s+(?P<cost>\d+)")


def object_group(path: str) -> str:
    """The group of :data:`GROUPS` that code in the object file ``path`` belongs to."""
    name = Path(path).name
    if path == COMPILED_OBJECT:
        return "compiled (numba)"
    if "/numpy/" in path or "/numpy.libs/" in path:
        return "numpy"
    if name.startswith("libm.so") or name.startswith("libm-"):
        return "libm"
    if name.startswith(("libc.so", "libc-", "ld-linux")):
        return "C library"
    if name.startswith(("libpython", "python")) or "/lib-dynload/" in path:
        return "Python"
    return "other"


def parse_callgrind(text: str) -> tuple[int, dict[str, int]]:
    """The total instructions of a callgrind output file (``--tool=callgrind``, event ``Ir``) and
    the instructions executed in each object file (self cost, not the calls it makes).

    Follows the format's name compression (``ob=(3) path`` defines, ``ob=(3)`` refers) and skips
    the cost line after each ``calls=`` line, which is the inclusive cost of that call.
    """
    objects: dict[str, str] = {}
    per_object: dict[str, int] = {}
    total: int | None = None
    current = ""
    after_calls = False
    for line in text.splitlines():
        if line.startswith(("summary:", "totals:")):
            total = int(line.split(":", 1)[1].split()[0])
            continue
        key, separator, value = line.partition("=")
        if separator and key in ("ob", "cob"):
            match = _NAMED.match(value)
            if match is None:
                raise ValueError(f"callgrind output: expected 'ob=(id) [name]', got {line!r}")
            if match.group("name") is not None:
                objects[match.group("id")] = match.group("name")
            if key == "ob":
                current = objects[match.group("id")]
            continue
        if separator and key == "calls":
            after_calls = True
            continue
        cost = _COST.match(line)
        if cost is not None:
            if not after_calls:
                per_object[current] = per_object.get(current, 0) + int(cost.group("cost"))
            after_calls = False
    if total is None:
        raise ValueError("callgrind output: no 'summary:' or 'totals:' line; is it a callgrind file?")
    return total, per_object


def per_step(
    short: tuple[int, Mapping[str, int]], long: tuple[int, Mapping[str, int]], units: int
) -> dict[str, float]:
    """Instructions per unit (an env step, or an episode's RK4 step) of the ``units`` more that the
    ``long`` run of :func:`parse_callgrind` did than the ``short`` one: the total and by
    :data:`GROUPS`."""
    if units < 1:
        raise ValueError(f"units: expected at least 1, got {units}")
    groups = dict.fromkeys(GROUPS, 0.0)
    for path in set(short[1]) | set(long[1]):
        groups[object_group(path)] += long[1].get(path, 0) - short[1].get(path, 0)
    return {"total": (long[0] - short[0]) / units, **{group: value / units for group, value in groups.items()}}


def run_child(side: str, num_envs: int, steps: int) -> None:
    """In this process (under valgrind): the warm-up of ``side``, then ``steps`` more steps (``rk4``:
    the inputs of ``speed.rk4_inputs``, then ``steps`` RK4 steps of its episodes; ``prime``: what
    the others compile, into the numba cache)."""
    import numba
    import speed

    if side in ("rk4", "prime"):
        # speed.py compiles its RK4 loop afresh; cached here, so that no counted run compiles
        rk4_columns = numba.njit(cache=True, error_model="numpy")(speed._rk4_columns.py_func)
        inputs = speed.rk4_inputs()
        rk4_columns(inputs["states"].copy(), inputs["volts"], inputs["coefficients"], float(inputs["h"]), steps)
        if side == "rk4":
            return
    env_id, options = ("CartPole-v1", {}) if side == "cartpole" else (speed.ENV_ID, {"scenario": speed.SCENARIO})
    envs, actions = speed._warm_vector_env(env_id, num_envs, SEED, **options)
    for k in range(steps):
        envs.step(actions[k % len(actions)])
    envs.close()


def _valgrind(
    options: list[str], side: str, num_envs: int, steps: int, scratch: Path, source: Path | None = None
) -> None:
    """One child run of ``side`` under valgrind with ``options``, its numba cache in ``scratch``
    (``source``: a folder whose copy of ``rip_gym`` the child imports instead of this working
    tree's)."""
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(scratch / "numba"), "OPENBLAS_NUM_THREADS": "1",
                   "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    if source is not None:
        environment["PYTHONPATH"] = os.pathsep.join(filter(None, (str(source), os.environ.get("PYTHONPATH"))))
    command = ["valgrind", *options, "--smc-check=all-non-file", sys.executable, str(Path(__file__).resolve()),
               "--child", side, "--num-envs", str(num_envs), "--steps", str(steps)]
    result = subprocess.run(command, env=environment, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"valgrind run of {side} ({steps} steps) failed:\n{result.stderr[-3000:]}")


def count(
    side: str, num_envs: int, steps: int, scratch: Path, source: Path | None = None
) -> tuple[int, dict[str, int]]:
    """:func:`parse_callgrind` of one child run of ``side`` under valgrind's callgrind (``source``:
    as in :func:`_valgrind`)."""
    output = scratch / f"callgrind.{side}.{steps}{'' if source is None else '.' + source.name}"
    _valgrind(["--tool=callgrind", f"--callgrind-out-file={output}"], side, num_envs, steps, scratch, source)
    return parse_callgrind(output.read_text())


def measure(
    num_envs: int, steps: int, rk4_steps: int, workers: int = 2, sides: tuple[str, ...] = SIDES
) -> dict[str, dict[str, float]]:
    """Per side of ``sides`` (some of :data:`SIDES`), :func:`per_step`: instructions per env step
    (``rk4``: per episode and RK4 step). A first uncounted run compiles everything into a scratch
    numba cache for valgrind's CPU, so that both runs of each pair load the same code and neither
    compiles."""
    from rip_gym import _transition as tr

    with tempfile.TemporaryDirectory(prefix="rip_gym_instructions_") as directory:
        scratch = Path(directory)
        _valgrind(["--tool=none"], "prime", num_envs, 0, scratch)
        lengths = {"rip": steps, "cartpole": steps, "rk4": rk4_steps}
        runs = [(side, length) for side in sides for length in (0, lengths[side])]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            counts = dict(zip(runs, pool.map(lambda run: count(run[0], num_envs, run[1], scratch), runs)))
    units = {"rip": steps * num_envs, "cartpole": steps * num_envs, "rk4": rk4_steps * tr._CHUNK}
    return {side: per_step(counts[(side, 0)], counts[(side, lengths[side])], units[side]) for side in sides}


def measure_variants(
    names: list[str], num_envs: int, steps: int, workers: int = 2
) -> dict[str, dict[str, float]]:
    """Per variant of ``benchmarks/ablations.py`` named in ``names``, :func:`per_step` of ours
    (the ``rip`` side) with its copy of ``rip_gym``: each copy is exported into a scratch folder,
    compiled there by an uncounted run, then counted as the ``rip`` side is."""
    import ablations  # this script's folder is the first entry of sys.path

    variants = ablations.select(names)
    with tempfile.TemporaryDirectory(prefix="rip_gym_instructions_variants_") as directory:
        scratch = Path(directory)
        sources = {}
        for index, variant in enumerate(variants):
            source = scratch / f"variant{index}"
            source.mkdir()
            ablations.export_variant(variant, source, "rip_gym")
            sources[variant.name] = source
        runs = [(name, length) for name in sources for length in (0, steps)]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            # the rip side's warm-up compiles all a variant's counted runs load (not "prime", which
            # would compile speed.py's RK4 loop study again, for nothing counted here)
            list(pool.map(lambda source: _valgrind(["--tool=none"], "rip", num_envs, 0, scratch, source),
                          sources.values()))
            counts = dict(zip(runs, pool.map(
                lambda run: count("rip", num_envs, run[1], scratch, sources[run[0]]), runs
            )))
    return {name: per_step(counts[(name, 0)], counts[(name, steps)], steps * num_envs) for name in sources}


def _variants_section(record: Mapping[str, Any]) -> list[str]:
    """The report's table of the variants counted, beside ours unchanged."""
    reference = record["instructions"]["rip"]
    lines = [
        "",
        "Ours with each variant of `benchmarks/ablations.py` (one loop of the transition left out, or "
        "another edit), per env step:",
        "",
        "| variant | compiled (numba) | total | compiled, saved |",
        "|---|---:|---:|---:|",
        f"| none (unchanged) | {reference[COMPILED_GROUP]:.1f} | {reference['total']:.1f} | |",
    ]
    for name, figures in record["variants"].items():
        saved = reference[COMPILED_GROUP] - figures[COMPILED_GROUP]
        lines.append(f"| {name} | {figures[COMPILED_GROUP]:.1f} | {figures['total']:.1f} | {saved:.1f} |")
    return lines


def markdown(record: Mapping[str, Any]) -> str:
    """The report of a :func:`main` record (of every side, or of those it counted)."""
    figures = record["instructions"]
    n = record["config"]["num_envs"]
    envs = [side for side in ("rip", "cartpole") if side in figures]
    lines = [
        f"Instructions per env step at N = {n} ({record['valgrind']}, git {record['git']}, "
        f"{record['config']['steps']} steps after the warm-up):",
        "",
    ]
    if envs:
        lines += [
            "| where |" + "".join(f" {_ENV_NAMES[side]} |" for side in envs),
            "|---|" + "---:|" * len(envs),
        ]
        for group in ("total", *GROUPS):
            # round(-0.3) is 0
            lines.append(f"| {group} |" + "".join(f" {round(figures[side][group])} |" for side in envs))
        lines.append("")
    sentences = []
    if len(envs) == 2:
        sentences.append(
            f"rip_gym / CartPole: {figures['rip']['total'] / figures['cartpole']['total']:.2f}x the instructions."
        )
    if "rk4" in figures:
        sentences.append(
            f"The RK4 loop alone: {figures['rk4']['total']:.0f} instructions per episode and RK4 step."
        )
    if sentences:
        lines.append(" ".join(sentences))
    if record.get("variants"):
        lines += _variants_section(record)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=8192, help="sub-envs N of both vector envs")
    parser.add_argument("--steps", type=int, default=200, help="env steps counted after the warm-up")
    parser.add_argument("--rk4-steps", type=int, default=2000, help="RK4 steps of the RK4 loop counted")
    parser.add_argument(
        "--sides", nargs="+", choices=SIDES, default=list(SIDES), help="what to count (default: all three)"
    )
    parser.add_argument(
        "--variants", nargs="+", default=[], metavar="NAME",
        help="also count ours with each of these variants of benchmarks/ablations.py (needs the rip side)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the record here")
    parser.add_argument("--child", choices=(*SIDES, "prime"), default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    sides = tuple(side for side in SIDES if side in args.sides)  # in SIDES' order, each once
    variants = list(dict.fromkeys(args.variants))  # each once, in the order given
    if args.num_envs < 1 or args.steps < 0 or (args.child is None and min(args.steps, args.rk4_steps) < 1):
        parser.error(
            f"--num-envs, --steps and --rk4-steps must be >= 1; got {args.num_envs}, {args.steps} and {args.rk4_steps}"
        )
    if args.child is not None:
        run_child(args.child, args.num_envs, args.steps)
        return 0
    if variants:
        if "rip" not in sides:
            parser.error(f"--variants: they are compared with the rip side; got --sides {' '.join(sides)}")
        import ablations  # this script's folder is the first entry of sys.path

        try:
            ablations.select(variants)
        except ValueError as error:
            parser.error(f"--{error}")
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        parser.error("valgrind: not found on PATH; install it (Debian: apt install valgrind)")
    import speed  # this script's folder is the first entry of sys.path
    version = subprocess.run([valgrind, "--version"], capture_output=True, text=True, check=False).stdout.strip()
    record = {
        "instructions": measure(args.num_envs, args.steps, args.rk4_steps, sides=sides),
        "variants": measure_variants(variants, args.num_envs, args.steps) if variants else {},
        "valgrind": version,
        "config": {
            "num_envs": args.num_envs, "steps": args.steps, "rk4_steps": args.rk4_steps, "seed": SEED,
            "sides": list(sides), "variants": variants,
        },
        **speed.provenance("instructions.py", argv),
    }
    return speed.publish(record, markdown, args.json)


if __name__ == "__main__":
    sys.exit(main())
