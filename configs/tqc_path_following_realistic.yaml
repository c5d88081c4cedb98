# TQC (sb3-contrib) on the realistic path following (the realistic drive, latency, noise and randomised robots); one environment step in 8 is a gradient step (train_freq 1 on 8 envs).
env:
  id: Omni3PathFollowingRealistic-v0
  kwargs: {}
algo: tqc
policy: MlpPolicy
n_envs: 8
total_timesteps: 1000000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  top_quantiles_to_drop_per_net: 2
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 100000, episodes: 16}
checkpoint: {freq: 250000}
seed: 0
