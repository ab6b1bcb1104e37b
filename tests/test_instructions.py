"""Tests of ``benchmarks/instructions.py``'s parsing and arithmetic on callgrind files written here
(the valgrind runs themselves take minutes and are not run)."""

from __future__ import annotations

import json
import subprocess

import pytest
from conftest import REPOSITORY, load_benchmark

# Name compression, a relative and a starred position, a call whose inclusive cost must not count as
# the caller's own, and a callee object named first in a cob= line.
CALLGRIND = """# callgrind format
version: 1
positions: line
events: Ir
summary: 1000

ob=(1) /usr/lib/x86_64-linux-gnu/libm.so.6
fl=(1) ???
fn=(1) sin
0 100
+2 20
ob=(2) ???
fl=(2) ???
fn=(2) 0x0000000012345678
0 500
cob=(3) /venv/lib/python3.11/site-packages/numpy/_core/_multiarray_umath.so
cfi=(1)
cfn=(3) add
calls=3 0
0 120
-1 30
ob=(3)
fn=(3)
* 200
ob=(1)
fn=(1)
0 5
"""


@pytest.fixture(scope="module")
def instructions():  # type: ignore[no-untyped-def]
    return load_benchmark("instructions")


def test_parse_callgrind_counts_each_objects_own_instructions(instructions) -> None:  # type: ignore[no-untyped-def]
    total, per_object = instructions.parse_callgrind(CALLGRIND)
    assert total == 1000
    assert per_object == {
        "/usr/lib/x86_64-linux-gnu/libm.so.6": 125,
        "???": 530,  # 500 + 30, not the call's 120
        "/venv/lib/python3.11/site-packages/numpy/_core/_multiarray_umath.so": 200,
    }


def test_parse_callgrind_rejects_a_file_without_totals(instructions) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="summary"):
        instructions.parse_callgrind("events: Ir\nob=(1) /lib/libm.so.6\n0 5\n")


def test_object_groups(instructions) -> None:  # type: ignore[no-untyped-def]
    group = instructions.object_group
    assert group("???") == "compiled (numba)"
    assert group("/venv/lib/python3.11/site-packages/numpy/_core/_multiarray_umath.cpython-311.so") == "numpy"
    assert group("/usr/lib/x86_64-linux-gnu/libm.so.6") == "libm"
    assert group("/usr/lib/x86_64-linux-gnu/libc.so.6") == "C library"
    assert group("/usr/lib/x86_64-linux-gnu/ld-linux-x86-64.so.2") == "C library"
    assert group("/root/.pyenv/versions/3.11.7/lib/libpython3.11.so.1.0") == "Python"
    assert group("/root/.pyenv/versions/3.11.7/lib/python3.11/lib-dynload/_bz2.cpython-311.so") == "Python"
    assert group("/venv/lib/python3.11/site-packages/scipy.libs/libscipy_openblas.so") == "other"


def test_per_step_is_the_difference_of_the_runs_over_the_units(instructions) -> None:  # type: ignore[no-untyped-def]
    short = (1000, {"???": 600, "/usr/lib/libm.so.6": 400})
    long = (1900, {"???": 1400, "/usr/lib/libm.so.6": 450, "/usr/lib/libc.so.6": 50})
    figures = instructions.per_step(short, long, 10)
    assert figures["total"] == 90.0
    assert figures["compiled (numba)"] == 80.0 and figures["libm"] == 5.0 and figures["C library"] == 5.0
    assert figures["numpy"] == figures["Python"] == figures["other"] == 0.0
    assert sum(figures[group] for group in instructions.GROUPS) == figures["total"]
    with pytest.raises(ValueError, match="units: expected at least 1, got 0"):
        instructions.per_step(short, long, 0)


def test_markdown_reports_the_ratio(instructions) -> None:  # type: ignore[no-untyped-def]
    side = dict.fromkeys(("total", *instructions.GROUPS), 0.0)
    record = {
        "instructions": {"rip": {**side, "total": 540.0}, "cartpole": {**side, "total": 360.0},
                         "rk4": {**side, "total": 165.0}},
        "valgrind": "valgrind-3.19.0", "git": "abc1234", "config": {"num_envs": 8192, "steps": 100},
    }
    text = instructions.markdown(record)
    assert "| total | 540 | 360 |" in text
    assert "1.50x the instructions" in text and "165 instructions per episode" in text


def test_markdown_of_some_sides_reports_what_was_counted(instructions) -> None:  # type: ignore[no-untyped-def]
    side = dict.fromkeys(("total", *instructions.GROUPS), 0.0)
    record = {
        "instructions": {"rip": {**side, "total": 481.6, "numpy": 5.2}},
        "valgrind": "valgrind-3.19.0", "git": "abc1234", "config": {"num_envs": 8192, "steps": 50},
    }
    text = instructions.markdown(record)
    assert "| where | rip_gym `nominal` |\n|---|---:|\n| total | 482 |\n" in text
    assert "| numpy | 5 |" in text and "CartPole" not in text and "RK4" not in text
    record["instructions"] = {"rk4": {**side, "total": 171.0}}
    text = instructions.markdown(record)
    assert "| where |" not in text and text.endswith("171 instructions per episode and RK4 step.\n")


def test_main_counts_the_sides_asked_for_in_their_order(  # type: ignore[no-untyped-def]
    instructions, monkeypatch, tmp_path
) -> None:
    asked = []

    def measure(num_envs, steps, rk4_steps, workers=2, sides=instructions.SIDES):  # type: ignore[no-untyped-def]
        asked.append(sides)
        return {name: dict.fromkeys(("total", *instructions.GROUPS), 1.0) for name in sides}

    monkeypatch.syspath_prepend(str(REPOSITORY / "benchmarks"))  # the script imports speed from there
    monkeypatch.setattr(instructions.shutil, "which", lambda name: "/usr/bin/valgrind")
    run = subprocess.run  # the git calls of the record's provenance run as they are

    def run_valgrind_version(command, **options):  # type: ignore[no-untyped-def]
        if command[0] != "/usr/bin/valgrind":
            return run(command, **options)
        return subprocess.CompletedProcess(command, 0, "valgrind-3.19.0\n", "")

    monkeypatch.setattr(subprocess, "run", run_valgrind_version)
    monkeypatch.setattr(instructions, "measure", measure)
    monkeypatch.setattr(
        instructions, "measure_variants",
        lambda names, num_envs, steps: {name: dict.fromkeys(("total", *instructions.GROUPS), 0.5) for name in names},
    )
    assert instructions.main(["--sides", "rk4", "rip", "rk4", "--json", str(tmp_path / "record.json")]) == 0
    record = json.loads((tmp_path / "record.json").read_text())
    assert asked == [("rip", "rk4")] and record["config"]["sides"] == ["rip", "rk4"]
    assert set(record["instructions"]) == {"rip", "rk4"} and record["variants"] == {}
    arguments = [
        "--sides", "rip", "--variants", "store", "state commit", "store", "--json", str(tmp_path / "record.json")
    ]
    assert instructions.main(arguments) == 0
    record = json.loads((tmp_path / "record.json").read_text())
    assert record["config"]["variants"] == ["store", "state commit"]
    assert list(record["variants"]) == ["store", "state commit"]
    assert record["variants"]["store"]["total"] == 0.5


def test_markdown_reports_each_variant_beside_ours_unchanged(instructions) -> None:  # type: ignore[no-untyped-def]
    side = dict.fromkeys(("total", *instructions.GROUPS), 0.0)
    record = {
        "instructions": {"rip": {**side, "total": 487.5, "compiled (numba)": 470.6}},
        "variants": {"store": {**side, "total": 414.0, "compiled (numba)": 397.4}},
        "valgrind": "valgrind-3.19.0", "git": "abc1234", "config": {"num_envs": 1024, "steps": 50},
    }
    text = instructions.markdown(record)
    assert "| none (unchanged) | 470.6 | 487.5 | |\n| store | 397.4 | 414.0 | 73.2 |\n" in text


def test_measure_variants_counts_each_exported_copy(  # type: ignore[no-untyped-def]
    instructions, monkeypatch
) -> None:
    """Each variant is exported with its edit, compiled by an uncounted run and counted twice as
    ours, from its own copy; here the counts say whether the copy still has the store loop."""
    ablations = load_benchmark("ablations")
    monkeypatch.syspath_prepend(str(REPOSITORY / "benchmarks"))
    store = next(variant for variant in ablations.VARIANTS if variant.name == "store")
    primed = []

    def valgrind(options, side, num_envs, steps, scratch, source=None):  # type: ignore[no-untyped-def]
        primed.append((options, side, source.name))

    def count(side, num_envs, steps, scratch, source=None):  # type: ignore[no-untyped-def]
        assert side == "rip" and num_envs == 16
        has_store_loop = store.anchor in (source / "rip_gym" / "_transition.py").read_text()
        per_step = 100 if has_store_loop else 60
        return 1000 + per_step * steps * num_envs, {"???": 900 + per_step * steps * num_envs}

    monkeypatch.setattr(instructions, "_valgrind", valgrind)
    monkeypatch.setattr(instructions, "count", count)
    figures = instructions.measure_variants(["store", "state commit"], 16, 5)
    assert sorted(primed) == [(["--tool=none"], "rip", "variant0"), (["--tool=none"], "rip", "variant1")]
    assert figures["store"]["total"] == 60.0 and figures["store"]["compiled (numba)"] == 60.0
    assert figures["state commit"]["total"] == 100.0
    with pytest.raises(ValueError, match="unknown \\['pendulum'\\]"):
        instructions.measure_variants(["pendulum"], 16, 5)


def test_main_explains_a_missing_valgrind_and_bad_arguments(  # type: ignore[no-untyped-def]
    instructions, monkeypatch, capsys
) -> None:
    monkeypatch.setattr(instructions.shutil, "which", lambda name: None)
    with pytest.raises(SystemExit):
        instructions.main([])
    assert "valgrind: not found on PATH" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        instructions.main(["--steps", "0"])
    assert "--rk4-steps must be >= 1; got 8192, 0 and 2000" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        instructions.main(["--sides", "pendulum"])
    assert "--sides: invalid choice: 'pendulum'" in capsys.readouterr().err
    monkeypatch.setattr(instructions.shutil, "which", lambda name: "/usr/bin/valgrind")
    monkeypatch.syspath_prepend(str(REPOSITORY / "benchmarks"))
    with pytest.raises(SystemExit):
        instructions.main(["--sides", "cartpole", "--variants", "store"])
    assert "--variants: they are compared with the rip side; got --sides cartpole" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        instructions.main(["--sides", "rip", "--variants", "store", "pendulum"])
    assert "--variants: expected names among" in capsys.readouterr().err


def test_the_recorded_counts_are_the_readmes(instructions) -> None:  # type: ignore[no-untyped-def]
    """docs/instructions.json is a whole record of the script (its report renders, each side's
    groups add up to its total) and the README quotes its figures."""
    record = json.loads((REPOSITORY / "docs" / "instructions.json").read_text())
    instructions.markdown(record)
    for figures in record["instructions"].values():
        assert sum(figures[group] for group in instructions.GROUPS) == pytest.approx(figures["total"], abs=1e-6)
    rip, cartpole, rk4 = (round(record["instructions"][side]["total"]) for side in ("rip", "cartpole", "rk4"))
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    assert f"git {record['git']}) ours executes {rip} instructions per env step" in readme
    assert f"and CartPole's {cartpole} (" in readme
    assert f"The RK4 loop alone executes {rk4} per episode step" in readme


def test_the_recorded_store_count_is_the_readmes(instructions) -> None:  # type: ignore[no-untyped-def]
    """docs/instructions-store.json is a record of ``--variants store`` (its report renders) and the
    README and docs/speed-history.md quote its command and what the store loop executes."""
    record = json.loads((REPOSITORY / "docs" / "instructions-store.json").read_text())
    text = instructions.markdown(record)
    compiled = record["instructions"]["rip"]["compiled (numba)"]
    saved = compiled - record["variants"]["store"]["compiled (numba)"]
    assert f"| store | {record['variants']['store']['compiled (numba)']:.1f} |" in text
    n = record["config"]["num_envs"]
    quote = f"executes {saved:.1f} of the compiled step's {compiled:.1f} instructions per env step at N = {n}"
    for name in ("README.md", "docs/speed-history.md"):
        document = " ".join((REPOSITORY / name).read_text().split())
        assert f"`{record['command']}`" in document and quote in document, name
        assert f"instructions-store.json), git {record['git']}" in document, name
