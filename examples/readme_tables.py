"""Check the README's result tables against the tables a ``make demo`` run wrote.

Usage::

    python examples/readme_tables.py [--readme README.md] [--results results]

Every table of the README whose header line is also the header of a table in a ``.md`` file
under ``--results`` is matched to the one of those tables that agrees with it most (cell by cell,
rows paired by their first cell); each README row is then reported if that table has no row with
its first cell, or a different one. Exit status 1 if a row differs or has no counterpart.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

Table = list[tuple[int, str]]  # (line number from 1, line)


def tables(lines: Sequence[str]) -> list[Table]:
    """The runs of consecutive lines that start with ``|``, each with its line numbers."""
    found: list[Table] = []
    current: Table = []
    for number, line in enumerate(lines, start=1):
        if line.startswith("|"):
            current.append((number, line))
        elif current:
            found.append(current)
            current = []
    if current:
        found.append(current)
    return found


def first_cell(line: str) -> str:
    return line.split("|")[1].strip()


def _agreement(table: Table, candidate: Table) -> int:
    """Rows with a counterpart plus equal cells in them: how well ``candidate`` matches."""
    rows = {first_cell(line): line.split("|") for _, line in candidate[2:]}
    score = 0
    for _, line in table[2:]:
        other = rows.get(first_cell(line))
        if other is not None:
            score += 1 + sum(a == b for a, b in zip(other, line.split("|")))
    return score


def compare(readme: Path, results: Path) -> list[str]:
    """One message per README table row that differs from its demo counterpart or has none."""
    demo = [(path, table) for path in sorted(results.rglob("*.md")) for table in tables(path.read_text().splitlines())]
    problems = []
    for table in tables(readme.read_text().splitlines()):
        candidates = [(path, other) for path, other in demo if other[0][1] == table[0][1]]
        if not candidates:
            continue  # not a results table
        path, best = max(candidates, key=lambda candidate: _agreement(table, candidate[1]))
        rows = {first_cell(line): line for _, line in best[2:]}
        where = path.relative_to(results)
        for number, line in table[2:]:
            other = rows.get(first_cell(line))
            if other is None:
                problems.append(f"{readme.name}:{number}: no row {first_cell(line)!r} in {where}")
            elif other != line:
                problems.append(f"{readme.name}:{number}: differs from {where}\n  README {line}\n  demo   {other}")
    return problems


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", type=Path, default=Path("README.md"), help="the README to check")
    parser.add_argument("--results", type=Path, default=Path("results"), help="a make demo's output folder")
    args = parser.parse_args(argv)
    for name, path, kind in (("--readme", args.readme, "file"), ("--results", args.results, "folder")):
        if not (path.is_file() if kind == "file" else path.is_dir()):
            parser.error(f"{name}: expected an existing {kind}, got {str(path)!r}")
    problems = compare(args.readme, args.results)
    for problem in problems:
        print(problem)
    print(f"{len(problems)} README table rows differ from the results or have no counterpart")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
