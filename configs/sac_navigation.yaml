# SAC on navigation among obstacles (medium difficulty), dense reward.
env:
  id: Omni3Navigation-v0
  kwargs: {}
algo: sac
policy: MlpPolicy
n_envs: 8
total_timesteps: 400000
algo_kwargs:
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 50000, episodes: 50}
checkpoint: {freq: 100000}
seed: 0
