# rl-baselines3-zoo hyperparameters for SAC (its format)
Omni3GoToPose-v0:
  n_envs: 4
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256])"

# as configs/sac_her_go_to_pose_goal.yaml, which reached 100 % in 40 k steps; it acts at 10 Hz, so pass
#   --env-kwargs dt:0.1 substeps:10   (the env's 4 s are then 40 steps)
Omni3GoToPoseGoal-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MultiInputPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 1000000
  learning_starts: 2000
  batch_size: 256
  tau: 0.05
  gamma: 0.95
  train_freq: 1
  gradient_steps: 2
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  policy_kwargs: "dict(net_arch=[256, 256])"
