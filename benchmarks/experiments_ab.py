"""Paired A/B of an experiment's wall time: this working tree against another git revision.

``python benchmarks/experiments_ab.py --baseline 878a56b --module experiments.compare --runs 2``
checks the baseline revision out into a temporary git worktree and runs ``python -m MODULE --out
DIR`` with its defaults (plus ``--workers 2`` unless ``--option`` says otherwise) in it and in this
tree, alternately, with this interpreter, so that the machine's drift hits both alike. A first,
untimed run in each tree (with ``--warmup-option``'s options, if given: a smaller job) fills its
numba cache: a fresh worktree compiles every kernel, which would otherwise be timed. Each run
writes into a fresh folder; the script checks that both trees wrote the same results (the
module's JSON files, their ``git`` and ``command`` entries aside) and prints each run's wall time
and the median ratio (this tree / the baseline; below 1 is faster). With ``--json PATH`` it also
writes the record, atomically. Exit status 1 if the results differ.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPOSITORY = Path(__file__).resolve().parent.parent
PROVENANCE_KEYS = ("git", "command")
"""Entries of a result JSON that name the revision and command rather than results."""


def run_seconds(tree: Path, module: str, options: list[str], out: Path) -> float:
    """Wall time of ``python -m module --out out *options`` in ``tree`` [s]."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", module, "--out", str(out), *options], cwd=tree, check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def results(out: Path) -> dict[str, Any]:
    """The JSON files under ``out`` by relative path, without their provenance entries (and with
    the folder's own path, which a record may name, as ``<out>``)."""
    found = {}
    for path in sorted(out.rglob("*.json")):
        data = json.loads(path.read_text().replace(json.dumps(str(out))[1:-1], "<out>"))
        if isinstance(data, dict):
            data = {key: value for key, value in data.items() if key not in PROVENANCE_KEYS}
        found[str(path.relative_to(out))] = data
    return found


def render(record: dict[str, Any]) -> str:
    """The report of a record of :func:`main`: each run's times, the median ratio and its range."""
    baseline = record["baseline"]
    runs = list(zip(record["baseline_s"], record["tree_s"]))
    ratios = [after / before for before, after in runs]
    lines = [f"python -m {record['module']} {' '.join(record['options'])}: same results: {record['same_results']}"]
    for before, after in runs:
        lines.append(f"{baseline}: {before:.1f} s  this tree: {after:.1f} s  ratio {after / before:.3f}")
    lines.append(
        f"median ratio (this tree / {baseline}) over {len(ratios)} alternating runs: "
        f"{statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})"
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="git revision to compare against")
    parser.add_argument("--module", default="experiments.compare", help="the experiment, run as python -m MODULE")
    parser.add_argument("--runs", type=int, default=2, help="alternating runs of each")
    parser.add_argument("--option", action="append", default=None,
                        help="an option of the module (repeatable; default: --workers 2)")
    parser.add_argument("--warmup-option", action="append", default=None,
                        help="an option of the untimed first run in each tree (repeatable; default: --option's)")
    parser.add_argument("--json", type=Path, default=None, help="also write the record (times per run) here")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs must be >= 1; got {args.runs}")
    sys.path.insert(0, str(REPOSITORY))
    try:
        found = importlib.util.find_spec(args.module) is not None
    except (ImportError, ValueError):  # a parent package that is not there, or an empty name
        found = False
    if not found:
        parser.error(f"--module: expected a module of this tree to run as python -m MODULE, got {args.module!r}")
    from vector_step_ab import check_revision  # this script's folder is on sys.path

    check_revision(parser, args.baseline)
    options = ["--workers", "2"] if args.option is None else list(args.option)
    warmup = options if args.warmup_option is None else list(args.warmup_option)
    befores: list[float] = []
    afters: list[float] = []
    same = True
    with tempfile.TemporaryDirectory() as directory:
        worktree = Path(directory) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(worktree), args.baseline], cwd=REPOSITORY,
                       check=True, capture_output=True)
        try:
            for tree in (worktree, REPOSITORY):
                run_seconds(tree, args.module, warmup, Path(directory) / f"warmup-{tree.name}")
            for run in range(args.runs):
                outs = {name: Path(directory) / f"{name}-{run}" for name in ("baseline", "tree")}
                befores.append(run_seconds(worktree, args.module, options, outs["baseline"]))
                afters.append(run_seconds(REPOSITORY, args.module, options, outs["tree"]))
                same &= results(outs["baseline"]) == results(outs["tree"])
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(worktree)], cwd=REPOSITORY,
                           check=False, capture_output=True)
    from speed import provenance, publish

    record = {
        "baseline": args.baseline, "module": args.module, "options": options, "warmup_options": warmup,
        "same_results": same,
        "baseline_s": befores, "tree_s": afters, **provenance("experiments_ab.py", argv),
    }
    publish(record, render, args.json)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
