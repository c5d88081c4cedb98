"""``Omni3Navigation-v0``."""

from __future__ import annotations

from omni3_gym.envs.base import Omni3Env
from omni3_gym.tasks.navigation import Navigation


class NavigationEnv(Omni3Env):
    """Drive a three-omni-wheel robot by its wheel torques to a goal among obstacles, seen by a range sensor.

    ## Description
    A square walled arena (``arena_size``, 5 m) holds static obstacles, circles and boxes at any angle,
    drawn anew each episode (``difficulty``: "sparse" 3-5, "medium" 8-12, "cluttered" 16-24 of them).
    The robot, a disc of ``robot_radius`` (0.185 m) on the thesis's dynamics, starts at rest and must
    bring its centre within 10 cm of a goal position at least ``min_goal_distance`` (2 m) away, which is
    reachable (checked on a 10 cm occupancy grid: ``omni3_gym.tasks.obstacles``). An omnidirectional base can
    slide past an obstacle without turning; the heading is free.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: one entry per wheel, torque ``tau_max * clip(a, -1, 1)`` N·m with the
    default ideal drive. A non-finite entry raises ``ValueError`` naming it.

    ## Observation Space
    ``Box((B + 8,), float32)``, B the number of beams (32 by default):

    | index | observation | unit |
    |---|---|---|
    | 0 .. B-1 | range of beam b / max_range, beam b at ``2 pi b / B`` from the heading (counter-clockwise) | - |
    | B, B+1 | goal x, y in the robot frame | m |
    | B+2, B+3 | body forward, lateral velocity | m/s |
    | B+4 | yaw rate × 0.2 | rad/s / 5 |
    | B+5 .. B+7 | wheel rim speeds ``r psi_dot`` (eq. 2.7) | m/s |

    The range sensor (``range_sensor``: ``RangeSensorParams`` fields ``beams``, ``fov``, ``max_range``
    (4 m), ``noise_std``, ``dropout``) scans from the true pose; the goal and the motion come from the
    measured state.

    ## Rewards
    Dense (default), the sum of named terms (each in ``info`` as ``reward_<term>``), ``reward_weights``:
    ``progress`` = 10 × the distance to the goal gained; ``time`` = 0; ``effort`` = -0.01 × mean(a²);
    ``proximity`` = -0.1 × (1 - clearance / ``safety_distance``) within 0.25 m of a surface;
    ``speed`` = -1 × the speed above ``speed_limit`` (0.8 m/s), m/s; ``success`` = +10 once;
    ``collision`` = -50 once. ``reward_type="sparse"``: +1 on success, -1 on a
    collision, 0 otherwise.

    ## Starting State
    The robot at rest at a uniform start, heading uniform, at least 0.1 m (``start_clearance``) more than
    its radius from every surface, as is the goal. ``reset(options=...)`` fixes any of ``obstacles``
    (a list of circles ``(x, y, radius)`` and boxes ``(x, y, half_length, half_width, angle)``; ``[]``
    for none), ``pose`` (x, y, theta), ``goal`` (x, y) and ``velocity`` (world frame); what is not fixed
    is drawn to fit what is.

    ## Episode End
    Terminates on success (the centre within ``tolerances["position"]`` = 0.1 m of the goal) or on a
    collision (the disc touches an obstacle or a wall). With ``collision="contact"`` the robot is stopped
    at the surface instead (its velocity into it removed) and the episode goes on; each step in contact
    counts as a collision. Truncated after ``time_limit`` seconds (default 20 s: 1,000 steps at the
    default dt).

    ## Info
    ``pose``, ``velocity`` (world), ``wheel_speed`` (rad/s), ``wheel_torque`` (N·m), ``is_success``,
    ``reward_<term>`` per term, ``position_error`` (m to the goal), ``clearance`` (m from the disc to the
    nearest surface, negative when overlapping), ``collision`` (1.0 on a step with a collision).

    ## Arguments
    ``robot``, ``dt`` (0.02 s), ``substeps``, ``integrator``, ``friction_iterations`` as the other
    tasks; ``difficulty``, ``num_obstacles`` (an integer or a range), ``circle_radius`` ((0.15, 0.35) m),
    ``box_half_size`` ((0.1, 0.4) m), ``box_fraction`` (0.5), ``arena_size``, ``robot_radius``,
    ``min_goal_distance``, ``start_clearance``, ``grid_cell`` (0.1 m), ``range_sensor``, ``collision``,
    ``reward_type``, ``reward_weights``, ``tolerances``, ``safety_distance``, ``speed_limit``, ``render_mode``,
    ``render_size``, ``time_limit`` (20 s). ``arena_size / grid_cell`` is at most 2,000 cells a side
    (``MAX_GRID_SIDE``: the reachability check's grid is drawn again at every reset).

    ## Drive, latency, sensing, randomisation
    {drive_options}
    ``Omni3NavigationRealistic-v0`` sets these for a Robotino (``omni3_gym.registration.REALISTIC``) and
    gives the range sensor 1 cm of noise and 2 % dropout.

    ## Version History
    - v0: initial release.

    ## Example
    >>> import gymnasium as gym, omni3_gym
    >>> env = gym.make("Omni3Navigation-v0", difficulty="sparse")
    >>> obs, info = env.reset(seed=0, options={"obstacles": [[0.0, 0.0, 0.3]], "pose": [-1.5, 0, 0], "goal": [1.5, 0]})
    """

    task_class = Navigation
    default_time_limit = 20.0
