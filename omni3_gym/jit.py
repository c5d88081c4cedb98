"""The numba decorators of every compiled function of the package, with one set of options, and
the notice printed while they compile.

``compiled`` functions are compiled once per signature and cached on disk; ``inlined`` ones are
copied into their callers by numba itself. Inlining is kept to small helpers: numba copies an
inlined function's whole IR at every call site, and that cost grows faster than the function.
``error_model="numpy"``: a division by zero gives inf or nan as in NumPy rather than raising, which
leaves out an exception path at every division (and its compile time); the simulator rejects
non-finite results itself.

The first step of a new configuration (task, drive, friction law, integrator) compiles its
kernels, which takes seconds; later processes load them from numba's cache. While they compile,
one line goes to stderr, once per process (``OMNI3_GYM_QUIET=1`` silences it).
"""

from __future__ import annotations

import os
import sys
from typing import Any, Literal

import numba as nb
from numba.core import event


def jit(*, inline: Literal["never", "always"] = "never", parallel: bool = False) -> Any:
    """numba's ``njit`` with the package's options."""
    return nb.njit(cache=True, nogil=True, error_model="numpy", inline=inline, parallel=parallel)


compiled = jit()
inlined = jit(inline="always")


class _CompileNotice(event.Listener):
    """Writes one line to stderr when numba first compiles one of the package's functions."""

    def __init__(self) -> None:
        self.shown = False

    def on_start(self, ev: Any) -> None:
        if self.shown or os.environ.get("OMNI3_GYM_QUIET"):
            return
        module = getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__module__", "") or ""
        if module.startswith("omni3_gym"):
            self.shown = True
            sys.stderr.write(
                "omni3_gym: compiling the simulator's kernels for this configuration on first use "
                "(seconds, once: they are cached for later runs)\n"
            )
            sys.stderr.flush()

    def on_end(self, ev: Any) -> None:
        pass


NOTICE = _CompileNotice()
event.register("numba:compile", NOTICE)
