"""What a drive is: a class whose attributes describe it to Python and whose methods are its compiled parts.

A drive's class gives its name, what an action entry means, the parameter groups it reads and whether the robot
has motors (``Drive``'s class attributes). Its methods (``COMPILED_PARTS``) are what the steppers call in compiled
code, on an instance that compiled code makes itself (``drive = drive_class()``): how an action becomes a wheel
command, what the drive holds over a substep and the torques that gives, and its state's update at the start of
a substep and at the multirate step's ticks. ``Drive``'s methods are those of a drive without state whose command
is the torque; a drive overrides the ones it changes.

Compiled code knows each drive class as a numba type of its own (``DriveType``, through ``numba.extending``'s
``type_callable``, ``lower_builtin``, ``typeof_impl``, ``unbox`` and ``overload_method``), so a stepper is compiled
for one drive with its methods' bodies inlined, and numba caches it on disk like any other function. Under
``NUMBA_DISABLE_JIT=1`` the same methods run as plain Python.

A new drive is a module with its class (``actuators.ideal`` is the shortest) and its entry in
``actuators.drives.DRIVE_CLASSES``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba.core import types
from numba.extending import (
    NativeValue,
    lower_builtin,
    models,
    overload_method,
    register_model,
    type_callable,
    typeof_impl,
    unbox,
)

from omni3_gym.codes import BAD_COMMAND

COMPILED_PARTS = (
    "scale",
    "command_limit",
    "command_statuses",
    "begin",
    "update",
    "held",
    "torques",
    "loop_setpoints",
    "tick_constants",
    "tick",
)
"""The methods of a drive that compiled code calls (see ``Drive``)."""


class DriveType(types.Type):  # type: ignore[misc]
    """The numba type of one drive class's instances: a value with nothing in it, whose methods are the class's."""

    def __init__(self, drive_class: type[Drive]) -> None:
        self.drive_class = drive_class
        super().__init__(name=f"Drive({drive_class.__module__}.{drive_class.__qualname__})")


register_model(DriveType)(models.OpaqueModel)


def _register(drive_class: type[Drive]) -> None:
    """Let compiled code make an instance of ``drive_class`` (``drive_class()``) and take one as an argument."""
    numba_type = DriveType(drive_class)

    @type_callable(drive_class)
    def _type_call(context: Any) -> Any:
        return lambda: numba_type

    @lower_builtin(drive_class)
    def _make(context: Any, builder: Any, sig: Any, args: Any) -> Any:  # pragma: no cover - in the compiler
        return context.get_dummy_value()

    drive_class._numba_type = numba_type


def _method(name: str) -> None:
    def typer(drive: Any, *args: Any) -> Any:
        if isinstance(drive, DriveType):
            return getattr(drive.drive_class, name)
        return None

    options = {"nogil": True, "error_model": "numpy"}  # those of ``jit.jit``
    overload_method(DriveType, name, jit_options=options, strict=False, inline="always")(typer)  # type: ignore[call-arg]


for _name in COMPILED_PARTS:
    _method(_name)


@unbox(DriveType)
def _unbox(typ: Any, obj: Any, c: Any) -> Any:  # pragma: no cover - in the compiler
    return NativeValue(c.context.get_dummy_value())


@dataclass(frozen=True)
class Drive:
    """What an action means to the wheels, and the drive's compiled parts.

    The methods take and return plain numbers and tuples, and the drive's state (``actuators.motors``' layout, one
    robot's row (DRIVE_STATE_SIZE,)), in compiled code. ``row`` is one robot's parameter row (``params.Col``);
    ``held`` is what ``held`` returns; wheel speeds ``r1, r2, r3`` and ``rates`` are rad/s.
    """

    name: ClassVar[str]
    motorized: ClassVar[bool] = True
    """The robot has motors: their rotor inertia and friction join the wheels' (``derive_columns``), and the drive
    has state (``RobotBatch.drive_state``)."""
    speed_loop: ClassVar[bool] = False
    """A discrete speed loop runs on its own period (``SpeedControllerParams.period``)."""
    action_unit: ClassVar[str]
    groups: ClassVar[frozenset[str]] = frozenset({"robot", "motor", "latency", "noise"})
    """The parameter groups (``params.PARAMETER_GROUPS``) whose values change what this drive does."""
    _numba_type: ClassVar[Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _register(cls)

    # the compiled parts, as a drive without state whose command is the wheel torque has them

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        """The wheels' commands (3 numbers) from an action's entries clipped to [-1, 1]."""
        return a1, a2, a3

    def command_limit(self, row):  # pragma: no cover - compiled
        """The largest magnitude a command may have (the check of ``Simulator.step``), inf for none."""
        return np.inf

    def command_statuses(self):  # pragma: no cover - compiled
        """The step statuses (``codes``) of a command that is not finite, and of one past ``command_limit``."""
        return BAD_COMMAND, BAD_COMMAND

    def begin(self, command, drive_state):  # pragma: no cover - compiled
        """The drive's work at the start of a step, from the commands (3,) held over it."""
        return

    def update(self, row, h, period, tick, rates, command, drive_state):  # pragma: no cover
        """The drive's work at the start of a substep of ``h`` s, the ``tick``-th of its control period of
        ``period`` s, at wheel speeds ``rates`` (3,)."""
        return

    def held(self, drive_state, c1, c2, c3):  # pragma: no cover - compiled
        """What the drive holds over a substep, six numbers, from its state and the commands ``c1, c2, c3``."""
        return c1, c2, c3, 0.0, 0.0, 0.0

    def torques(self, row, held, r1, r2, r3):  # pragma: no cover - compiled
        """The wheel torques (N·m) at wheel speeds ``r1, r2, r3`` from what the drive holds."""
        return held[0], held[1], held[2]

    def loop_setpoints(self, row, command):  # pragma: no cover - compiled
        """What the multirate step holds over a control period (``physics.multirate``), from the commands (3,): the
        held values (3 numbers) and a feed-forward (3 numbers, V)."""
        return (command[0], command[1], command[2]), (0.0, 0.0, 0.0)

    def tick_constants(self, row, tick):  # pragma: no cover - compiled
        """What ``tick`` reads from ``row`` at ticks of ``tick`` s, read once a substep."""
        return ()

    def tick(self, constants, held, feedforward, loop, w1, w2, w3):  # pragma: no cover
        """One tick of the multirate step at wheel speeds ``w1, w2, w3``: the new ``loop`` (integrators, voltages
        and currents, three numbers each) and the wheel torques (3 numbers, N·m)."""
        return loop, held


@typeof_impl.register(Drive)
def _typeof(value: Drive, context: Any) -> Any:
    return type(value)._numba_type
