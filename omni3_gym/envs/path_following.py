"""``Omni3PathFollowing-v0``."""

from __future__ import annotations

from omni3_gym.envs.base import Omni3Env
from omni3_gym.tasks.path_following import PathFollowing


class PathFollowingEnv(Omni3Env):
    """Follow a closed reference path at a reference speed by wheel torques, facing along the path.

    ## Description
    Each episode draws a path (circle, figure-eight lemniscate, rounded square or a
    random smooth closed curve, randomly scaled, rotated and directed) and a
    reference speed, and starts the robot at rest near the path's start, facing along it.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``, torque ``tau_max * clip(a, -1, 1)`` N·m per wheel.

    ## Observation Space
    ``Box(-1000, 1000, (22,), float32)`` with the default five look-ahead points:

    | index | observation | unit |
    |---|---|---|
    | 0 | cross-track error (left of the path positive) | m |
    | 1 | sin of heading error (path tangent - robot heading) | - |
    | 2 | cos of heading error | - |
    | 3 | along-track speed minus reference speed | m/s |
    | 4 | speed across the path | m/s |
    | 5 | body forward velocity | m/s |
    | 6 | body lateral velocity | m/s |
    | 7 | yaw rate × 0.2 | rad/s / 5 |
    | 8-10 | wheel rim speeds ``r psi_dot`` (eq. 2.7) | m/s |
    | 11 | reference speed | m/s |
    | 12-21 | path points 0.1, 0.2, 0.3, 0.45, 0.6 m ahead, (x, y) in the robot frame | m |

    ## Rewards
    Sum of the terms (``info["reward_<term>"]``; weights in ``reward_weights``):
    ``progress`` = 5 × metres advanced along the path; ``cross_track`` = -2 × |e| (m);
    ``tracking`` = 0.1 × exp(-(e / 2 cm)²); ``heading`` = -0.05 × |heading error|;
    ``speed`` = -0.5 × |along-track speed - reference|; ``effort`` = -0.01 × mean(a²);
    ``completion`` = +10 once; ``off_path`` = -10 once.

    ## Starting State
    The path's start point and tangent heading, perturbed by ``start_noise`` (2 cm, 0.05 rad),
    at rest. ``reset(options=...)`` may fix ``pose``, ``velocity``, ``speed`` (m/s) and
    ``path``: a family name, or a mapping ``{"family": ..., <family parameters>,
    "rotation": rad, "reverse": bool, "offset": (x, y)}``, or ``{"points": (P, 2) array}`` (P >= 3, a
    closed polyline). A path must be at least ``MIN_PATH_LENGTH`` (1 cm) long and lie within ±100 m
    (``POSE_LIMIT``) on each axis once placed; anything else is an error that names the key.

    ## Episode End
    Terminates with success after ``laps`` (1) laps of progress, or when the cross-track
    error exceeds ``max_cross_track_error`` (0.5 m). Truncated after ``time_limit`` seconds
    (default 60 s: 3,000 steps at the default dt).

    ## Info
    As every robot env (``pose``, ``velocity``, ``wheel_speed``, ``wheel_torque``,
    ``is_success``, ``reward_<term>``), plus ``cross_track_error`` (m, signed),
    ``heading_error`` (rad), ``progress`` (fraction of the laps) and ``along_track_speed`` (m/s).

    ## Arguments
    Simulator arguments as ``Omni3GoToPose-v0``; ``path_families``, ``speed`` (m/s or a
    (low, high) range, default (0.2, 0.8)), ``laps``, ``max_cross_track_error``,
    ``lookahead``, ``start_noise``, ``reward_weights``; ``time_limit`` (60 s).

    ## Drive, latency, sensing, randomisation
    {drive_options}
    ``Omni3PathFollowingRealistic-v0`` sets these for a Robotino
    (``omni3_gym.registration.REALISTIC``); the README's "From the ideal model to a real drive" lists
    every option with its units and default.

    ## Version History
    - v0: initial release.

    ## Example
    >>> import gymnasium as gym, omni3_gym
    >>> env = gym.make("Omni3PathFollowing-v0", path_families=["circle"], speed=0.3)
    >>> obs, info = env.reset(seed=0, options={"path": {"family": "figure_eight", "size": 1.5}})
    """

    task_class = PathFollowing
    default_time_limit = 60.0
