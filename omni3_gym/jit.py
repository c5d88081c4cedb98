"""The numba decorators of every compiled function of the package, with one set of options, the notice printed
while they compile, and the intrinsics that compiled code uses for ``max``, ``min`` and ``int`` (``larger``,
``smaller``, ``as_int``: the builtins' values without a compilation of their own).

Everything here is numba's public API: ``njit(cache=True, ...)``, ``numba.extending.intrinsic``,
``numba.config`` and the dispatcher's ``compile``, ``signatures`` and ``stats``.

``compiled`` functions are compiled once per signature and cached on disk, ``helper`` ones too (they are meant
for compiled callers); ``inlined`` ones are copied into their callers by numba itself. Inlining is kept to small
functions: numba copies an inlined function's whole IR at every call site, and that cost grows faster than the
function. ``error_model="numpy"``: a division by zero gives inf or nan as in NumPy rather than raising, which
leaves out an exception path at every division (and its compile time); the simulator rejects non-finite results
itself.

The cache is numba's own, with numba's rule for when it is stale: a cached function is compiled again when its
own source file changes. Constants a compiled function reads from another module of the package (integer codes,
column numbers) are frozen into it, so after editing such a module by hand, remove the package's ``__pycache__``
folders (``python -m omni3_gym.precompile --clear``); an installed release is new files, and compiles afresh.

Where the cache cannot be written (a read-only tree and home, a full disk), the package compiles in memory and
says so once (``CacheUnavailableWarning``). With ``NUMBA_DISABLE_JIT=1`` every function runs as plain Python:
slow, but a debugger can step through the physics.
"""

from __future__ import annotations

import contextlib
import operator
import os
import sys
import threading
import warnings
from collections.abc import Callable, Iterator
from typing import Any, Literal

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import intrinsic

DISABLED = bool(nb.config.DISABLE_JIT)  # type: ignore[attr-defined]  # set from the environment at import
"""Whether numba runs every function as plain Python (``NUMBA_DISABLE_JIT=1``)."""


class CacheUnavailableWarning(UserWarning):
    """numba's on-disk cache cannot be written here, so the package's functions are compiled in memory."""


DISPATCHERS: list[Any] = []
"""Every compiled function of the package, in the order they were made (``dispatcher.signatures`` lists the
signatures each has compiled or loaded in this process)."""

_checked_folders: dict[str, bool] = {}  # cache folder -> whether a file can be written there
_memory_only_reason: list[str] = []  # why the package compiles in memory, once known


def _writable(folder: str) -> bool:
    """Whether a small file can be written in ``folder`` (it may not exist yet; numba makes it as needed)."""
    if folder not in _checked_folders:
        probe = os.path.join(folder, f".omni3_gym_probe_{os.getpid()}")
        try:
            os.makedirs(folder, exist_ok=True)
            with open(probe, "wb") as file:
                file.write(b"\0" * 4096)  # on a full disk a write fails where making an empty file may not
            os.remove(probe)
            _checked_folders[folder] = True
        except OSError as error:
            with contextlib.suppress(OSError):
                os.remove(probe)
            _checked_folders[folder] = False
            _memory_only(f"numba's cache folder {folder} cannot be written ({error.strerror or error})")
    return _checked_folders[folder]


def _memory_only(reason: str) -> None:
    if not _memory_only_reason:
        _memory_only_reason.append(reason)
        warnings.warn(
            f"omni3_gym: {reason}; compiling in memory instead, so every new process compiles again",
            CacheUnavailableWarning,
            stacklevel=4,
        )


def jit(*, inline: Literal["never", "always"] = "never") -> Callable[[Callable[..., Any]], Any]:
    """numba's ``njit`` with the package's options, cached on disk where the cache can be written."""
    options: dict[str, Any] = {"nogil": True, "error_model": "numpy", "inline": inline}

    def decorate(function: Callable[..., Any]) -> Any:
        if DISABLED:
            return nb.njit(**options)(function)  # numba hands back the Python function
        dispatcher = None
        if not _memory_only_reason:
            try:
                dispatcher = nb.njit(cache=True, **options)(function)
            except RuntimeError as error:  # numba found no folder to cache in ("no locator available")
                _memory_only(f"numba has no writable cache folder ({error})")
            else:
                if not _writable(os.path.dirname(dispatcher.stats.cache_path) or "."):
                    dispatcher = None
        if dispatcher is None:
            dispatcher = nb.njit(cache=False, **options)(function)
        DISPATCHERS.append(dispatcher)
        return dispatcher

    return decorate


compiled = jit()
helper = compiled
"""For functions that only compiled code calls (the same options as ``compiled``; the name says where it is used)."""
inlined = jit(inline="always")


NOTICE_AFTER = 0.5
"""s a first call may take before the compile notice is shown: loading cached code is faster than this."""
_notice = {"shown": False}
_notice_lock = threading.Lock()


def _show_notice() -> None:
    with _notice_lock:
        if _notice["shown"] or os.environ.get("OMNI3_GYM_QUIET"):
            return
        _notice["shown"] = True
    sys.stderr.write(
        "omni3_gym: compiling the simulator's kernels for this configuration on first use "
        "(seconds, once: they are cached for later runs)\n"
    )
    sys.stderr.flush()


@contextlib.contextmanager
def compile_notice() -> Iterator[None]:
    """Around work that may compile: one line to stderr, once per process, if it takes over ``NOTICE_AFTER`` s
    (``OMNI3_GYM_QUIET=1`` silences it)."""
    if _notice["shown"] or DISABLED:
        yield
        return
    timer = threading.Timer(NOTICE_AFTER, _show_notice)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


CHECK_CALLS = "OMNI3_GYM_CHECK_CALLS"
"""With this environment variable at ``1``, every call at an ``entry_point`` is checked against the types the
entry was bound to, and the physics validates its inputs (``tests/test_checked_calls.py`` runs the envs so)."""


def entry_point(dispatcher: Any, args: tuple[Any, ...]) -> Callable[..., Any]:
    """The compiled code of ``dispatcher`` for the types of ``args`` (loaded or compiled now if need be), to be
    called directly rather than through numba's dispatch.

    numba's dispatcher works out the types of a call's arguments on every call: some 60 ns an argument, and a
    single env's step makes a handful of calls with some 50 arguments in all. A call site whose arguments keep
    their types for good (a batch's own arrays, each made once, and its settings) calls the entry point instead.
    The entry point checks no type: an array of another dtype or layout would be read as if it had the bound one.
    So only such call sites use one, and with ``OMNI3_GYM_CHECK_CALLS=1`` every call is checked against the bound
    types, a ``TypeError`` naming the argument where one differs.

    ``args`` are the arguments of the first call; the overload is the one numba's dispatcher compiles for them.
    """
    if DISABLED:
        return dispatcher  # type: ignore[no-any-return]
    bound = tuple(nb.typeof(value) for value in args)
    with compile_notice():
        entry: Callable[..., Any] = dispatcher.compile(bound)
    if os.environ.get(CHECK_CALLS) != "1":
        return entry
    name = dispatcher.py_func.__qualname__
    expected = tuple(_type_key(value) for value in args)

    def checked(*call_args: Any) -> Any:
        if tuple(_type_key(value) for value in call_args) != expected:
            given = tuple(nb.typeof(value) for value in call_args)
            if len(given) != len(bound):
                raise TypeError(f"{name} is bound to {len(bound)} arguments, called with {len(given)}")
            wrong = next((k for k, (g, b) in enumerate(zip(given, bound, strict=True)) if g != b), None)
            if wrong is not None:
                raise TypeError(f"{name}: argument {wrong} is {given[wrong]}, but the entry is bound to {bound[wrong]}")
        return entry(*call_args)

    return checked


def _type_key(value: Any) -> Any:
    """What numba's type of an argument depends on, found faster than numba finds the type (``entry_point``'s
    check): an array's class, dtype, dimensions, layout, writeability and alignment, a tuple's entries', else
    the class."""
    if isinstance(value, np.ndarray):
        flags = value.flags
        layout = flags.c_contiguous, flags.f_contiguous, flags.writeable, flags.aligned
        return type(value), value.dtype, value.ndim, layout
    if isinstance(value, tuple):
        return tuple(_type_key(entry) for entry in value)
    return type(value)


# Python's ``max``, ``min`` and ``int`` are numba overloads, each compiled as a function of its own for every
# combination of argument types it meets; these intrinsics emit the same instructions where they are called.


def _select(compare: Any) -> Any:
    def typer(typingctx: Any, a: Any, b: Any) -> Any:
        if not all(isinstance(t, (types.Number, types.Boolean)) for t in (a, b)):
            return None
        result = typingctx.unify_types(types.unliteral(a), types.unliteral(b))
        if result is None:
            return None

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:  # pragma: no cover - in the compiler
            kind = sig.return_type
            first = context.cast(builder, args[0], sig.args[0], kind)
            second = context.cast(builder, args[1], sig.args[1], kind)
            test = context.get_function(compare, types.boolean(kind, kind))
            # Python's rule: the second argument only if it compares strictly past the first (NaN keeps the first)
            return builder.select(test(builder, (second, first)), second, first)

        return result(a, b), codegen

    return typer


@intrinsic
def _as_int(typingctx: Any, x: Any) -> Any:
    if isinstance(x, types.Integer):
        result = types.unliteral(x)
    elif isinstance(x, (types.Float, types.Boolean)):
        result = types.intp
    else:
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:  # pragma: no cover - in the compiler
        return context.cast(builder, args[0], sig.args[0], sig.return_type)

    return result(x), codegen


# ``larger(a, b)`` and ``smaller(a, b)`` are ``max`` and ``min`` of two numbers (the same value, NaNs included),
# ``as_int(x)`` is ``int(x)``: a float truncated toward zero to int64, an integer unchanged
larger: Any
smaller: Any
as_int: Any
if DISABLED:  # intrinsics run only in compiled code; as Python, the builtins they stand for
    larger, smaller, as_int = max, min, int
else:
    larger = intrinsic(_select(operator.gt))
    smaller = intrinsic(_select(operator.lt))
    as_int = _as_int
