"""Registration of every environment id, in one place.

Each task has an ideal id (the thesis's model: wheel torques, exact state, one nominal robot), a realistic
one (``...Realistic-v0``: a Robotino-class robot as it is driven and sensed, ``REALISTIC``) and the calibrated
one (``...Realistic-v1``: the Robotino the logs describe, ``REALISTIC_V1``), the one to train for the real robot.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

# id -> (entry point, vector entry point). No max_episode_steps: each env ends its episodes by its own
# time limit in seconds (``time_limit``; 10 s, 60 s and 4 s), so that a change of dt keeps the duration;
# ``gym.make(id, max_episode_steps=N)`` adds Gymnasium's TimeLimit of N steps on top.
_TASKS: dict[str, tuple[str, str]] = {
    "Omni3GoToPose": ("omni3_gym.envs:GoToPoseEnv", "omni3_gym.envs.vector:GoToPoseVectorEnv"),
    "Omni3PathFollowing": ("omni3_gym.envs:PathFollowingEnv", "omni3_gym.envs.vector:PathFollowingVectorEnv"),
    "Omni3GoToPoseGoal": ("omni3_gym.envs:GoToPoseGoalEnv", "omni3_gym.envs.vector:GoToPoseGoalVectorEnv"),
    "Omni3Navigation": ("omni3_gym.envs:NavigationEnv", "omni3_gym.envs.vector:NavigationVectorEnv"),
    "Omni3NavigationGoal": ("omni3_gym.envs:NavigationGoalEnv", "omni3_gym.envs.vector:NavigationGoalVectorEnv"),
}

REALISTIC_NOISE: dict[str, float] = {
    # the overhead camera at rest, before the runs of the logged Robotino move (30 runs on gray):
    # 0.1 px = 0.18 mm per axis and 0.16 degrees
    "position_std": 2e-4,
    "heading_std": 3e-3,
    # the logged motor speeds come in steps of 2.83 rad/s (motor side), 0.177 rad/s at the wheel:
    # as uniform quantisation, a std of 0.177 / sqrt(12) = 0.05 rad/s
    "wheel_speed_std": 0.05,
    # the body velocity a robot measures is those wheel speeds through eq. 2.4 inverted:
    # r sqrt(2/3) 0.05 = 1.7 mm/s per axis and r 0.05 / (sqrt(3) L) = 0.009 rad/s
    "velocity_std": 2e-3,
    "yaw_rate_std": 1e-2,
    # the encoders count about 2,000 ticks per motor revolution in the logs (1,963-1,974 measured), 16:1 gear
    "encoder_ticks": 32000.0,
}

REALISTIC: dict[str, Any] = {
    "actuator": "body_velocity",  # velocity setpoints tracked by the motors' PI loops, as a Robotino is driven
    # payload, friction, motor constants, battery voltage, and the action delay: 1 or 2 steps of 20 ms, with the
    # observation's 40-60 ms in all (an action_delay given beside it is kept, and the preset draws no other)
    "randomize": "robotino",
    "observation_delay": 1,
    "noise": REALISTIC_NOISE,
}
"""The keyword arguments of every ``...Realistic-v0`` id (each can be overridden in ``gym.make``)."""

REALISTIC_RANGE_SENSOR: dict[str, float] = {
    # a low-cost planar lidar of the RPLIDAR A1 class: about 1 % of range at 1 m, and a few beams without
    # an echo on dark or glancing surfaces
    "noise_std": 0.01,
    "dropout": 0.02,
}
TASK_REALISTIC: dict[str, dict[str, Any]] = {
    "Omni3Navigation": {"range_sensor": REALISTIC_RANGE_SENSOR},
    "Omni3NavigationGoal": {"range_sensor": REALISTIC_RANGE_SENSOR},
}
"""What a task's realistic id adds to ``REALISTIC``: its own sensors."""

CALIBRATED_ACTION_HISTORY = 8
"""The actions a ``...Realistic-v1`` observation holds: those sent since the measurement it shows, at the longest
delay (7 steps of action delay, 1 of observation delay)."""

REALISTIC_V1: dict[str, Any] = {
    # the calibrated Robotino (omni3_gym.real.presets): the slip contact, the limit-surface friction, the 1 kHz
    # proportional loop with feed-forward and truncated setpoints, stepped fast; gray carpet as the nominal robot
    "calibrated": "robotino_gray",
    "actuator": "body_velocity",  # as v0: body-velocity setpoints scaled to 0.8 m/s and 3 rad/s
    # every surface's fit and beyond, and the logs' 100-140 ms dead time (randomization.PRESETS)
    "randomize": "robotino_calibrated",
    "observation_delay": 1,
    "action_history": CALIBRATED_ACTION_HISTORY,
    "noise": REALISTIC_NOISE,
}
"""The keyword arguments of every ``...Realistic-v1`` id: the robot the logs describe (each can be overridden)."""

_SPECS: dict[str, tuple[str, str, dict[str, Any]]] = {}
for _task, (_entry, _vector) in _TASKS.items():
    _SPECS[f"{_task}-v0"] = (_entry, _vector, {})
    _SPECS[f"{_task}Realistic-v0"] = (_entry, _vector, REALISTIC | TASK_REALISTIC.get(_task, {}))
    _SPECS[f"{_task}Realistic-v1"] = (_entry, _vector, REALISTIC_V1 | TASK_REALISTIC.get(_task, {}))

ENV_IDS: tuple[str, ...] = tuple(_SPECS)
IDEAL_IDS: tuple[str, ...] = tuple(f"{task}-v0" for task in _TASKS)
REALISTIC_IDS: tuple[str, ...] = tuple(f"{task}Realistic-v0" for task in _TASKS)
CALIBRATED_IDS: tuple[str, ...] = tuple(f"{task}Realistic-v1" for task in _TASKS)


def register_envs() -> None:
    for env_id, (entry_point, vector_entry_point, kwargs) in _SPECS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                vector_entry_point=vector_entry_point,
                kwargs=dict(kwargs),
            )
