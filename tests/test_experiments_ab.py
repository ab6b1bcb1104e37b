"""Tests of ``benchmarks/experiments_ab.py`` without running an experiment (its runs take minutes):
what it compares of two result folders, its report of a record, and its refusal of bad
arguments."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest
from conftest import REPOSITORY, load_benchmark, readme_paragraph


@pytest.fixture(scope="module")
def ab():  # type: ignore[no-untyped-def]
    return load_benchmark("experiments_ab")


def _write(folder: Path, data: dict) -> None:
    (folder / "sub").mkdir(parents=True)
    (folder / "sub" / "table.json").write_text(json.dumps(data))
    (folder / "figure.png").write_bytes(b"not compared")


def test_results_leave_out_provenance_and_the_folder_but_not_a_figure(ab, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    first, second = tmp_path / "a", tmp_path / "b"
    _write(first, {"git": "abc", "command": "x", "out": str(first / "sub"), "ase": [0.1, 0.2]})
    _write(second, {"git": "def", "command": "y", "out": str(second / "sub"), "ase": [0.1, 0.2]})
    assert ab.results(first) == ab.results(second) == {"sub/table.json": {"out": "<out>/sub", "ase": [0.1, 0.2]}}
    third = tmp_path / "c"
    _write(third, {"git": "abc", "command": "x", "out": str(third / "sub"), "ase": [0.1, 0.2000000000000001]})
    assert ab.results(third) != ab.results(first)


def test_the_report_gives_each_run_and_the_median_ratio(ab) -> None:  # type: ignore[no-untyped-def]
    record = {"baseline": "abc1234", "module": "experiments.compare", "options": ["--workers", "2"],
              "same_results": True, "baseline_s": [100.0, 120.0], "tree_s": [80.0, 84.0]}
    report = ab.render(record)
    assert "python -m experiments.compare --workers 2: same results: True" in report
    assert "abc1234: 120.0 s  this tree: 84.0 s  ratio 0.700" in report
    assert "over 2 alternating runs: 0.750 (range 0.700-0.800)" in report


def test_bad_arguments_are_refused_before_anything_runs(ab, capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        ab.main(["--baseline", "HEAD", "--runs", "0"])
    assert "--runs must be >= 1; got 0" in capsys.readouterr().err


@pytest.mark.parametrize(("name", "baseline", "times", "in_readme"), [
    ("compare-ab", "878a56b", "{:.0f}-{:.0f} s", True),
    ("table2-ab", "878a56b", "{:.1f}-{:.1f} s", True),
    ("table2-since-c1ccce5-ab", "c1ccce5", "{:.1f}-{:.1f} s", True),
    ("map-jobs-table2-ab", "15dbee9", "{:.1f}-{:.1f} s", False),
    ("design-per-row-table2-ab", "c689c85", "{:.1f}-{:.1f} s", True),
    ("fork-pool-table2-ab", "a090f93", "{:.1f}-{:.1f} s", True),
    ("fork-pool-compare-ab", "a090f93", "{:.0f}-{:.0f} s", False),
])
def test_the_readme_and_the_history_quote_the_records(name: str, baseline: str, times: str, in_readme: bool) -> None:
    """The A/B records of the experiments' wall time found the same results in both trees; the
    README's AMD paragraph quotes the command, median ratio with its range and this tree's times of
    those it cites, and docs/speed-history.md the command and figures of each (the nineteenth,
    twenty-fourth and twenty-fifth rounds)."""
    record = json.loads((REPOSITORY / "docs" / f"{name}.json").read_text())
    assert record["same_results"] and record["baseline"] == baseline
    ratios = [after / before for before, after in zip(record["baseline_s"], record["tree_s"])]
    figures = f"{statistics.median(ratios):.3f}x ({min(ratios):.3f}-{max(ratios):.3f}x)"
    tree_times = times.format(min(record["tree_s"]), max(record["tree_s"]))
    if in_readme:
        paragraph = readme_paragraph("**The same benchmark on the AMD EPYC Zen 3 host.**")
        assert figures in paragraph and tree_times in paragraph
        assert f"docs/{name}.json" in paragraph
        assert f"`{record['command']}`" in paragraph
    history = " ".join((REPOSITORY / "docs" / "speed-history.md").read_text().split())
    assert f"`{record['command']}`" in history
    assert f"{statistics.median(ratios):.3f}x ({min(ratios):.3f}-{max(ratios):.3f}x" in history


@pytest.mark.parametrize(("argv", "message"), [
    (["--baseline", "HEAD", "--module", "experiments.no_such_experiment"],
     "--module: expected a module of this tree to run as python -m MODULE, got 'experiments.no_such_experiment'"),
    (["--baseline", "HEAD", "--module", "no_such_package.compare"], "got 'no_such_package.compare'"),
    (["--baseline", "no-such-revision-xyz"], "--baseline: expected a git revision of"),
])
def test_a_bad_module_or_revision_is_refused_before_anything_runs(ab, capsys, monkeypatch, argv, message) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.syspath_prepend(str(REPOSITORY / "benchmarks"))  # as when the script runs
    with pytest.raises(SystemExit):
        ab.main(argv)
    assert message in capsys.readouterr().err
