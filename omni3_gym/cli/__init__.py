"""The command-line tools, installed as console scripts: ``omni3-train``, ``omni3-evaluate``, ``omni3-record``,
``omni3-export``, ``omni3-sweep`` and ``omni3-benchmark`` (each module's ``main``; ``train/*.py`` in the repository
call the same). A config is a YAML file's path or the name of one the package ships (``omni3_gym.configs``:
``omni3-train ppo_go_to_pose``)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable


def console(main: Callable[[], int], interrupted: str) -> int:
    """``main()`` as a console script: its exit status; Ctrl-C prints ``interrupted`` (what was kept) and gives
    the shell's status for it (130)."""
    try:
        return main()
    except KeyboardInterrupt:
        print(f"interrupted: {interrupted}", file=sys.stderr)
        return 128 + signal.SIGINT
