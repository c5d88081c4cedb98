"""The numba decorators of every compiled function of the package, with one set of options, the
notice printed while they compile, and the intrinsics that compiled code uses for ``max``, ``min`` and
``int`` (``larger``, ``smaller``, ``as_int``: the builtins' values without a compilation of their own).

``compiled`` functions are compiled once per signature and cached on disk, ``helper`` ones too but
callable from compiled code only; ``inlined`` ones are copied into their callers by numba itself.
Inlining is kept to small functions: numba copies an inlined function's whole IR at every call site,
and that cost grows faster than the function.
``error_model="numpy"``: a division by zero gives inf or nan as in NumPy rather than raising, which
leaves out an exception path at every division (and its compile time); the simulator rejects
non-finite results itself.

The first step of a new configuration (task, drive, friction law, integrator) compiles its
kernels, which takes seconds; later processes load them from numba's cache. While they compile,
one line goes to stderr, once per process (``OMNI3_GYM_QUIET=1`` silences it), and a second process
compiles the step's kernels meanwhile (``compile_helper``).

While the package's functions compile, numba's typing of each call (an operator, an indexing, an intrinsic) is
answered from a memo where the same call was typed before (``TypingMemo``): the compiled code is numba's own.

Processes that share a cache folder compile each function once: a process that misses the cache takes
that function's lock (a file beside numba's index) before compiling it and releases it once the result
is saved, and one that misses meanwhile waits, then loads what the first saved (``SharedCompileCache``).
"""

from __future__ import annotations

import functools
import gc
import hashlib
import operator
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numba as nb
import numpy as np
from numba.core import caching, event, types
from numba.core.typing import signature
from numba.core.typing.typeof import Purpose
from numba.extending import intrinsic

from omni3_gym import compile_helper

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory locks; each process compiles on its own
    fcntl = None  # type: ignore[assignment]


@functools.cache
def package_source_key() -> bytes:
    """A hash of every source file of the package, read once per process.

    Numba checks a cached function against its own file only, but a compiled function also freezes the
    constants it reads from other modules (the parameter table's column numbers, the drive codes...):
    with only its own file to go by, a cache written before a change elsewhere would be loaded after it.
    The package's cached functions are stamped with this key too, so any change to the package (a new
    release, an edit) compiles them again.
    """
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.digest()


class _PackageStamped:
    """A numba cache locator for the package's functions whose source stamp adds ``package_source_key``."""

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not (getattr(py_func, "__module__", "") or "").startswith("omni3_gym"):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[misc]

    def get_source_stamp(self) -> Any:
        return (super().get_source_stamp(), package_source_key())  # type: ignore[misc]


def _numba_name(name: str) -> Any:
    """A class of numba's caching module by its public name, or by the private one of older numbas."""
    return getattr(caching, name, None) or getattr(caching, "_" + name)


_LOCATORS = [
    type(f"PackageStamped{name}", (_PackageStamped, _numba_name(name)), {})
    for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
]
# first in numba's list, so that they serve the package's functions and leave every other one as it was
_numba_name("CacheImpl")._locator_classes[:0] = _LOCATORS


DISPATCHERS: list[Any] = []
"""Every compiled function of the package, in the order they were made (``dispatcher.signatures`` lists
the signatures each has compiled or loaded in this process)."""


def jit(*, inline: Literal["never", "always"] = "never", parallel: bool = False, from_python: bool = True) -> Any:
    """numba's ``njit`` with the package's options.

    No function of the package is taken as a C callback, so none gets numba's cfunc wrapper; ``from_python``
    False leaves out the CPython wrapper too, for a function that only compiled code calls. Each wrapper is
    a function of its own to generate and optimise: together about 40 ms a function on first use.
    """
    # the wrappers' switches are numba's target options, which its type hints leave out
    wrappers: dict[str, Any] = {"no_cfunc_wrapper": True, "no_cpython_wrapper": not from_python}
    # cached on disk, but through ``SharedCompileCache``: numba's ``cache=True`` would build a plain cache first
    decorate = nb.njit(cache=False, nogil=True, error_model="numpy", inline=inline, parallel=parallel, **wrappers)

    def shared(function: Callable[..., Any]) -> Any:
        dispatcher = decorate(function)
        dispatcher._cache = SharedCompileCache(dispatcher.py_func)
        DISPATCHERS.append(dispatcher)
        return dispatcher

    return shared


LOCK_PATIENCE = 120.0
"""s a process waits for a function another process is compiling, before it compiles the function itself
(the other may be stopped: ``kill -STOP``, a debugger); no function compiles in more than a few seconds."""


def _wait_for_lock(descriptor: int, patience: float) -> bool:
    """Take the exclusive lock of the open file ``descriptor`` within ``patience`` s; whether it was taken."""
    deadline = time.monotonic() + patience
    while True:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)


class FunctionBusy(Exception):
    """Raised in a compile helper for a function another process is compiling, when it is a stage's own call."""


_locks_held = 0  # how many functions this process is compiling under their locks


def locks_held() -> int:
    """How many functions this process is compiling under their locks (``SharedCompileCache``)."""
    return _locks_held


class SharedCompileCache(caching.FunctionCache):
    """numba's on-disk cache of one function, with a lock that every process using the cache folder shares.

    A process that misses the cache takes the function's lock before compiling and releases it when the
    result is saved (or the compilation failed); one that misses while another holds it waits, then loads
    the saved result. So a compile helper and the main process, or the workers of a ``SubprocVecEnv``
    starting on a cold cache, compile each function once; and no two processes save signatures of one
    function at once (numba rewrites the function's whole index on a save: two at once can lose an entry,
    or give two signatures the same data file). Locks are ``flock``s, released by the system when their
    process ends, so a killed process leaves none behind. No deadlock: a process holds the locks of the
    functions it is compiling, a caller's and then its callees', and the call graph has no cycles.

    A compile helper does not wait for a function it calls directly (``FunctionBusy``: it goes on to its next
    stage); a callee it waits for, as its caller's compilation cannot be left halfway.
    """

    _held: int | None = None  # the descriptor of the lock file while this process compiles the function

    def saved_any(self) -> bool:
        """Whether the cache folder holds any signature of the function (numba's index of it exists)."""
        return os.path.exists(self._cache_file._index_path)

    @property
    def lock_path(self) -> str:
        """The function's lock file, beside numba's index of it."""
        return str(self._cache_file._index_path) + ".lock"

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        global _locks_held
        result = super().load_overload(sig, target_context)
        if result is not None or fcntl is None or self._held is not None:
            return result  # a hit; or no locks here; or this process compiles another signature of it already
        try:
            descriptor = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:  # a read-only cache folder: numba saves nothing there either
            return None
        patience = 0.0 if _locks_held == 0 and compile_helper.in_helper() else LOCK_PATIENCE
        if not _wait_for_lock(descriptor, patience):
            os.close(descriptor)
            if patience == 0.0:
                raise FunctionBusy(self._name)
            sys.stderr.write(
                f"omni3_gym: another process has compiled {self._name} for over {LOCK_PATIENCE:.0f} s (stopped?); "
                "compiling it here too\n"
            )
            return None
        result = super().load_overload(sig, target_context)  # which the other process may have saved meanwhile
        if result is not None:
            os.close(descriptor)  # closing the file releases its lock
            return result
        self._held = descriptor
        _locks_held += 1
        return None

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            super().save_overload(sig, data)
        finally:
            self.release()

    def release(self) -> None:
        """Release the function's lock if this process holds it."""
        global _locks_held
        if self._held is not None:
            descriptor, self._held = self._held, None
            _locks_held -= 1
            os.close(descriptor)


compiled = jit()
helper = jit(from_python=False)
"""For functions that only compiled code calls. Calling one from Python is not caught: it has no wrapper to
check its arguments, and the interpreter crashes (tests call one through a compiled function of their own)."""
inlined = jit(inline="always")


CHECK_CALLS = "OMNI3_GYM_CHECK_CALLS"
"""With this environment variable at ``1`` (the test suite sets it), every call at an ``entry_point`` is checked."""


def entry_point(dispatcher: Any, args: tuple[Any, ...]) -> Callable[..., Any]:
    """The compiled code of ``dispatcher`` for the types of ``args`` (loaded or compiled now if need be), to be
    called directly rather than through numba's dispatch.

    numba's dispatcher works out the types of a call's arguments on every call: some 60 ns an argument on the
    README's machine, and a single env's step makes a handful of calls with some 50 arguments in all. A call site
    whose arguments keep their types for good (a batch's own arrays, each made once, and its settings) calls the
    entry point instead. The entry point checks no type: an array of another dtype or layout would be read as if
    it had the bound one. So only such call sites use one, and with ``OMNI3_GYM_CHECK_CALLS=1`` every call is
    checked against the bound types, a ``TypeError`` naming the argument where one differs.

    ``args`` are the arguments of the first call; the overload is the one numba's dispatcher compiles for them.
    """
    bound = tuple(nb.typeof(value, Purpose.argument) for value in args)
    entry: Callable[..., Any] = dispatcher.compile(bound)
    if os.environ.get(CHECK_CALLS) != "1":
        return entry
    name = dispatcher.py_func.__qualname__
    expected = tuple(_type_key(value) for value in args)

    def checked(*call_args: Any) -> Any:
        if tuple(_type_key(value) for value in call_args) != expected:
            given = tuple(nb.typeof(value, Purpose.argument) for value in call_args)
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


def _is_package_compilation(ev: Any) -> bool:
    module = getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__module__", "") or ""
    return module.startswith("omni3_gym")


class _CompileNotice(event.Listener):
    """When numba compiles one of the package's functions: one line to stderr (the first time in the process),
    a compile helper started if there is none (``compile_helper``), the cyclic garbage collector paused, and
    the function's lock released if its compilation failed.

    The collector is off from the start of the outermost compilation of a package function to its end (those
    it compiles in turn included), and back on after it if it was on before. numba's compiler makes hundreds
    of thousands of objects, and the collector's passes over them took 8-11 % of realistic goal-conditioned
    navigation's first step on one core (1.4-2.2 s of 15-20 s, timed by ``gc.callbacks``); with the pause,
    0.6-0.9 s, paid when the collector is on again, and the first step took 0.94 of its time before (median
    of 8 alternated pairs). The collector being process-wide, other Python threads allocate uncollected
    meanwhile: for seconds, and for that first step some 13 MB more at its peak.
    """

    def __init__(self) -> None:
        self.shown = False
        self.depth = 0  # package compilations under way in this process, nested ones included
        self.paused_collector = False  # whether the outermost of them turned the collector off

    def on_start(self, ev: Any) -> None:
        if not _is_package_compilation(ev):
            return
        # before the pause: a helper forked here starts with the collector as it was, and no compilation
        compile_helper.on_compile()
        if self.depth == 0 and gc.isenabled():
            gc.disable()
            self.paused_collector = True
        self.depth += 1
        if not self.shown and not os.environ.get("OMNI3_GYM_QUIET"):
            self.shown = True
            sys.stderr.write(
                "omni3_gym: compiling the simulator's kernels for this configuration on first use "
                "(seconds, once: they are cached for later runs)\n"
            )
            sys.stderr.flush()

    def on_end(self, ev: Any) -> None:
        if not _is_package_compilation(ev):
            return
        self.depth -= 1
        if self.depth == 0 and self.paused_collector:
            self.paused_collector = False
            gc.enable()
        # a successful compilation keeps its lock until numba has saved it (``SharedCompileCache.save_overload``);
        # a failed one has added no overload (numba's own ``Event.is_failed`` says the opposite of its name)
        dispatcher = ev.data.get("dispatcher")
        cache = getattr(dispatcher, "_cache", None)
        if isinstance(cache, SharedCompileCache) and tuple(ev.data.get("args", ())) not in dispatcher.overloads:
            cache.release()


NOTICE = _CompileNotice()
event.register("numba:compile", NOTICE)


class TypingMemo:
    """The signatures numba's typing found for calls of its functions (operators, indexing, ``math``, intrinsics)
    in the package's compilations, by function type, argument types and keywords: each is worked out once a
    process rather than at every call site.

    numba types each call site from scratch (``BaseFunction.get_call_type``): it builds every template of the
    function, tries each with literal and then plain argument types, and raises and catches an exception for
    every one that does not fit (a float addition tries NumPy's array rule first). A compilation of the package
    makes some 5,400 such calls, of which all but about 250 repeat one already made; answered from here, the
    first step of realistic goal-conditioned navigation took 0.73-0.92 of its time on one core (median 0.85, 4
    alternated pairs) and about 0.8 on two. The answer is numba's own: a miss asks numba, and only a signature
    is kept (a failure is asked again). A function type's templates are fixed when it is made (numba gives a
    function new overloads by making a new type), and the templates' own caches (an overload's compiled
    implementation, an intrinsic's lowering) are filled by the first call, as numba would fill them. The memo is
    read and filled only while one of the package's functions compiles (``_CompileNotice.depth``): other code's
    compilations are numba's alone.
    """

    def __init__(self, notice: _CompileNotice) -> None:
        self.notice = notice
        self.signatures: dict[Any, Any] = {}
        self.hits = 0  # calls answered from the memo
        from numba.core.types.functions import BaseFunction

        self._numba_get_call_type = BaseFunction.get_call_type
        memo = self

        def get_call_type(function_type: Any, context: Any, args: Any, kws: Any, *more: Any, **named: Any) -> Any:
            if more or named:  # a numba whose typing takes more than the memo knows of: numba's own way
                return memo._numba_get_call_type(function_type, context, args, kws, *more, **named)
            return memo.call_type(function_type, context, args, kws)

        get_call_type.__wrapped__ = self._numba_get_call_type  # type: ignore[attr-defined]
        BaseFunction.get_call_type = get_call_type  # type: ignore[method-assign,assignment]

    def call_type(self, function_type: Any, context: Any, args: Any, kws: Any) -> Any:
        """numba's ``BaseFunction.get_call_type(function_type, context, args, kws)``, from the memo where it may."""
        if self.notice.depth == 0:
            return self._numba_get_call_type(function_type, context, args, kws)
        key = (function_type, context, tuple(args), tuple(sorted(kws.items())) if kws else ())
        try:
            found = self.signatures.get(key)
        except TypeError:  # an argument type that cannot be hashed: numba's own way
            return self._numba_get_call_type(function_type, context, args, kws)
        if found is not None:
            self.hits += 1
            return found
        found = self._numba_get_call_type(function_type, context, args, kws)
        if found is not None:
            self.signatures[key] = found
        return found


TYPING_MEMO = TypingMemo(NOTICE)


# Python's ``max``, ``min`` and ``int`` are numba overloads, each compiled as a function of its own for every
# combination of argument types it meets (19 compilations, 0.6-0.8 s of a navigation id's first use); these
# intrinsics emit the same instructions where they are called, with no compilation of their own.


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
            test = context.get_function(compare, signature(types.boolean, kind, kind))
            # Python's rule: the second argument only if it compares strictly past the first (NaN keeps the first)
            return builder.select(test(builder, (second, first)), second, first)

        return signature(result, a, b), codegen

    return typer


larger = intrinsic(_select(operator.gt))
"""``max(a, b)`` of two numbers in compiled code: the same value, NaNs included (compiled code only)."""
smaller = intrinsic(_select(operator.lt))
"""``min(a, b)`` of two numbers in compiled code: the same value, NaNs included (compiled code only)."""


@intrinsic
def as_int(typingctx: Any, x: Any) -> Any:
    """``int(x)`` in compiled code: a float truncated toward zero to int64, an integer unchanged."""
    if isinstance(x, types.Integer):
        result = types.unliteral(x)
    elif isinstance(x, (types.Float, types.Boolean)):
        result = types.intp
    else:
        return None

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:  # pragma: no cover - in the compiler
        return context.cast(builder, args[0], sig.args[0], sig.return_type)

    return signature(result, x), codegen
