# SAC on go-to-pose with the dense shaped reward.
env:
  id: Omni3GoToPose-v0
  kwargs: {}
algo: sac
policy: MlpPolicy
n_envs: 16
total_timesteps: 600000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 512
  tau: 0.02
  gamma: 0.98
  train_freq: 4
  gradient_steps: 8
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 50000, episodes: 50}
checkpoint: {freq: 200000}
seed: 0
