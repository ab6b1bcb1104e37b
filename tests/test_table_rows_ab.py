"""Tests of ``benchmarks/table_rows_ab.py``: its report, its refusal of bad arguments, a short run
whose two envs step bit for bit alike, and that the README quotes its records."""

from __future__ import annotations

import json
import statistics

import numpy as np
import pytest
from conftest import REPOSITORY, load_benchmark

from rip_gym import _transition as tr


@pytest.fixture(scope="module")
def ab():  # type: ignore[no-untyped-def]
    return load_benchmark("table_rows_ab")


def test_the_report_gives_each_parts_median_ratio_and_range(ab) -> None:  # type: ignore[no-untyped-def]
    record = {"git": "abc1234", "num_envs": 64, "same_steps": True,
              "physics": {"distinct_ns": [9.0, 10.0, 12.0], "rows_of_n_ns": [10.0, 10.0, 10.0]},
              "step": {"distinct_ns": [50.0, 60.0, 70.0], "rows_of_n_ns": [50.0, 50.0, 50.0]}}
    report = ab.render(record)
    assert "N = 64, steps bit-equal: True" in report
    assert "physics: median ratio (rows in distinct sets / rows of N) over 3 alternating runs 1.000 (range 0.900-1.200)" in report
    assert "step: median ratio (rows in distinct sets / rows of N) over 3 alternating runs 1.200 (range 1.000-1.400)" in report


@pytest.mark.parametrize(("argv", "message"), [
    (["--num-envs", "8"], "--num-envs must be > 8, --runs >= 1 and --seconds > 0; got 8, 30, 0.5"),
    (["--runs", "0"], "got 8192, 0, 0.5"),
    (["--seconds", "0"], "got 8192, 30, 0.0"),
])
def test_bad_arguments_are_refused_before_anything_runs(ab, capsys, argv: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        ab.main(argv)
    assert message in capsys.readouterr().err


def test_rows_of_n_are_a_contiguous_copy_of_the_tables_first_columns(ab) -> None:  # type: ignore[no-untyped-def]
    from rip_gym.vector import RIPTrackVectorEnv

    env = RIPTrackVectorEnv(num_envs=16, scenario="nominal")
    env.reset(seed=0)
    table = env._coefficients.copy()
    ab.with_rows_of_n(env)
    assert env._coefficients.shape == (tr.TABLE_SIZE, 16) and env._coefficients.flags.c_contiguous
    assert np.array_equal(env._coefficients, table[:, :16])


def test_a_short_run_steps_both_layouts_alike_and_writes_its_record(ab, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "record.json"
    assert ab.main(["--num-envs", "16", "--runs", "2", "--seconds", "0.01", "--json", str(path)]) == 0
    record = json.loads(path.read_text())
    assert record["same_steps"] is True and record["row_length"] == tr.row_length(16)
    assert all(len(record[part][side]) == 2 for part in ab.PARTS for side in ("distinct_ns", "rows_of_n_ns"))
    assert "steps bit-equal: True" in capsys.readouterr().out


def test_the_readme_and_history_quote_the_table_rows_records() -> None:
    """The README's paragraph on the plant table's rows and the history's twenty-seventh round
    quote each record's median ratio and range of both parts; both records found the steps
    bit-equal and were written by the command they name."""
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    history = " ".join((REPOSITORY / "docs" / "speed-history.md").read_text().split())
    for n in (8192, 1024):
        name = f"table-rows-ab-{n}.json"
        record = json.loads((REPOSITORY / "docs" / name).read_text())
        assert record["same_steps"] and record["num_envs"] == n and f"--json docs/{name}" in record["command"]
        for part in ("physics", "step"):
            ratios = [a / b for a, b in zip(record[part]["distinct_ns"], record[part]["rows_of_n_ns"])]
            figures = f"{statistics.median(ratios):.3f}x ({min(ratios):.3f}-{max(ratios):.3f}x)"
            assert figures in readme and figures in history, (name, part, figures)
        assert f"(docs/{name})" in readme and f"({name})" in history
