"""Where the native vector env's step spends its time, loop by loop of the compiled transition.

``python benchmarks/loop_profile.py`` steps ``RIPTrack`` (``nominal``, random actions, episodes
ending and resetting at their steady rate) at N = 8192 in a child process whose numba cache is a
scratch folder, so that the kernels are compiled afresh and their machine code is at hand. Linux's
``perf`` samples the child's instruction pointer (the ``cpu-clock`` software event: virtual
machines often have no hardware counters) while it steps. The report gives each compiled
function's share of the samples, and for the physics (``_advance``) and the outputs
(``_finish_all``) the share of each innermost loop with at least 1 % of the function's samples:
its range (bytes from the function's start), its instructions, how many of them address the stack
(``%rsp``: values or pointers spilled because the loop has more live values than registers) and
the share of samples that land on those. A loop is the range from a backward jump's target to the
jump, found in ``objdump``'s disassembly; a loop's samples are those whose instruction pointer falls
in its range (a sampled instruction pointer can be a few instructions past the one that waited).
Needs ``perf`` (Debian's ``linux-perf``), ``objdump`` and ``nm`` (``binutils``), and
``kernel.perf_event_paranoid`` at most 2. With ``--json PATH`` it also writes the record,
atomically.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import speed  # noqa: E402  (benchmarks/speed.py: the warm env, provenance and publishing)

FUNCTIONS = ("_advance", "_finish_all")  # the transition's two parts (speed.transition_parts)
REPORTED = ("_advance", "_finish_all", "step_and_restart", "prepare_commands", "observe_batch", "_finish")
TOOLS = ("perf", "objdump", "nm")
CHILD_ENV = "RIP_GYM_LOOP_PROFILE_CHILD"
MIN_LOOP_SHARE = 0.01
_ADDRESS = re.compile(r"\s*[0-9a-f]+:")
_JUMP = re.compile(r"^j\w+\s+0x([0-9a-f]+)")


@dataclass(frozen=True)
class Instruction:
    address: int
    text: str  # mnemonic and operands, as objdump prints them


@dataclass(frozen=True)
class Loop:
    start: int  # address of the backward jump's target (in a record: from the function's start)
    end: int  # address of the backward jump (in a record: from the function's start)
    instructions: int
    stack_instructions: int  # instructions with an operand on the stack (%rsp)
    samples: int
    stack_samples: int


def disassemble(code: bytes, address: int) -> list[Instruction]:
    """The instructions of ``code`` (x86-64 machine code loaded at ``address``), by ``objdump``."""
    with tempfile.NamedTemporaryFile(suffix=".bin") as file:
        file.write(code)
        file.flush()
        listing = subprocess.run(
            ["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", f"--adjust-vma={address:#x}", file.name],
            capture_output=True, text=True, check=True,
        ).stdout
    return parse_listing(listing)


def parse_listing(listing: str) -> list[Instruction]:
    """The instructions of an ``objdump -D`` listing (continuation lines of long encodings, which
    carry bytes but no mnemonic, are left out)."""
    instructions = []
    for line in listing.splitlines():
        fields = line.split("\t")  # address:, bytes, instruction
        if len(fields) >= 3 and _ADDRESS.fullmatch(fields[0]) and fields[2].strip():
            instructions.append(Instruction(int(fields[0].strip()[:-1], 16), " ".join(fields[2:]).strip()))
    return instructions


def innermost_loops(
    instructions: list[Instruction], samples: dict[int, int], min_share: float = MIN_LOOP_SHARE
) -> tuple[int, list[Loop]]:
    """(the function's samples, its innermost loops with at least ``min_share`` of them): a loop
    is the range from a backward jump's target to the jump; of the loops with that share, those
    that contain no other are kept, in order of address."""
    total = sum(samples.get(instruction.address, 0) for instruction in instructions)
    loops = []
    for instruction in instructions:
        match = _JUMP.match(instruction.text)
        if match and int(match[1], 16) < instruction.address:
            start, end = int(match[1], 16), instruction.address
            body = [i for i in instructions if start <= i.address <= end]
            stack = [i for i in body if "%rsp" in i.text]
            loops.append(Loop(
                start, end, len(body), len(stack), sum(samples.get(i.address, 0) for i in body),
                sum(samples.get(i.address, 0) for i in stack),
            ))
    candidates = {(loop.start, loop.end): loop for loop in loops if total and loop.samples >= min_share * total}
    inner = [
        loop for loop in candidates.values()
        if not any(other is not loop and loop.start <= other.start and other.end <= loop.end
                   for other in candidates.values())
    ]
    return total, sorted(inner, key=lambda loop: loop.start)


def count_samples(perf_script_output: str) -> dict[int, int]:
    """Samples per instruction pointer of ``perf script -F ip``'s output."""
    return dict(collections.Counter(int(line, 16) for line in perf_script_output.split() if line))


def _function_code(dispatcher: Any, name: str, folder: Path) -> list[dict[str, Any]]:
    """The compiled code of every overload of ``dispatcher`` (the function ``name`` itself, not its
    wrappers): address, size and a file with its bytes."""
    found = []
    for index, result in enumerate(dispatcher.overloads.values()):
        library = result.library
        obj = folder / f"{name}-{index}.o"
        obj.write_bytes(library._get_compiled_object())  # compiled in this process: the cache is fresh
        symbols = subprocess.run(["nm", "-S", "--defined-only", str(obj)], capture_output=True, text=True,
                                 check=True).stdout
        for line in symbols.split("\n"):
            fields = line.split()
            if len(fields) != 4 or fields[2] not in "tT":
                continue
            symbol, size = fields[3], int(fields[1], 16)
            if symbol.startswith("_ZN7rip_gym11_transition") and f"{len(name)}{name}B" in symbol:
                address = library.get_pointer_to_function(symbol)
                code = folder / f"{name}-{index}.bin"
                code.write_bytes(ctypes.string_at(address, size))
                found.append({"address": address, "size": size, "code": str(code)})
    return found


def child(num_envs: int, seconds: float, folder: Path) -> int:
    """The profiled process: warm the env, write the code of the reported functions and a ready
    file to ``folder``, then step for ``seconds``."""
    from rip_gym import _transition as tr

    envs, actions = speed._warm_vector_env(speed.ENV_ID, num_envs, scenario=speed.SCENARIO)
    functions = {name: _function_code(getattr(tr, name), name, folder) for name in REPORTED}
    (folder / "functions.json").write_text(json.dumps(functions))
    (folder / "ready").write_text(str(os.getpid()))
    start, steps = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        envs.step(actions[steps % len(actions)])
        steps += 1
    return 0


def profile(num_envs: int, seconds: float, frequency: int) -> dict[str, Any]:
    """Run the child, sample it with perf for ``seconds`` and attribute the samples."""
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        env = {**os.environ, CHILD_ENV: "1", "NUMBA_CACHE_DIR": str(folder / "cache")}
        # the child steps longer than perf samples (it is killed after): its compilation comes first
        process = subprocess.Popen(
            [sys.executable, __file__, "--num-envs", str(num_envs), "--seconds", str(seconds + 60.0), "--out",
             str(folder)], env=env,
        )
        try:
            while not (folder / "ready").exists():
                if process.poll() is not None:
                    raise RuntimeError(
                        f"the profiled process ended with status {process.returncode} before it was ready"
                    )
                time.sleep(0.2)
            data = folder / "perf.data"
            recorded = subprocess.run(
                ["perf", "record", "-q", "-e", "cpu-clock", "-F", str(frequency), "-p", str(process.pid), "-o",
                 str(data), "--", "sleep", str(seconds)], capture_output=True, text=True,
            )
            if recorded.returncode != 0:  # e.g. kernel.perf_event_paranoid above 2
                raise RuntimeError(f"perf record failed ({recorded.returncode}): {recorded.stderr.strip()}")
        finally:
            process.kill()
            process.wait()
        ips = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip"], capture_output=True, text=True,
                             check=True).stdout
        samples = count_samples(ips)
        functions = json.loads((folder / "functions.json").read_text())
        total = sum(samples.values())
        record: dict[str, Any] = {"num_envs": num_envs, "seconds": seconds, "frequency_hz": frequency,
                                  "samples": total, "functions": {}}
        for name, codes in functions.items():
            function_samples, loops = 0, []
            for code in codes:
                count, found = innermost_loops(disassemble(Path(code["code"]).read_bytes(), code["address"]), samples)
                function_samples += count
                if name in FUNCTIONS:  # the report's loop tables
                    loops += [replace(loop, start=loop.start - code["address"], end=loop.end - code["address"])
                              for loop in found]
            record["functions"][name] = {
                "share": function_samples / total if total else 0.0,
                "loops": [asdict(loop) for loop in loops],
            }
        return record


def markdown(record: dict[str, Any]) -> str:
    """The report of a record (:func:`profile` with provenance)."""
    lines = [
        "# Loop profile of the vector env's step",
        "",
        f"`{record['command']}` at git {record['git']}, on {speed.machine_name(record['machine'])}: "
        f"N = {record['num_envs']}, {record['samples']} samples of `cpu-clock` at {record['frequency_hz']} Hz "
        f"over {record['seconds']:g} s.",
        "",
        "| function | share of all samples |",
        "|---|---|",
    ]
    lines += [f"| `{name}` | {entry['share']:.1%} |" for name, entry in record["functions"].items()]
    for name in FUNCTIONS:
        entry = record["functions"][name]
        function_share = entry["share"]
        lines += ["", f"## `{name}`: its innermost loops with at least {MIN_LOOP_SHARE:.0%} of its samples", "",
                  "| loop (bytes from the function's start) | instructions | of them on the stack | "
                  "share of the function | share on stack instructions |", "|---|---|---|---|---|"]
        function_samples = function_share * record["samples"]
        for loop in entry["loops"]:
            share = loop["samples"] / function_samples if function_samples else 0.0
            on_stack = loop["stack_samples"] / loop["samples"] if loop["samples"] else 0.0
            lines.append(f"| +{loop['start']:#x} to +{loop['end']:#x} | {loop['instructions']} | "
                         f"{loop['stack_instructions']} | {share:.1%} | {on_stack:.1%} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--num-envs", type=int, default=8192, help="sub-envs N")
    parser.add_argument("--seconds", type=float, default=15.0, help="how long perf samples [s]")
    parser.add_argument("--frequency", type=int, default=4000, help="samples per second [Hz]")
    parser.add_argument("--json", type=Path, help="also write the record here")
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)  # the child's scratch folder
    args = parser.parse_args(argv)
    if args.num_envs <= 0:
        parser.error(f"--num-envs: expected a positive number of sub-envs, got {args.num_envs}")
    if not args.seconds > 0.0:
        parser.error(f"--seconds: expected a positive duration, got {args.seconds}")
    if args.frequency <= 0:
        parser.error(f"--frequency: expected a positive sampling rate, got {args.frequency}")
    if os.environ.get(CHILD_ENV):
        return child(args.num_envs, args.seconds, args.out)
    missing = [tool for tool in TOOLS if shutil.which(tool) is None]
    if missing:
        parser.error(f"needs {', '.join(missing)} on PATH (Debian: linux-perf, binutils)")
    record = {**speed.provenance("loop_profile.py", argv), **profile(args.num_envs, args.seconds, args.frequency)}
    return speed.publish(record, markdown, args.json)


if __name__ == "__main__":
    sys.exit(main())
