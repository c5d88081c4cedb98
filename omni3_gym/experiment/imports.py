"""The learners' import (torch, Stable-Baselines3) with Ctrl-C held back until it is done.

torch's start-up runs C++ (pybind11) that calls back into Python; a ``KeyboardInterrupt`` raised in such a
callback cannot unwind through the C++ frames, and the process ends with SIGABRT (``std::terminate``), no
message and exit status 134, instead of the scripts' own "interrupted during start-up" and 130. While these
imports run, a SIGINT is only noted, and raised as ``KeyboardInterrupt`` once they are done: the scripts'
usual handling then takes it.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


def import_learners() -> None:
    """Import torch and Stable-Baselines3; a SIGINT meanwhile becomes a ``KeyboardInterrupt`` after them.

    Off the main thread (where no signal handler can be set) it imports them as they are."""
    if threading.current_thread() is not threading.main_thread():
        import stable_baselines3  # noqa: F401

        return
    caught: list[int] = []

    def note(signum: int, _frame: Any) -> None:
        caught.append(signum)

    previous = signal.signal(signal.SIGINT, note)
    try:
        import stable_baselines3  # noqa: F401  (imports torch)
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt
