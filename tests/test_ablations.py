"""Tests of ``benchmarks/ablations.py`` without compiling its copies (about 20 s each): every
variant's edit still fits ``rip_gym/_transition.py`` as it is and changes only what it names, the
copies are renamed packages, bad names and anchors are refused, and the timing and report run on
the cached transition itself."""

from __future__ import annotations

import ast
import json
import math
import sys
import shlex
import textwrap

import numpy as np
import pytest
from conftest import REPOSITORY, load_benchmark

from rip_gym import _transition as tr

SOURCE = (REPOSITORY / "rip_gym" / "_transition.py").read_text()


@pytest.fixture(scope="module")
def ablations():  # type: ignore[no-untyped-def]
    return load_benchmark("ablations")


def _changed_lines(before: str, after: str) -> list[tuple[str, str]]:
    return [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]


def _loops(ablations) -> list:  # type: ignore[no-untyped-def]
    return [variant for variant in ablations.VARIANTS if "range(0)" in variant.replacement]


def _columns(ablations) -> list:  # type: ignore[no-untyped-def]
    return [variant for variant in ablations.VARIANTS if not variant.replacement]


def test_every_loop_variant_makes_one_chunk_loop_run_no_iteration(ablations) -> None:  # type: ignore[no-untyped-def]
    loops = _loops(ablations)
    assert len(loops) == 16 and len({variant.name for variant in ablations.VARIANTS}) == len(ablations.VARIANTS)
    assert {variant.part for variant in loops} == {"physics", "outputs"}
    for variant in loops:
        edited = variant.apply(SOURCE)
        compile(edited, "_transition.py", "exec")
        changed = _changed_lines(SOURCE, edited)
        assert len(changed) == 1, variant.name
        before, after = changed[0]
        assert before.strip() == "for k in range(m):" and after == before.replace("range(m)", "range(0)")


def test_the_column_variants_leave_only_their_columns_of_out_unwritten(ablations) -> None:  # type: ignore[no-untyped-def]
    removed = {}
    for variant in _columns(ablations):
        edited = variant.apply(SOURCE)
        compile(edited, "_transition.py", "exec")
        assert len(edited.splitlines()) < len(SOURCE.splitlines())
        removed[variant.name] = [line.split("=")[0].strip() for line in variant.anchor.splitlines()]
    assert removed == {
        "out's state and measurement columns": ["out[i, 0], out[i, 1], out[i, 2], out[i, 3]", "out[i, 4], out[i, 5]"],
    }
    assert tr.OUT_SIZE == 12  # the other 6 columns stay written


def test_the_chunk_variants_change_only_the_number_of_episodes_per_chunk(ablations) -> None:  # type: ignore[no-untyped-def]
    chunks = [variant for variant in ablations.VARIANTS if variant.part == "transition"]
    assert len(chunks) + len(_loops(ablations)) + len(_columns(ablations)) == len(ablations.VARIANTS)
    assert tr._CHUNK == 512  # as the variants' names say
    for variant in chunks:
        size = int(variant.name.split()[2])
        assert variant.name == f"chunks of {size} episodes, not 512" and size != tr._CHUNK
        assert _changed_lines(SOURCE, variant.apply(SOURCE)) == [
            ("_CHUNK = 512  # episodes per chunk of the batch-first loops",
             f"_CHUNK = {size}  # episodes per chunk of the batch-first loops")
        ]


def test_an_anchor_found_other_than_once_is_refused_with_the_variants_name(ablations) -> None:  # type: ignore[no-untyped-def]
    variant = ablations.loop_left_out("RK4", "physics", "            for k in range(m):\n                c = (")
    with pytest.raises(ValueError, match="variant 'RK4': expected its anchor once in _transition.py, found it 0"):
        variant.apply("def f():\n    pass\n")
    with pytest.raises(ValueError, match="found it 2 times"):
        variant.apply(variant.anchor + variant.anchor)
    with pytest.raises(ValueError, match=r"anchor: expected its first line to hold 'for k in range\(m\):'"):
        ablations.loop_left_out("x", "physics", "    for i in range(n):\n")


def test_select_names_the_unknown_variants(ablations) -> None:  # type: ignore[no-untyped-def]
    assert [variant.name for variant in ablations.select(["store", "RK4"])] == ["store", "RK4"]
    assert ablations.select(None) == list(ablations.VARIANTS)
    with pytest.raises(ValueError, match=r"variants: expected names among .*got unknown \['rk4'\]"):
        ablations.select(["RK4", "rk4"])


def test_main_rejects_bad_arguments_before_measuring(ablations, capsys) -> None:  # type: ignore[no-untyped-def]
    for argv, message in [
        (["--rounds", "0"], "--num-envs, --rounds and --calls must be >= 1; got 8192, 0, 100"),
        (["--variants", "nothing"], "got unknown ['nothing']"),
    ]:
        with pytest.raises(SystemExit):
            ablations.main(argv)
        assert message in capsys.readouterr().err


def test_a_copy_is_this_trees_package_renamed_with_its_edit(ablations, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setitem(sys.modules, "vector_step_ab", load_benchmark("vector_step_ab"))
    variant = ablations.select(["store"])[0]
    package = ablations.export_variant(variant, tmp_path, "rip_gym_ablation_1")
    assert package == tmp_path / "rip_gym_ablation_1" and not (tmp_path / "rip_gym").exists()
    assert sorted(path.name for path in package.glob("*.py")) == sorted(
        path.name for path in (REPOSITORY / "rip_gym").glob("*.py")
    )
    transition = (package / "_transition.py").read_text()
    assert "    for k in range(0):\n        i = k if every_episode else rows[k]\n        _store_outputs(" in transition
    assert "from rip_gym_ablation_1.dynamics import" in transition and "from rip_gym." not in transition
    assert not list(package.rglob("*.nbi"))  # the copy compiles afresh, from its own source


def test_timing_and_report_on_the_transition_itself(ablations, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Each part of the cached transition, run from the restored warm state, does what it names
    (a chunked batch: more than ``_FEW`` episodes); the report's savings are the reference's time
    less the variant's."""
    monkeypatch.setitem(sys.modules, "speed", load_benchmark("speed"))
    n = tr._FEW + 5
    rng = np.random.default_rng(0)
    state = {
        "states": rng.normal(0.0, 0.1, (n, 4)), "estimator": np.zeros((n, 4)), "episode": np.zeros((n, 2)),
        "commands": np.zeros((2, n)), "noise": np.zeros((n, 1, 2)), "disturbances": np.zeros((n, 0, 4)),
        "coefficients": np.ones((tr.TABLE_SIZE, n)), "cfg": np.zeros(tr.CFG_SIZE),
    }
    state["cfg"][[tr.CFG_PHYSICS_DT, tr.CFG_SUBSTEPS, tr.CFG_DECIMATION]] = 1e-3, 1.0, 1.0
    subject = ablations.Subject(tr, state)
    subject.call("physics")()
    assert subject.arrays["episode"][:, tr.EPISODE_STEPS].tolist() == [1.0] * n
    assert not np.array_equal(subject.arrays["states"], state["states"])
    out = subject.written["out"]
    out[:] = np.nan
    subject.call("outputs")()
    np.testing.assert_array_equal(out[:, tr.OUT_STATE], subject.arrays["states"])
    subject.restore()
    np.testing.assert_array_equal(subject.arrays["states"], state["states"])
    assert state["episode"][:, tr.EPISODE_STEPS].tolist() == [0.0] * n  # the warm state itself untouched

    with pytest.raises(ValueError, match=r"part: expected one of \('physics', 'outputs', 'transition'\), got 'rk4'"):
        subject.call("rk4")
    figures = ablations.time_subjects({ablations.REFERENCE: subject}, calls=2, rounds=2)
    assert list(figures[ablations.REFERENCE]) == list(ablations.PARTS)
    assert all(0.0 < value < math.inf for value in figures[ablations.REFERENCE].values())
    record = {
        "figures": {ablations.REFERENCE: {"physics": 30.0, "outputs": 18.0, "transition": 48.0},
                    "store": {"physics": 30.5, "outputs": 10.0, "transition": 40.5}},
        "parts": {"store": "outputs"},
        "config": {"num_envs": 8192, "rounds": 15, "calls": 100, "scenario": "nominal"},
        "git": "abc1234",
    }
    report = ablations.markdown(json.loads(json.dumps(record)))
    assert "fastest of 15 rounds of 100 calls (git abc1234)" in report
    assert "| store | outputs | 30.5 | 10.0 | 40.5 | 8.0 | 7.5 |" in report
    assert "The run's noise: the physics of the variants that change the outputs took 30.5-30.5 ns against the " \
           "reference's 30.0." in report
    assert ablations.untouched_spread(record) == {"physics": (30.5, 30.5)}


def test_the_recorded_ablations_are_the_readmes(ablations) -> None:  # type: ignore[no-untyped-def]
    """docs/ablations.json is a whole record of the script (its report renders, every variant of
    the script in it) and the README quotes its savings and its noise."""
    record = json.loads((REPOSITORY / "docs" / "ablations.json").read_text())
    current = [name for name in record["parts"] if name not in ablations.RETIRED_VARIANTS]
    assert current == [variant.name for variant in ablations.VARIANTS]
    assert not set(ablations.RETIRED_VARIANTS) & {variant.name for variant in ablations.VARIANTS}
    report = ablations.markdown(record)
    readme = " ".join((REPOSITORY / "README.md").read_text().split())
    saved = ablations.savings(record)
    assert f"(docs/ablations.json), git {record['git']})" in readme
    assert record["config"]["num_envs"] == 8192 and f"rounds of {record['config']['calls']} calls" in report
    assert record["config"]["seed"] == ablations.SEED
    reference = record["figures"][ablations.REFERENCE]["transition"]
    sines = saved["reference sine and cosine"], saved["observed angle's sine and cosine"]
    outputs = "reference, errors, reward, termination"
    quoted = (
        f"Of the transition's {reference:.1f} ns per env step, leaving out the RK4 loop saves {saved['RK4']:.1f} ns "
        f"and the outputs' store loop {saved['store']:.1f}; their two sine/cosine loops "
        f"{sines[0]:.1f} and {sines[1]:.1f}, their load loop {saved['load']:.1f} and their loop of the reference, "
        f"errors, reward and termination {saved[outputs]:.1f}; none of the other ten loops saves more than"
    )
    assert quoted in readme, quoted
    named = ("RK4", "store", "load", "reference sine and cosine", "observed angle's sine and cosine", outputs)
    others = [saved[variant.name] for variant in _loops(ablations) if variant.name not in named]
    assert len(others) == 10 and f"saves more than {max(others):.1f}." in readme
    assert max(others) < min(saved[name] for name in named)
    noise = ablations.untouched_spread(record)["physics"]
    untouched = record["figures"][ablations.REFERENCE]["physics"]
    assert f"only the outputs took {noise[0]:.1f}-{noise[1]:.1f} ns against the unchanged copy's {untouched:.1f}." \
        in readme
    columns = [variant.name for variant in _columns(ablations)] + list(ablations.RETIRED_VARIANTS)
    assert f"unwritten saves {saved[columns[0]]:.1f} ns, and its reward, termination, physics-error and " in readme
    assert f"of their own) {saved[columns[1]]:.1f} ns: under 3 % of the transition each" in readme
    assert all(abs(saved[name]) < 0.03 * reference for name in columns)
    chunks = [record["figures"][variant.name]["transition"] for variant in ablations.VARIANTS
              if variant.part == "transition"]
    assert ("With chunks of 128, 256 or 1024 episodes instead of 512 the transition takes "
            f"{chunks[0]:.1f}, {chunks[1]:.1f} and {chunks[2]:.1f} ns.") in readme


def _stores_of_store_outputs(ablations) -> dict[tuple[str, int], str]:  # type: ignore[no-untyped-def]
    """What ``_store_outputs``, called as the store loop calls it, writes to each column of ``out``
    and of the observations: {(array, column): value, written for episode k of the chunk}."""
    function = next(
        node for node in ast.parse(SOURCE).body
        if isinstance(node, ast.FunctionDef) and node.name == "_store_outputs"
    )
    loop = ast.parse(textwrap.dedent(ablations._STORE_LOOP)).body[0]
    call = loop.body[1].value  # type: ignore[attr-defined]
    arguments = {  # the store loop's arguments, for episode k of the chunk (i = k)
        parameter.arg: "k" if ast.unparse(argument) == "i" else ast.unparse(argument)
        for parameter, argument in zip(function.args.args, call.args, strict=True)
    }
    stores = {}
    for node in ast.walk(function):
        if not isinstance(node, ast.Assign):
            continue
        target_node = node.targets[0]
        targets = target_node.elts if isinstance(target_node, ast.Tuple) else [target_node]
        values = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
        for target, value in zip(targets, values, strict=True):
            array, column = target.value.id, target.slice.elts[1]  # type: ignore[attr-defined]
            index = column.value if isinstance(column, ast.Constant) else getattr(tr, column.id)
            written = arguments.get(ast.unparse(value), ast.unparse(value).replace("[i,", "[k,"))
            stores[(array, index)] = written
    return stores


def test_the_layout_variants_store_what_the_store_loop_stores(ablations) -> None:  # type: ignore[no-untyped-def]
    """Each layout variant keeps the store loop for indexed chunks as it is and, for a chunk of
    every episode, stores every column of out (and of the observations, or those row by row) once,
    with the value ``_store_outputs`` stores there: the same values and bytes, in another order."""
    stores = _stores_of_store_outputs(ablations)
    assert stores.pop(("episode", tr.EPISODE_TRACKING_START)) == "t0[k]"
    out = {j: value for (array, j), value in stores.items() if array == "out"}
    assert dict(enumerate(ablations.OUT_COLUMNS)) == out
    assert len(ablations.OUT_COLUMNS) == tr.OUT_SIZE
    observations = {j: value for (array, j), value in stores.items() if array == "observations"}
    assert dict(enumerate(ablations.OBSERVATION_COLUMNS)) == observations
    assert len(ablations.OBSERVATION_COLUMNS) == tr.OBSERVATION_SIZE
    names = ["out stored by columns", "out and observations stored by columns"]
    assert [variant.name for variant in ablations.LAYOUT_VARIANTS] == names
    assert ablations.select(names) == list(ablations.LAYOUT_VARIANTS)
    assert not set(ablations.LAYOUT_VARIANTS) & set(ablations.VARIANTS)  # only when named
    for variant in ablations.LAYOUT_VARIANTS:
        assert variant.part == "outputs" and variant.anchor == ablations._STORE_LOOP
        edited = variant.apply(SOURCE)
        compile(edited, "_transition.py", "exec")
        branch, indexed = variant.replacement.split("    else:\n")
        assert indexed == textwrap.indent(ablations._STORE_LOOP, "    ")
        assert branch.count("for k in range(m):") == 1 + tr.OUT_SIZE + (
            tr.OBSERVATION_SIZE if "observations" in variant.name else 1
        )
        for j, value in enumerate(ablations.OUT_COLUMNS):
            assert branch.count(f"by_columns[{j}, k] = {value}\n") == 1
        by_columns = "observations" in variant.name
        for j, value in enumerate(ablations.OBSERVATION_COLUMNS):
            store = f"observed[{j}, k]" if by_columns else f"observations[k, {j}]"
            assert branch.count(f"{store} = {value}\n") == 1


def test_the_recorded_store_layouts_are_the_readmes(ablations) -> None:  # type: ignore[no-untyped-def]
    """docs/ablations-store-layout.json is a record of the store loop and the two layout variants,
    its command reruns it, and the README and the speed history quote its figures and what they
    show: storing by columns saves less than half of what leaving the store loop out saves."""
    record = json.loads((REPOSITORY / "docs" / "ablations-store-layout.json").read_text())
    names = ["store", *(variant.name for variant in ablations.LAYOUT_VARIANTS)]
    assert list(record["parts"]) == names and record["config"]["num_envs"] == 8192
    assert shlex.split(record["command"])[2:] == [
        "--variants", *names, "--rounds", str(record["config"]["rounds"]),
        "--json", "docs/ablations-store-layout.json",
    ]
    ablations.markdown(record)
    outputs = {name: times["outputs"] for name, times in record["figures"].items()}
    by_columns, with_observations = (outputs[variant.name] for variant in ablations.LAYOUT_VARIANTS)
    unchanged, left_out = outputs[ablations.REFERENCE], outputs["store"]
    saved = ablations.savings(record, "outputs")
    assert max(saved[variant.name] for variant in ablations.LAYOUT_VARIANTS) < 0.5 * saved["store"]
    transition = record["figures"][ablations.REFERENCE]["transition"]
    for document, quote in [
        ("README.md", f"([`docs/ablations-store-layout.json`](docs/ablations-store-layout.json), git "
                      f"{record['git']}), the outputs took {by_columns:.1f} ns per env step with `out` stored "
                      f"by columns and {with_observations:.1f} ns with the observations too, against "
                      f"{unchanged:.1f} ns unchanged and {left_out:.1f} ns with the store loop left out. So "
                      f"storing by columns takes off a quarter to a third of the loop's {saved['store']:.1f} "
                      f"ns, and about 3 % of the transition's {transition:.1f} ns"),
        ("docs/speed-history.md", f"git {record['git']}, `--rounds {record['config']['rounds']}`): the outputs "
                                  f"took {by_columns:.1f} ns per env step with `out` stored by columns and "
                                  f"{with_observations:.1f} with the observations too, against {unchanged:.1f} "
                                  f"unchanged and {left_out:.1f} with the store loop left out: storing by "
                                  f"columns takes off a quarter to a third of the loop's {saved['store']:.1f} ns"),
    ]:
        text = " ".join((REPOSITORY / document).read_text().split())
        assert quote in text, (document, quote)
    fractions = [saved[variant.name] / saved["store"] for variant in ablations.LAYOUT_VARIANTS]
    assert 0.2 <= min(fractions) and max(fractions) <= 1 / 3  # "a quarter to a third", rounded
    shares = [saved[variant.name] / transition for variant in ablations.LAYOUT_VARIANTS]
    assert 0.02 <= min(shares) and max(shares) < 0.04  # "about 3 %"
