"""One environment's configuration: its keyword arguments resolved and validated once, into a frozen dataclass that
the single env, the vector env and the batch are built from."""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass
from typing import Any

from gymnasium import spaces

from omni3_gym.actuators.drives import DAMPING_PARAMETERS, as_drive
from omni3_gym.envs.action_history import check_action_history, with_history_space
from omni3_gym.params import (
    PARAMETER_GROUPS,
    DCMotorParams,
    LatencyParams,
    NoiseParams,
    ParameterSet,
    RobotParams,
    SpeedControllerParams,
    as_parameters,
    given_fields,
    is_integer,
    is_real_number,
)
from omni3_gym.physics.simulator import (
    DEFAULT_DT,
    DEFAULT_FRICTION_ITERATIONS,
    DEFAULT_INTEGRATOR,
    DEFAULT_SUBSTEPS,
    Simulator,
)
from omni3_gym.randomization import Randomization, drawn_robot_name
from omni3_gym.tasks.base import Task

RENDER_MODES = ("human", "rgb_array")
MAX_RENDER_SIZE = 4096
"""Pixels a side of a rendered frame at most: a 4096² RGB frame is 50 MB (100,000 a side ran SDL out of memory)."""


def split_task_kwargs(task_class: type[Task], kwargs: dict[str, Any], owner: str) -> dict[str, Any]:
    """The keyword arguments the task accepts; any other name raises a TypeError naming it."""
    accepted = set(inspect.signature(task_class.__init__).parameters) - {"self", "params", "dt"}
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        hints = []
        for group, cls in PARAMETER_GROUPS.items():
            named = [name for name in unknown if name in {f.name for f in dataclasses.fields(cls)}]
            if named:
                example = ", ".join(f"{name!r}: ..." for name in named)
                kind = f"is a {group} parameter" if len(named) == 1 else f"are {group} parameters"
                hints.append(f"{', '.join(named)} {kind}: pass {group}={{{example}}}")
        hint = "; " + "; ".join(hints) if hints else ""
        raise TypeError(f"{owner} got unknown argument(s) {unknown}{hint}; task arguments: {sorted(accepted)}")
    return kwargs


def episode_limit(time_limit: Any, dt: float) -> tuple[float, int | None]:
    """``(time_limit, max_episode_steps)``: the episode's length in seconds and in control periods of
    ``dt`` (rounded, at least one); ``math.inf`` for no limit, ``(inf, None)``."""
    if not is_real_number(time_limit) or math.isnan(time_limit) or time_limit <= 0:
        raise ValueError(f"time_limit must be a number of seconds > 0 (math.inf for none), got {time_limit!r}")
    if math.isinf(time_limit):
        return math.inf, None
    return float(time_limit), max(1, round(time_limit / dt))


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment is built from, resolved from its keyword arguments (``configure``).

    Attributes:
        simulator: the physics, the drive and the batch-wide settings (dt, substeps, integrator, threads).
        task: the task, with its own options.
        parameters: the nominal parameters of every group (robot, motor, controller, latency, noise).
        randomization: what is drawn at every reset (empty without ``randomize=``).
        odometry: whether the task observes the pose dead-reckoned from encoders and gyro.
        action_history: how many of the last actions the observation holds (``envs.action_history``).
        time_limit: the episode's length, s (``math.inf``: none).
        max_episode_steps: the episode's length in control periods (None: no limit).
        render_mode: None, ``"human"`` or ``"rgb_array"``.
        render_size: pixels a side of a rendered frame.
    """

    simulator: Simulator
    task: Task
    parameters: ParameterSet
    randomization: Randomization
    odometry: bool
    action_history: int
    time_limit: float
    max_episode_steps: int | None
    render_mode: str | None
    render_size: int

    @property
    def params(self) -> RobotParams:
        """The nominal robot."""
        return self.simulator.params

    @property
    def dt(self) -> float:
        """The control period, s."""
        return self.simulator.dt

    def observation_space(self) -> spaces.Space:
        """One env's observation space: the task's, with the action history appended."""
        return with_history_space(self.task.observation_space(), self.action_history)

    def with_step_limit(self, max_episode_steps: int | None) -> EnvConfig:
        """This configuration with its episodes ended at ``max_episode_steps`` steps too, where that is earlier
        than its own limit (a vector env's ``max_episode_steps``); its delays are checked against the new one."""
        if max_episode_steps is not None and (not is_integer(max_episode_steps) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}")
        limits = [int(k) for k in (max_episode_steps, self.max_episode_steps) if k is not None]
        steps = min(limits) if limits else None
        if steps == self.max_episode_steps:
            return self
        _check_delays(self.randomization, self.parameters, self.dt, self.time_limit, steps, own_limit=False)
        return dataclasses.replace(self, max_episode_steps=steps)


def _check_delays(
    randomization: Randomization,
    parameters: ParameterSet,
    dt: float,
    time_limit: float,
    steps: int | None,
    own_limit: bool = True,
) -> None:
    """A ValueError for a delay (given, or the largest ``randomize`` draws) as long as the episode of ``steps``
    steps: no action would act, or no observation after the reset arrive, before it ends."""
    if steps is None:
        return
    effects = {
        "action_delay": "no action would reach the wheels",
        "observation_delay": "no measurement would reach the policy after the reset observation",
    }
    for name, effect in effects.items():
        delay = int(randomization.largest(name, parameters))
        if delay >= steps:
            given = f"randomize[{name!r}] reaches" if name in randomization.names else f"{name} ="
            limit = f"time_limit={time_limit:g} s" if own_limit else "max_episode_steps"
            raise ValueError(
                f"{given} {delay} steps, not shorter than the episode ({steps} steps of {dt:g} s, "
                f"{limit}): {effect} before it ends"
            )


def configure(
    task_class: type[Task],
    default_time_limit: float,
    owner: str,
    *,
    robot: Any = None,
    calibrated: Any = None,
    fidelity: str = "fast",
    dt: float = DEFAULT_DT,
    substeps: int | None = None,
    integrator: str | None = None,
    friction_iterations: int = DEFAULT_FRICTION_ITERATIONS,
    actuator: str = "ideal",
    motor: Any = None,
    controller: Any = None,
    action_delay: int | None = None,
    observation_delay: int | None = None,
    noise: Any = None,
    odometry: bool = False,
    action_history: int = 0,
    randomize: Any = None,
    num_threads: int = 1,
    render_mode: str | None = None,
    render_size: int = 512,
    time_limit: float | None = None,
    **task_kwargs: Any,
) -> EnvConfig:
    """Resolve and validate an environment's keyword arguments (those of ``Omni3Env``) once; ``owner`` names the
    environment in the errors, which name the argument that is wrong.

    ``calibrated`` names a calibrated robot (``omni3_gym.real.presets.Preset``: ``robotino_gray``..., a preset
    file of your own calibration, or its ``ParameterSet``), whose robot, motor and speed loop it sets, with the
    slip contact stepped at ``fidelity`` (``presets.FIDELITIES``; it sets ``integrator`` and ``substeps``); none
    of those may be given beside it."""
    # what was set beside randomize=, which a preset's absolute range must not overwrite unseen: the caller's own
    # arguments (a calibrated robot's values are the preset's, which its randomisation is drawn around)
    given = given_fields(RobotParams, robot) | given_fields(DCMotorParams, motor)
    given |= given_fields(SpeedControllerParams, controller) | given_fields(NoiseParams, noise)
    robot, motor, controller, integrator, substeps = _calibrated(
        calibrated, fidelity, dt, actuator, robot=robot, motor=motor, controller=controller, integrator=integrator,
        substeps=substeps,
    )  # fmt: skip
    simulator = Simulator(
        robot, dt, substeps, integrator, friction_iterations, actuator, motor, controller, num_threads
    )
    time_limit, max_episode_steps = episode_limit(
        default_time_limit if time_limit is None else time_limit, simulator.dt
    )
    delays = {"action_delay": action_delay, "observation_delay": observation_delay}
    latency = LatencyParams(**{name: 0 if value is None else value for name, value in delays.items()})
    given |= frozenset(name for name, value in delays.items() if value is not None)
    noise_params = as_parameters(NoiseParams, noise, "noise")
    if not isinstance(odometry, bool):
        raise TypeError(f"odometry must be True or False, got {odometry!r}")
    history = check_action_history(action_history)
    parameters = ParameterSet(simulator.params, simulator.motor, simulator.controller, latency, noise_params)
    randomization = Randomization(randomize, simulator.drive, given)
    _check_delays(randomization, parameters, simulator.dt, time_limit, max_episode_steps)
    task = task_class(simulator.params, simulator.dt, **split_task_kwargs(task_class, task_kwargs, owner))
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {list(RENDER_MODES)} or None, got {render_mode!r}")
    whole = isinstance(render_size, int) and not isinstance(render_size, bool)
    if not whole or not 64 <= render_size <= MAX_RENDER_SIZE:
        raise ValueError(f"render_size must be an integer in [64, {MAX_RENDER_SIZE}] (pixels), got {render_size!r}")
    randomization.check(parameters)
    if simulator.drive.motorized:
        # every robot the randomisation can draw, not only the nominal one the simulator checked
        corners, drawn = randomization.extremes(parameters, DAMPING_PARAMETERS, motorized=True)
        simulator.check_motor_stability(corners, [drawn_robot_name(values) for values in drawn])
    return EnvConfig(
        simulator, task, parameters, randomization, odometry, history, time_limit, max_episode_steps, render_mode,
        render_size,
    )  # fmt: skip


def _calibrated(name: Any, fidelity: str, dt: float, actuator: Any, **given: Any) -> tuple[Any, Any, Any, str, int]:
    """``(robot, motor, controller, integrator, substeps)``: those of calibrated preset ``name`` at ``fidelity``,
    or those ``given`` (with the simulator's defaults) without one."""
    if name is None:
        if fidelity != "fast":
            raise ValueError(f"fidelity={fidelity!r} chooses how a calibrated robot is stepped: pass calibrated=NAME")
        integrator, substeps = given["integrator"], given["substeps"]
        integrator = DEFAULT_INTEGRATOR if integrator is None else integrator
        substeps = DEFAULT_SUBSTEPS if substeps is None else substeps
        return given["robot"], given["motor"], given["controller"], integrator, substeps
    from omni3_gym.real import presets

    clash = sorted(key for key, value in given.items() if value is not None)
    if clash:
        raise ValueError(
            f"calibrated={presets.describe(name)} sets the robot, motor, controller, integrator and substeps; {clash} "
            f"beside it would change the calibrated robot: leave them out (fidelity= chooses how it is stepped)"
        )
    kwargs = presets.simulator_kwargs(name, dt=dt, fidelity=fidelity)
    groups = as_drive(actuator).groups  # a drive without motors or speed loop reads neither group
    motor = kwargs["motor"] if "motor" in groups else None
    controller = kwargs["controller"] if "controller" in groups else None
    return kwargs["robot"], motor, controller, kwargs["integrator"], kwargs["substeps"]
