"""``Omni3NavigationGoal-v0``."""

from __future__ import annotations

from omni3_gym.envs.base import GoalConditionedEnv
from omni3_gym.tasks.navigation_goal import NavigationGoal


class NavigationGoalEnv(GoalConditionedEnv):
    """Navigation among obstacles with a goal-conditioned dict observation, for HER.

    ## Description
    The scenarios of ``Omni3Navigation-v0`` (obstacles, start, reachable goal). Collisions are resolved as
    contacts: the robot stops at the surface and the episode goes on.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``, torque ``tau_max * clip(a, -1, 1)`` N·m per wheel.

    ## Observation Space
    ``Dict``:
    ``observation`` ``(10 + B,)``: the measured x, y (m), cos and sin of the heading, body velocity
    (2, m/s), yaw rate × 0.2, wheel rim speeds (3, m/s), then the B ranges / max_range;
    ``achieved_goal`` (2,): the robot's position, m; ``desired_goal`` (2,): the goal, m.

    ## Rewards
    ``compute_reward(achieved_goal, desired_goal, info)``: sparse (default) -1 per step, 0 within
    ``tolerances["position"]`` (0.1 m) of the goal; ``reward_type="dense"``: minus the distance, m.

    ## Episode End
    Never terminates (see ``omni3_gym.tasks.navigation_goal``); truncated after ``time_limit`` (10 s).
    ``compute_terminated`` and ``compute_truncated`` (Gymnasium-Robotics' ``GoalEnv``) are False for any goals.

    ## Info
    As ``Omni3Navigation-v0``: ``is_success``, ``reward_goal``, ``position_error``, ``clearance``,
    ``collision`` (1.0 on a step in contact with a surface).

    ## Arguments
    As ``Omni3Navigation-v0`` without ``collision``, ``reward_weights``, ``safety_distance`` and ``speed_limit``;
    ``time_limit`` (10 s).

    ## Drive, latency, sensing, randomisation
    {drive_options}
    ``Omni3NavigationGoalRealistic-v0`` sets these for a Robotino, as ``Omni3NavigationRealistic-v0``.

    ## Version History
    - v0: initial release.

    ## Example
    >>> import gymnasium as gym, omni3_gym
    >>> env = gym.make("Omni3NavigationGoal-v0")
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs)
    ['achieved_goal', 'desired_goal', 'observation']
    """

    task_class = NavigationGoal
    default_time_limit = 10.0
    task: NavigationGoal
