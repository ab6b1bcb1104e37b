"""Which of the transition's loops LLVM runs on the SIMD lanes, and why not the others.

``python benchmarks/vectorization_report.py`` compiles ``rip_gym._transition``'s physics
(``_advance``) and outputs with the step's ends (``_finish_all``) afresh, with debug line numbers
and LLVM's loop-vectorizer remarks switched on, in a subprocess whose numba cache is a scratch
folder (nothing compiled there is kept), and prints each remark against its line of
``rip_gym/_transition.py``. Each function holds two copies of its chunk loops (a batch of a few
episodes and the chunks of a large batch), so a line can be reported twice. Line numbers are where
LLVM's debug information puts the loop, usually its ``for`` or its first statement; a loop that
starts with a helper inlined from ``rip_gym.dynamics`` (the sin/cos loops) can carry that module's
line number instead.
"""

from __future__ import annotations

import collections
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REMARK = re.compile(r"remark: (?P<file>[\w.]+):(?P<line>\d+):\d+: (?P<text>.*)")


def transition_arguments(num_envs: int = 1024) -> tuple[tuple, tuple]:
    """Arguments of ``_advance`` and ``_finish_all`` (with the step's ends) for ``num_envs``
    episodes of a noiseless plant at 1 kHz, one physics step per control step: enough for the
    chunk loops of both to be compiled."""
    import numpy as np

    from rip_gym import _transition as tr

    n = num_envs
    cfg = np.zeros(tr.CFG_SIZE)
    cfg[tr.CFG_PHYSICS_DT], cfg[tr.CFG_SUBSTEPS], cfg[tr.CFG_DECIMATION] = 1e-3, 1.0, 1.0
    states, estimator, episode, commands = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((2, n))
    observations, out = np.zeros((n, tr.OBSERVATION_SIZE), np.float32), np.zeros((n, tr.OUT_SIZE))
    applied = np.zeros((2, n))
    ends = (np.inf, 1e-3, np.empty(n), np.empty(n, bool), np.empty(n, bool), np.empty(n, bool), np.empty(n),
            np.empty(n), np.empty(n, bool))
    advance = (states, estimator, episode, commands, np.zeros((n, 1, 2)), np.zeros((n, 0, 4)),
               np.ones((tr.TABLE_SIZE, n)), cfg, applied)
    return advance, (states, estimator, episode, commands, cfg, applied, observations, out, ends)


def compile_with_remarks() -> None:
    """In this process: switch the remarks on, then compile both functions (remarks to stderr)."""
    import llvmlite.binding as llvm

    for option in ("-pass-remarks=loop-vectorize", "-pass-remarks-missed=loop-vectorize",
                   "-pass-remarks-analysis=loop-vectorize"):
        llvm.set_option("", option)
    import numba

    from rip_gym import _transition as tr

    advance = numba.njit(debug=True, error_model="numpy")(tr._advance.py_func)
    finish_all = numba.njit(debug=True, error_model="numpy")(tr._finish_all.py_func)
    advance_arguments, finish_arguments = transition_arguments()
    print("=== _advance", file=sys.stderr, flush=True)
    advance(*advance_arguments)
    print("=== _finish_all", file=sys.stderr, flush=True)
    finish_all(*finish_arguments)


def report(stderr: str) -> dict[str, list[tuple[int, str]]]:
    """Per function, the (line, remark) of ``rip_gym/_transition.py`` in order of line."""
    remarks: dict[str, list[tuple[int, str]]] = collections.defaultdict(list)
    function = None
    for line in stderr.splitlines():
        if line.startswith("=== "):
            function = line[4:]
            continue
        match = REMARK.search(line)
        if function and match and match["file"] == "_transition.py" and "interleaving" not in match["text"]:
            remarks[function].append((int(match["line"]), match["text"].split(". Use #pragma")[0]))
    return {name: sorted(set(entries)) for name, entries in remarks.items()}


def main() -> int:
    if os.environ.get("RIP_GYM_COMPILE_WITH_REMARKS"):
        compile_with_remarks()
        return 0
    source = (Path(__file__).resolve().parent.parent / "rip_gym" / "_transition.py").read_text().splitlines()
    with tempfile.TemporaryDirectory() as folder:
        result = subprocess.run(
            [sys.executable, __file__], capture_output=True, text=True, check=True,
            env={**os.environ, "NUMBA_CACHE_DIR": folder, "RIP_GYM_COMPILE_WITH_REMARKS": "1"},
        )
    for function, entries in report(result.stderr).items():
        print(f"{function}:")
        for line, text in entries:
            print(f"  line {line:4d} {source[line - 1].strip()[:60]:<60}  {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
