# PPO on the calibrated path following (the Robotino the logs describe, every surface and beyond, 100-140 ms of
# dead time, the last 8 actions observed); the realistic v0 config's hyperparameters.
env:
  id: Omni3PathFollowingRealistic-v1
  kwargs: {}
algo: ppo
policy: MlpPolicy
n_envs: 32
total_timesteps: 4000000
algo_kwargs:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: tanh
normalize: {obs: true, reward: true, clip_obs: 10.0}
eval: {freq: 200000, episodes: 16}
checkpoint: {freq: 500000}
seed: 0
