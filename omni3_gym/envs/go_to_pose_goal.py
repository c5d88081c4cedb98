"""``Omni3GoToPoseGoal-v0``."""

from __future__ import annotations

from omni3_gym.envs.base import GoalConditionedEnv
from omni3_gym.tasks.go_to_pose_goal import GoToPoseGoal


class GoToPoseGoalEnv(GoalConditionedEnv):
    """Goal-conditioned go-to-pose for hindsight experience replay (``HerReplayBuffer``).

    ## Description
    The dynamics, action, arena and sampling of ``Omni3GoToPose-v0``, with a dict
    observation and a reward that depends on the goals alone.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``, torque ``tau_max * clip(a, -1, 1)`` per wheel.

    ## Observation Space
    ``Dict``, all float32:

    | key | entries | unit |
    |---|---|---|
    | ``observation`` | x, y; cos, sin θ; body velocity (2); yaw rate × 0.2; rim speeds (3) | m, -, m/s, -, m/s |
    | ``achieved_goal`` | x, y, cos theta, sin theta of the robot (true, never noisy or delayed: the reward's) | m, - |
    | ``desired_goal`` | x, y, cos theta, sin theta of the goal | m, - |

    ## Rewards
    ``compute_reward(achieved_goal, desired_goal, info)``, vectorised over leading axes:
    sparse (default) -1 away from the goal, 0 within 5 cm and 5°; ``reward_type="dense"``:
    ``-(distance + 0.2 m/rad × heading error)``. ``info["is_success"]`` is the same test.

    ## Episode End
    Never terminated: success does not end the episode (staying at the goal is what
    earns reward), and neither does leaving the arena (under -1 per step, an early end
    would reward leaving). Truncated after ``time_limit`` seconds (default 4 s: 200 steps at the default dt).
    ``compute_terminated`` and ``compute_truncated`` (Gymnasium-Robotics' ``GoalEnv``) are False for any goals.

    ## Arguments
    As ``Omni3GoToPose-v0`` without ``reward_weights`` and the speed tolerance; ``time_limit`` (4 s).

    ## Drive, latency, sensing, randomisation
    {drive_options}
    ``Omni3GoToPoseGoalRealistic-v0`` sets these for a Robotino
    (``omni3_gym.registration.REALISTIC``); the README's "From the ideal model to a real drive" lists
    every option with its units and default.

    ## Version History
    - v0: initial release.

    ## Example
    >>> import gymnasium as gym, omni3_gym
    >>> env = gym.make("Omni3GoToPoseGoal-v0")
    >>> obs, info = env.reset(seed=0)
    >>> sorted(obs)
    ['achieved_goal', 'desired_goal', 'observation']
    """

    task_class = GoToPoseGoal
    default_time_limit = 4.0
    task: GoToPoseGoal
