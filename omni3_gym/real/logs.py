"""Logged runs of a real Festo Robotino: the loader of their CSV format, in SI units.

The format (``../shared/data/robotino/README.md``, from the public data set BrOleg5/research-wheel-slippage):
``;``-separated with a trailing ``;``, three header rows (name, unit, short key), then one row per sample
at about 32 Hz. The movement-direction runs have 25 columns, the motor step tests the first 13.

Conventions of ``RobotinoRun``:

- time in s from the run's start; motor speeds in rad/s on the motor side (before the 16:1 gear), with the
  log's signs; currents in A as logged, which are magnitudes (the logger never records a negative current);
- the log's motor ``k`` is the model's wheel ``k`` with the opposite sense of rotation: the wheel speed of
  eq. 2.7 is ``psi_dot_k = -motor_speed_k / G`` (``wheel_speed``). A body velocity setpoint (vx, vy, w)
  becomes the motor setpoints ``-G / r (J(0) (vx, vy) - L w)`` (checked against every run's setpoints by
  the tests);
- the camera pose in m and rad, in the world frame of the run's start: its origin is the marker's mean
  position over the samples before the wheels first turn (the robot stands still there, so the mean
  only averages the camera's noise), its x axis the robot's x axis then, its z axis up. The camera looks
  down, so its image (x right, y down, pixels of ``PIXEL_SIZE``) is the floor seen from below: the floor's
  frame is (image x, -image y). The marker's image angle (degrees) turns with the robot, and the robot's
  heading is that angle plus ``MARKER_HEADING_OFFSET``. Both are the logger's own: its local displacement
  increments (the ``dx``, ``dy`` columns, mm in the robot frame) are the image displacements in this
  frame turned by the heading (checked by the tests). Taking the image's y as the floor's would mirror
  the tracks: they would bend against the heading's turn.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from omni3_gym.params import RobotParams
from omni3_gym.reference import kinematics

GEAR_RATIO = 16.0
"""Motor : wheel, the Robotino's gear (``DCMotorParams.gear_ratio``)."""

WHEEL_RADIUS = 0.040
"""m, the Robotino's wheel radius, as in the source data set's parameters."""

CENTRE_TO_WHEEL = 0.125
"""m, the distance L from the robot's centre to each wheel."""

ROBOTINO_GEOMETRY = RobotParams(r=WHEEL_RADIUS, L=CENTRE_TO_WHEEL)
"""The logged robot's wheel radius and centre-to-wheel distance (its other fields are not used here)."""

MOTOR_SIGN = -1.0
"""The log's motor speed is ``MOTOR_SIGN * G`` times the model's wheel speed of eq. 2.7."""

PIXEL_SIZE = (1.8404619693756104e-3, 1.8371639251708984e-3)
"""m per pixel along the image's x and y (``camera_params.json``: 1.84 mm)."""

PIXEL_STD = (1.0812343098223209e-2, 1.1892857961356640e-2)
"""The camera's position noise, pixels along x and y (``camera_params.json``)."""

MARKER_HEADING_OFFSET = math.pi / 2
"""rad: the robot's heading in the floor's frame (image x, -image y) is the marker's image angle plus this."""

SPEED_SAMPLE_STEP = 2.8274
"""rad/s: the logged motor speeds come in multiples of about this (their quantisation)."""

CURRENT_SAMPLE_STEP = 0.025641
"""A: the logged currents come in multiples of this."""

MOTOR_COLUMNS = (
    "t", "m1setvel", "m2setvel", "m3setvel", "m1pos", "m2pos", "m3pos",
    "m1vel", "m2vel", "m3vel", "m1cur", "m2cur", "m3cur",
)  # fmt: skip
"""The keys of a motor step test's 13 columns, in order."""

RUN_COLUMNS = (
    "t", "xsetspeed", "ysetspeed", "setvel", "m1setvel", "m2setvel", "m3setvel", "m1pos", "m2pos", "m3pos",
    "m1vel", "m2vel", "m3vel", "m1cur", "m2cur", "m3cur", "xcur", "ycur", "rotcur", "xpos", "ypos", "ang",
    "dx", "dy", "dang",
)  # fmt: skip
"""The keys of a movement-direction run's 25 columns, in order."""

_UNIT_OF_KIND = {
    "t": "ms", "xsetspeed": "m/s", "ysetspeed": "m/s", "setvel": "rad/s", "setvel_": "rad/s", "pos_": "ticks",
    "vel_": "rad/s", "cur_": "A", "xcur": "A", "ycur": "A", "rotcur": "A", "xpos": "pix", "ypos": "pix",
    "ang": "deg", "dx": "mm", "dy": "mm", "dang": "deg",
}  # fmt: skip


def _unit(key: str) -> str:
    """The unit the format gives column ``key``: the motor columns ``m1vel``... share one per kind."""
    motor = re.fullmatch(r"m[123](setvel|pos|vel|cur)", key)
    return _UNIT_OF_KIND[motor.group(1) + "_" if motor else key]


class LogFormatError(ValueError):
    """A file that is not a Robotino log of the expected format; the message names the file and what is wrong."""


@dataclass(frozen=True, eq=False)
class RobotinoRun:
    """One logged run, in SI units (see the module's conventions). T samples; the camera fields are
    ``None`` for the motor step tests, which have no camera.

    Attributes:
        path: the file read.
        surface: the folder's name (``gray``, ``green``, ``table``, ``motor``...).
        t: (T,) s from the start of the run.
        motor_speed_set: (T, 3) rad/s, motor side, the log's signs.
        motor_speed: (T, 3) rad/s, measured, motor side (quantised in steps of ``SPEED_SAMPLE_STEP``).
        motor_current: (T, 3) A, measured magnitudes (steps of ``CURRENT_SAMPLE_STEP``).
        encoder: (T, 3) ticks, the encoder counts as logged.
        body_velocity_set: (T, 3) [m/s, m/s, rad/s], the body velocity setpoint in the robot frame; for
            the motor tests, the setpoint the motor setpoints stand for.
        pose: (T, 3) [m, m, rad], the camera pose in the start's frame (heading unwrapped), or None.
        camera: (T, 3) [pixel, pixel, degree], the camera's raw marker position and angle, or None.
        axis_current: (T, 3) A, the logger's currents on the robot's x, y and rotation axes, or None.
    """

    path: Path
    surface: str
    t: np.ndarray
    motor_speed_set: np.ndarray
    motor_speed: np.ndarray
    motor_current: np.ndarray
    encoder: np.ndarray
    body_velocity_set: np.ndarray
    pose: np.ndarray | None
    camera: np.ndarray | None
    axis_current: np.ndarray | None

    @property
    def number(self) -> int | None:
        """The run's number in its set (``exp17.csv`` is 17), or None for a file named otherwise."""
        match = re.fullmatch(r"exp(\d+)", self.path.stem)
        return int(match.group(1)) if match else None

    @property
    def wheel_speed(self) -> np.ndarray:
        """(T, 3) rad/s: the measured speeds as the model's wheel speeds psi_dot of eq. 2.7."""
        return self.motor_speed * (MOTOR_SIGN / GEAR_RATIO)

    @property
    def wheel_speed_set(self) -> np.ndarray:
        """(T, 3) rad/s: the setpoints as the model's wheel speeds."""
        return self.motor_speed_set * (MOTOR_SIGN / GEAR_RATIO)

    @property
    def speed(self) -> float:
        """m/s: the commanded translation speed (the setpoint's norm at the first sample)."""
        return float(np.hypot(*self.body_velocity_set[0, :2]))

    @property
    def direction(self) -> float:
        """rad in [0, 2 pi): the commanded direction of motion in the robot frame, at the first sample."""
        return float(np.arctan2(self.body_velocity_set[0, 1], self.body_velocity_set[0, 0]) % (2 * np.pi))

    @property
    def start_index(self) -> int:
        """The first sample at which a wheel turns (a measured motor speed is not zero), or T."""
        moving = np.flatnonzero(np.any(self.motor_speed != 0.0, axis=1))
        return int(moving[0]) if moving.size else self.t.shape[0]

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    try:
        with path.open(encoding="utf-8") as handle:
            header = [handle.readline() for _ in range(3)]
            text = handle.read()
    except UnicodeDecodeError as error:
        raise LogFormatError(f"{path}: not a text file ({error})") from None
    if not header[2]:
        raise LogFormatError(f"{path}: fewer than the three header rows (name, unit, key)")
    keys = [key.strip() for key in header[2].rstrip("\n").rstrip(";").split(";")]
    units = [unit.strip() for unit in header[1].rstrip("\n").rstrip(";").split(";")]
    if tuple(keys) not in (MOTOR_COLUMNS, RUN_COLUMNS):
        raise LogFormatError(
            f"{path}: the third header row holds the keys {keys}; expected the 13 of a motor test "
            f"({', '.join(MOTOR_COLUMNS)}) or the 25 of a direction run (those and xsetspeed, ysetspeed, ...)"
        )
    for key, unit in zip(keys, units, strict=False):
        if unit != _unit(key):
            raise LogFormatError(f"{path}: column {key!r} is in {unit!r}, expected {_unit(key)!r}")
    rows = [line.rstrip(";").split(";") for line in text.splitlines() if line.strip()]
    if not rows:
        raise LogFormatError(f"{path}: no samples after the header")
    widths = sorted({len(row) for row in rows})
    if widths != [len(keys)]:
        raise LogFormatError(f"{path}: rows of {widths} values under a header of {len(keys)} keys")
    try:
        data = np.array(rows, dtype=np.float64)
    except ValueError as error:
        raise LogFormatError(f"{path}: a sample that is not a number ({error})") from None
    if not np.all(np.isfinite(data)):
        row = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise LogFormatError(f"{path}: a non-finite value in sample {row}")
    if np.any(np.diff(data[:, 0]) <= 0.0):
        raise LogFormatError(f"{path}: time stamps that do not increase")
    return keys, data


def body_to_motor(body_velocity: np.ndarray) -> np.ndarray:
    """Motor speed setpoints (..., 3) rad/s from body velocities (..., 3) [m/s, m/s, rad/s] in the robot
    frame: the wheel speeds of eq. 2.4 for the Robotino's geometry, through the gear and the log's sign."""
    return kinematics.wheel_speeds_from_body(ROBOTINO_GEOMETRY, body_velocity) * (MOTOR_SIGN * GEAR_RATIO)


def motor_to_body(motor_speed: np.ndarray) -> np.ndarray:
    """The body velocities (..., 3) whose motor speeds (``body_to_motor``) are ``motor_speed`` (..., 3)."""
    wheel = np.asarray(motor_speed, dtype=np.float64) / (MOTOR_SIGN * GEAR_RATIO)
    return kinematics.body_velocity_from_wheel_speeds(ROBOTINO_GEOMETRY, wheel)


def _camera_pose(camera: np.ndarray, start: int) -> np.ndarray:
    x = camera[:, 0] * PIXEL_SIZE[0]
    y = -camera[:, 1] * PIXEL_SIZE[1]  # the image's y points down the floor's: the camera looks down
    heading = np.unwrap(np.radians(camera[:, 2])) + MARKER_HEADING_OFFSET
    still = slice(0, max(1, start))
    x0, y0 = float(np.mean(x[still])), float(np.mean(y[still]))
    h0 = float(np.mean(heading[still]))
    c, s = math.cos(h0), math.sin(h0)
    dx, dy = x - x0, y - y0
    return np.stack([c * dx + s * dy, -s * dx + c * dy, heading - h0], axis=1)


def load_run(path: str | Path) -> RobotinoRun:
    """Read one log (a movement-direction run or a motor step test) into a ``RobotinoRun`` in SI units.

    Raises ``FileNotFoundError`` for a missing file and ``LogFormatError`` naming the file and the fault
    for one that is not of this format.
    """
    path = Path(path)
    keys, data = _read_table(path)
    col = {key: data[:, j] for j, key in enumerate(keys)}

    def triple(prefix: str, suffix: str) -> np.ndarray:
        return np.stack([col[f"{prefix}{k}{suffix}"] for k in (1, 2, 3)], axis=1)

    motor_set = triple("m", "setvel")
    motor_speed = triple("m", "vel")
    has_camera = "xpos" in col
    if has_camera:
        body_set = np.stack([col["xsetspeed"], col["ysetspeed"], col["setvel"]], axis=1)
    else:
        body_set = motor_to_body(motor_set)
    moving = np.flatnonzero(np.any(motor_speed != 0.0, axis=1))
    start = int(moving[0]) if moving.size else data.shape[0]
    camera = np.stack([col["xpos"], col["ypos"], col["ang"]], axis=1) if has_camera else None
    return RobotinoRun(
        path=path,
        surface=path.parent.name,
        t=col["t"] * 1e-3,
        motor_speed_set=motor_set,
        motor_speed=motor_speed,
        motor_current=triple("m", "cur"),
        encoder=triple("m", "pos"),
        body_velocity_set=body_set,
        pose=_camera_pose(camera, start) if camera is not None else None,
        camera=camera,
        axis_current=np.stack([col["xcur"], col["ycur"], col["rotcur"]], axis=1) if has_camera else None,
    )


def load_folder(folder: str | Path) -> list[RobotinoRun]:
    """Every ``*.csv`` run of a folder, in the order of their run numbers (then names)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"no folder of Robotino logs at {folder}")
    paths = sorted(folder.glob("*.csv"), key=lambda p: (len(p.stem), p.stem))
    return [load_run(p) for p in paths]
