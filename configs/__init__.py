"""The run configs, shipped in the package as ``omni3_gym.configs`` (``omni3-train ppo_go_to_pose`` takes one by
name; ``omni3_gym.experiment.config.resolve``)."""
