# SAC on go-to-pose with the dense shaped reward.
env:
  id: Omni3GoToPose-v0
  kwargs: {}
algo: sac
policy: MlpPolicy
n_envs: 4
total_timesteps: 120000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 25000, episodes: 50}
checkpoint: {freq: 100000}
seed: 0
