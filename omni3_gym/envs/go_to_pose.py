"""``Omni3GoToPose-v0``."""

from __future__ import annotations

from omni3_gym.envs.base import Omni3Env
from omni3_gym.tasks.go_to_pose import GoToPose


class GoToPoseEnv(Omni3Env):
    """Drive a three-omni-wheel robot by its wheel torques to a goal pose and stop there.

    ## Description
    The robot (``RobotParams``, a Robotino-class base by default) moves in a
    square arena under rigid-body dynamics (extended Rosenberg embedding,
    eq. 2.15 of the source thesis) with Coulomb friction. Each episode draws a
    start pose and a goal pose (position and heading) inside the arena.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: one entry per wheel. With the default ideal drive the applied torque is
    ``tau_max * clip(a, -1, 1)`` N·m (actions outside [-1, 1] are clipped, as
    documented here), held over the control period ``dt``. A non-finite entry
    raises ``ValueError`` naming it.

    ## Observation Space
    ``Box(-1000, 1000, (12,), float32)``:

    | index | observation | unit |
    |---|---|---|
    | 0 | goal x in the robot frame | m |
    | 1 | goal y in the robot frame | m |
    | 2 | sin of heading error (goal - robot) | - |
    | 3 | cos of heading error | - |
    | 4 | body forward velocity | m/s |
    | 5 | body lateral velocity | m/s |
    | 6 | yaw rate × 0.2 | rad/s / 5 |
    | 7-9 | wheel rim speeds ``r psi_dot`` (eq. 2.7) | m/s |
    | 10-11 | tanh(goal x, y in robot frame / 0.1 m) (fine position) | - |

    ## Rewards
    Dense (default), the sum of named terms (each in ``info`` as ``reward_<term>``),
    weights in ``reward_weights``:
    ``progress`` = 10 × gain of the potential ``-(distance + 0.2 m/rad × |heading error|)``
    (potential-based shaping, telescopes over an episode); ``distance`` = -0.05 × distance;
    ``heading`` = -0.01 × |heading error|; ``effort`` = -0.01 × mean(a²); ``time`` = 0;
    ``success`` = +10 once; ``out_of_arena`` = -10 once.
    ``reward_type="sparse"``: -1 per step, 0 on the step of success.

    ## Starting State
    Start and goal poses uniform in the arena less ``start_margin`` (0.5 m), heading
    uniform, goal at least ``min_goal_distance`` (0.3 m) away; the robot at rest.
    ``reset(options=...)`` fixes any of ``pose`` (x, y, theta), ``velocity``
    (x_dot, y_dot, theta_dot, world frame) and ``goal`` (x, y, theta).

    ## Episode End
    Terminates on success (position error < 5 cm, heading error < 5°, speed
    < 5 cm/s; ``tolerances``) or on leaving the arena (|x| or |y| > arena_size/2).
    Truncated after ``time_limit`` seconds (default 10 s: 500 steps at the default dt).

    ## Info
    ``pose``, ``velocity`` (world), ``wheel_speed`` (rad/s), ``wheel_torque`` (N·m applied),
    ``is_success``, ``reward_<term>`` per term, ``position_error`` (m), ``heading_error`` (rad),
    ``speed`` (m/s).

    ## Arguments
    ``robot`` (``RobotParams``, mapping of its fields or preset name), ``dt`` (0.02 s),
    ``substeps`` (2), ``integrator`` ("rk4"), ``friction_iterations`` (16),
    ``arena_size`` (4 m), ``reward_type``, ``reward_weights``, ``tolerances``,
    ``min_goal_distance``, ``start_margin``, ``render_mode``, ``render_size`` (512 px),
    ``time_limit`` (10 s; ``math.inf`` for none; ``env.unwrapped.max_episode_steps`` is it in steps of dt).

    ## Drive, latency, sensing, randomisation
    {drive_options}
    ``Omni3GoToPoseRealistic-v0`` sets these for a Robotino
    (``omni3_gym.registration.REALISTIC``); the README's "From the ideal model to a real drive" lists
    every option with its units and default.

    ## Version History
    - v0: initial release.

    ## Example
    >>> import gymnasium as gym, omni3_gym
    >>> env = gym.make("Omni3GoToPose-v0")
    >>> obs, info = env.reset(seed=0, options={"goal": [1.0, 0.5, 1.57]})
    """

    task_class = GoToPose
    default_time_limit = 10.0
