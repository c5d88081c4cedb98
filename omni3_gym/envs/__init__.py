"""The registered environments."""

from omni3_gym.envs.go_to_pose import GoToPoseEnv
from omni3_gym.envs.go_to_pose_goal import GoToPoseGoalEnv
from omni3_gym.envs.navigation import NavigationEnv
from omni3_gym.envs.navigation_goal import NavigationGoalEnv
from omni3_gym.envs.path_following import PathFollowingEnv

__all__ = ["GoToPoseEnv", "GoToPoseGoalEnv", "NavigationEnv", "NavigationGoalEnv", "PathFollowingEnv"]
