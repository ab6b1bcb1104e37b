"""How rip_gym's kernels are compiled: numba, LLVM's machine instruction scheduler off on x86-64.

The scheduler reorders the instructions of each basic block before register allocation. For the
transition's batch loops, whose iterations are long chains of dependent operations (the RK4
stages, each through a sine/cosine, a division and a square root), the order in which numba emits
them runs faster than the scheduler's (measured, not analysed further). With the scheduler off,
a vector-env step of 8192 episodes takes about 8 % less time on an AMD EPYC (Zen 1) host, with
the same results bit for bit (``benchmarks/vector_step_ab.py``: ``docs/scheduler-ab-8192.json``;
``docs/speed-history.md``, fifteenth round).

LLVM reads the switch (``-enable-misched``) from a process-wide option.
:class:`SourceOrderDispatcher` sets it only while numba compiles one of our functions, under numba's
compiler lock (no other numba compilation runs meanwhile), and sets it back to its default (on) when
the outermost such compilation ends, so that other compiled code in the process is compiled as
usual. Kernels loaded from numba's cache are not compiled again. A process that turns the option off
for itself finds it on again after rip_gym has compiled a kernel.
"""

from __future__ import annotations

import contextlib
import platform
from collections.abc import Callable, Iterator
from typing import Any

import llvmlite.binding as llvm
from numba.core import config
from numba.core.compiler_lock import global_compiler_lock
from numba.core.registry import CPUDispatcher

MACHINE_SCHEDULER_OPTION = "-enable-misched"
"""LLVM's command-line option that switches the machine instruction scheduler."""

# each option the library sets: (its value while our kernels compile, LLVM's default)
_SETTINGS = {MACHINE_SCHEDULER_OPTION: ("false", "true")}

SCHEDULER_OFF_MACHINES = frozenset({"x86_64", "AMD64"})
"""``platform.machine()`` values on which the scheduler is turned off (where it was measured)."""


def library_llvm_options(machine: str | None = None) -> tuple[str, ...]:
    """The LLVM options rip_gym's kernels are compiled with on ``machine`` (``platform.machine()``
    when None), as :func:`machine_scheduler_off` sets them."""
    if (platform.machine() if machine is None else machine) not in SCHEDULER_OFF_MACHINES:
        return ()
    return tuple(f"{option}={value}" for option, (value, _) in _SETTINGS.items())


_depth = [0]  # nesting of our compilations (a kernel compiles the kernels it calls inside its own)


@contextlib.contextmanager
def machine_scheduler_off(machine: str | None = None) -> Iterator[None]:
    """LLVM's machine instruction scheduler off for what numba compiles inside, on x86-64.

    Holds numba's compiler lock throughout. Nested uses keep it off; the outermost one sets it
    back on when it ends, even on an error. On other machines (``machine``: ``platform.machine()``
    when None) it only takes the lock.
    """
    with global_compiler_lock:
        options = library_llvm_options(machine)
        if _depth[0] == 0:
            for option in options:
                llvm.set_option("", option)
        _depth[0] += 1
        try:
            yield
        finally:
            _depth[0] -= 1
            if options and _depth[0] == 0:
                for option, (_, default) in _SETTINGS.items():
                    llvm.set_option("", f"{option}={default}")


class SourceOrderDispatcher(CPUDispatcher):
    """numba's CPU dispatcher, compiling each signature (and showing its assembly) inside
    :func:`machine_scheduler_off`."""

    def compile(self, sig: Any) -> Any:
        with machine_scheduler_off():
            return super().compile(sig)

    def inspect_asm(self, signature: Any = None) -> Any:
        """numba's ``inspect_asm``, which emits the assembly anew: here as it was compiled."""
        with machine_scheduler_off():
            return super().inspect_asm(signature)


def compiled(
    *, inline: bool = False, cache: bool = True
) -> Callable[[Callable[..., Any]], SourceOrderDispatcher]:
    """A decorator like ``numba.njit(cache=cache, nogil=True, error_model="numpy")`` (with
    ``inline="always"`` if ``inline``) whose dispatcher is a :class:`SourceOrderDispatcher`."""
    options: dict[str, Any] = {
        "nopython": True, "boundscheck": None, "nogil": True, "error_model": "numpy"
    }
    if inline:
        options["inline"] = "always"

    def decorate(function: Callable[..., Any]) -> SourceOrderDispatcher:
        if not callable(function) or isinstance(function, CPUDispatcher):
            raise TypeError(f"compiled() decorates a Python function; got {function!r}")
        if config.DISABLE_JIT:  # NUMBA_DISABLE_JIT=1, as numba.njit does
            return function  # type: ignore[return-value]
        dispatcher = SourceOrderDispatcher(py_func=function, locals={}, targetoptions=dict(options))
        if cache:
            dispatcher.enable_caching()
        return dispatcher

    return decorate
