# SAC with hindsight experience replay on the goal-conditioned env and its sparse reward.
env:
  id: Omni3GoToPoseGoal-v0
  kwargs: {reward_type: sparse}
algo: sac
policy: MultiInputPolicy
n_envs: 4
total_timesteps: 300000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 2000
  batch_size: 256
  tau: 0.05
  gamma: 0.95
  train_freq: 1
  gradient_steps: 2
  replay_buffer_class: her
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 25000, episodes: 50}
checkpoint: {freq: 100000}
seed: 0
