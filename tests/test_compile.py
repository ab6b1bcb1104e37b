"""rip_gym._compile: the kernels compile with LLVM's machine scheduler off, only while they compile,
and the instruction order that changes leaves every result as it was."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba.core.compiler_lock import global_compiler_lock

from rip_gym import _compile
from rip_gym.dynamics import _coefficients, _rk4
from rip_gym.params import QubeServo2Params, params_to_array


def coefficients() -> tuple[float, ...]:
    """The default plant's model coefficients, as the kernels take them."""
    return tuple(float(c) for c in _coefficients(np.atleast_2d(params_to_array(QubeServo2Params())), 0))


@pytest.fixture
def set_options(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The LLVM options set, recorded instead of set."""
    recorded: list[str] = []
    monkeypatch.setattr(_compile.llvm, "set_option", lambda name, option: recorded.append(option))
    return recorded


def test_the_scheduler_is_off_inside_and_on_again_after_the_outermost_use(set_options: list[str]) -> None:
    with _compile.machine_scheduler_off("x86_64"):
        assert global_compiler_lock.is_locked()
        with _compile.machine_scheduler_off("x86_64"):  # a kernel compiling a kernel it calls
            pass
        assert set_options == ["-enable-misched=false"]
    assert set_options == ["-enable-misched=false", "-enable-misched=true"]


def test_the_scheduler_is_on_again_after_an_error(set_options: list[str]) -> None:
    with pytest.raises(ZeroDivisionError), _compile.machine_scheduler_off("AMD64"):
        1 / 0
    assert set_options == ["-enable-misched=false", "-enable-misched=true"]
    with _compile.machine_scheduler_off("AMD64"):  # the nesting count went back to 0
        pass
    assert set_options[2:] == ["-enable-misched=false", "-enable-misched=true"]


def test_other_machines_keep_llvms_defaults(set_options: list[str]) -> None:
    with _compile.machine_scheduler_off("aarch64"):
        assert global_compiler_lock.is_locked()
    assert set_options == [] and _compile.library_llvm_options("aarch64") == ()
    assert _compile.library_llvm_options("x86_64") == ("-enable-misched=false",)


def _rk4_loop(states: np.ndarray, coefficients: tuple[float, ...], steps: int) -> None:
    """RK4 steps of independent episodes in one loop, as the transition's chunks run them."""
    for _ in range(steps):
        for k in range(states.shape[0]):
            states[k, 0], states[k, 1], states[k, 2], states[k, 3] = _rk4(
                states[k, 0], states[k, 1], states[k, 2], states[k, 3], 1.5, 0.0, 0.0, 1e-3, coefficients
            )


def test_a_kernel_compiles_through_the_switch(set_options: list[str]) -> None:
    kernel = _compile.compiled(cache=False)(_rk4_loop)
    kernel(np.zeros((2, 4)), coefficients(), 1)
    expected = list(_compile.library_llvm_options())
    assert set_options[:1] == expected and set_options[-1:] == [o.replace("false", "true") for o in expected]


def test_the_instruction_order_changes_and_the_results_do_not() -> None:
    """The RK4 loop compiled as the library compiles it and with LLVM's defaults: other assembly (on
    x86-64, where the scheduler is switched off), the same states bit for bit."""
    states = np.random.default_rng(3).uniform(-3.0, 3.0, (61, 4))
    ours, default = states.copy(), states.copy()
    library_kernel = _compile.compiled(cache=False)(_rk4_loop)
    default_kernel = numba.njit(nogil=True, error_model="numpy")(_rk4_loop)  # the same but the switch
    library_kernel(ours, coefficients(), 200)
    default_kernel(default, coefficients(), 200)
    assert ours.tobytes() == default.tobytes() and np.all(np.isfinite(ours))

    def instructions(kernel: numba.core.registry.CPUDispatcher) -> list[str]:
        assembly = kernel.inspect_asm(kernel.signatures[0])
        return [line.split()[0] for line in assembly.splitlines() if line.startswith("\t") and line.split()
                and not line.split()[0].startswith(".")]

    if _compile.library_llvm_options():
        assert instructions(library_kernel) != instructions(default_kernel)


def test_compiled_refuses_what_is_not_a_function() -> None:
    with pytest.raises(TypeError, match="compiled\\(\\) decorates a Python function; got 3"):
        _compile.compiled()(3)  # type: ignore[arg-type]


def test_with_numba_jit_disabled_the_function_stays_python(monkeypatch: pytest.MonkeyPatch) -> None:
    """As ``numba.njit`` does under ``NUMBA_DISABLE_JIT=1`` (numba reads it when imported)."""
    monkeypatch.setattr(_compile.config, "DISABLE_JIT", True)
    assert _compile.compiled()(_rk4_loop) is _rk4_loop
