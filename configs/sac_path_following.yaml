# SAC on path following over all path families and reference speeds 0.2-0.8 m/s.
env:
  id: Omni3PathFollowing-v0
  kwargs: {}
algo: sac
policy: MlpPolicy
n_envs: 16
total_timesteps: 1000000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 512
  tau: 0.02
  gamma: 0.99
  train_freq: 16
  gradient_steps: 4
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 100000, episodes: 16}
checkpoint: {freq: 250000}
seed: 0
