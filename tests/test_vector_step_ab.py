"""Tests of ``benchmarks/vector_step_ab.py`` without exporting a baseline (its runs take minutes):
its report of a record, its refusal of bad arguments, and that the README quotes its records of
the machine scheduler's change."""

from __future__ import annotations

import json
import statistics

import pytest
from conftest import REPOSITORY, load_benchmark


@pytest.fixture(scope="module")
def ab():  # type: ignore[no-untyped-def]
    return load_benchmark("vector_step_ab")


def test_the_report_gives_each_run_the_median_and_the_fastest_runs(ab) -> None:  # type: ignore[no-untyped-def]
    record = {"baseline": "abc1234", "num_envs": 64, "same_steps": True,
              "baseline_ns": [100.0, 120.0, 110.0], "tree_ns": [90.0, 96.0, 121.0]}
    report = ab.render(record)
    assert "bit-equal steps: True" in report
    assert "abc1234: 120.0 ns  this tree: 96.0 ns  ratio 0.800" in report
    assert "over 3 alternating runs, N = 64: 0.900 (range 0.800-1.100)" in report
    assert "fastest runs: abc1234 100.0 ns, this tree 90.0 ns, ratio 0.900" in report


@pytest.mark.parametrize(("argv", "message"), [
    (["--baseline", "HEAD", "--runs", "0"], "--num-envs and --runs must be >= 1 and --seconds > 0; got 1024, 0, 0.5"),
    (["--baseline", "HEAD", "--seconds", "-1"], "got 1024, 8, -1.0"),
    (["--baseline", "no-such-revision-xyz"], "--baseline: expected a git revision of"),
])
def test_bad_arguments_are_refused_before_anything_runs(ab, capsys, argv: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        ab.main(argv)
    assert message in capsys.readouterr().err


def test_the_readme_quotes_the_scheduler_records() -> None:
    """The README's paragraph on the machine scheduler quotes each A/B record: its revision, the
    median ratio of its runs and their range; each record found the steps bit-equal."""
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    for name, size in (("8192", "at N = 8192"), ("1024", "at N = 1024"), ("single", "the single env")):
        record = json.loads((REPOSITORY / "docs" / f"scheduler-ab-{name}.json").read_text())
        ratios = [after / before for before, after in zip(record["baseline_ns"], record["tree_ns"])]
        assert record["same_steps"] and record["machine"]["library_llvm_options"] == ["-enable-misched=false"]
        assert f"--baseline {record['baseline']}" in record["command"] and f"--runs {len(ratios)}" in record["command"]
        figures = f"{statistics.median(ratios):.3f}x ({min(ratios):.3f}-{max(ratios):.3f}x"
        assert figures in readme, (size, figures)
    record = json.loads((REPOSITORY / "docs" / "scheduler-ab-8192.json").read_text())
    assert f"(docs/scheduler-ab-8192.json), git {record['git']})" in readme
    assert f"(LLVM's CPU {record['machine']['llvm_cpu']}, AVX2)" in readme


def test_the_readme_quotes_the_scratch_rows_records() -> None:
    """The README's paragraph on the scratch columns quotes the A/B records against 1734d9a and the
    A/A run beside them: each record's median ratio and range; every record found the steps
    bit-equal."""
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    for name in ("ab-8192", "ab-1024", "aa-8192"):
        record = json.loads((REPOSITORY / "docs" / f"scratch-rows-{name}.json").read_text())
        ratios = [after / before for before, after in zip(record["baseline_ns"], record["tree_ns"])]
        assert record["same_steps"] and f"--json docs/scratch-rows-{name}.json" in record["command"]
        # the A/A's baseline is the scratch rows' own revision (its tree: the same library code)
        assert record["baseline"] == ("1734d9a" if name.startswith("ab") else "34857e7")
        figures = f"{statistics.median(ratios):.3f}x ({min(ratios):.3f}-{max(ratios):.3f}x)"
        assert figures in readme and f"(docs/scratch-rows-{name}.json)" in readme, (name, figures)
