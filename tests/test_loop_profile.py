"""Tests of ``benchmarks/loop_profile.py`` without perf (its profile takes a minute and needs the
tool): the listing parser, the innermost loops and their samples, the sample counts, the report and
the argument errors."""

from __future__ import annotations

import pytest
from conftest import load_benchmark

LISTING = """
/tmp/code.bin:     file format binary


Disassembly of section .data:

0000000000001000 <.data>:
    1000:	48 8b 04 24          	mov    (%rsp),%rax
    1004:	c5 fb 10 04 c7       	vmovsd (%rdi,%rax,8),%xmm0
    1009:	c4 c1 7b 11 84 d4 00 	vmovsd %xmm0,0x3000(%r12,%rdx,8)
    1010:	30 00 00
    1013:	48 83 c0 01          	add    $0x1,%rax
    1017:	48 39 c6             	cmp    %rax,%rsi
    101a:	75 e8                	jne    0x1004
    101c:	c5 fb 10 0c 24       	vmovsd (%rsp),%xmm1
    1021:	48 ff c9             	dec    %rcx
    1024:	75 da                	jne    0x1000
    1026:	eb 00                	jmp    0x1028
    1028:	c3                   	ret
"""


@pytest.fixture(scope="module")
def profile():  # type: ignore[no-untyped-def]
    return load_benchmark("loop_profile")


def test_the_listing_parser_reads_each_instruction_once(profile) -> None:  # type: ignore[no-untyped-def]
    instructions = profile.parse_listing(LISTING)
    assert [i.address for i in instructions] == [
        0x1000, 0x1004, 0x1009, 0x1013, 0x1017, 0x101A, 0x101C, 0x1021, 0x1024, 0x1026, 0x1028
    ]  # the continuation line of the long encoding at 0x1009 is not an instruction
    assert instructions[2].text == "vmovsd %xmm0,0x3000(%r12,%rdx,8)"
    assert instructions[-1].text == "ret"


def test_only_the_innermost_loop_with_enough_samples_is_kept(profile) -> None:  # type: ignore[no-untyped-def]
    instructions = profile.parse_listing(LISTING)
    samples = {0x1004: 50, 0x1009: 30, 0x101A: 5, 0x101C: 10, 0x1028: 5, 0x9999: 1000}
    total, loops = profile.innermost_loops(instructions, samples)
    assert total == 100  # samples outside the function's code do not count
    (inner,) = loops  # the outer loop 0x1000-0x1024 contains it; the forward jump is no loop
    assert (inner.start, inner.end) == (0x1004, 0x101A)
    assert (inner.instructions, inner.stack_instructions, inner.samples, inner.stack_samples) == (5, 0, 85, 0)


def test_an_outer_loop_counts_when_its_inner_loop_has_too_few_samples(profile) -> None:  # type: ignore[no-untyped-def]
    instructions = profile.parse_listing(LISTING)
    samples = {0x1000: 40, 0x101C: 59, 0x1004: 1}
    total, loops = profile.innermost_loops(instructions, samples, min_share=0.05)
    (outer,) = loops
    assert (outer.start, outer.end, outer.instructions) == (0x1000, 0x1024, 9)
    assert (outer.stack_instructions, outer.samples, outer.stack_samples) == (2, 100, 99)


def test_samples_are_counted_per_instruction_pointer(profile) -> None:  # type: ignore[no-untyped-def]
    assert profile.count_samples("    7f00001004\n7f00001004\n  7f00001009\n") == {
        0x7F00001004: 2, 0x7F00001009: 1
    }
    assert profile.count_samples("") == {}


def test_the_report_gives_each_loops_share_of_its_function(profile) -> None:  # type: ignore[no-untyped-def]
    loop = {"start": 0x40, "end": 0x80, "instructions": 20, "stack_instructions": 2, "samples": 300,
            "stack_samples": 30}
    record = {
        "git": "abc1234", "command": "python benchmarks/loop_profile.py",
        "machine": {"cpu": "CPU", "llvm_cpu": "znver3", "python": "3.11"},
        "num_envs": 8192, "seconds": 10.0, "frequency_hz": 4000, "samples": 1000,
        "functions": {"_advance": {"share": 0.6, "loops": [loop]}, "_finish_all": {"share": 0.3, "loops": []},
                      "step_and_restart": {"share": 0.01, "loops": []}},
    }
    text = profile.markdown(record)
    assert "| `_advance` | 60.0% |" in text and "| `step_and_restart` | 1.0% |" in text
    assert "| +0x40 to +0x80 | 20 | 2 | 50.0% | 10.0% |" in text  # 300 of the function's 600 samples


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--num-envs", "0"], "--num-envs: expected a positive number of sub-envs, got 0"),
        (["--seconds", "-1"], "--seconds: expected a positive duration, got -1.0"),
        (["--frequency", "0"], "--frequency: expected a positive sampling rate, got 0"),
    ],
)
def test_bad_arguments_are_refused_by_name(profile, capsys, arguments, message) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exit_info:
        profile.main(arguments)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
