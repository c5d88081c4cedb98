# PPO on the calibrated navigation (the Robotino the logs describe, every surface and beyond, 100-140 ms of dead
# time, the last 8 actions observed, the realistic range sensor); the realistic v0 config's hyperparameters, for
# 12 million steps.
env:
  id: Omni3NavigationRealistic-v1
  kwargs: {}
algo: ppo
policy: MlpPolicy
n_envs: 64
total_timesteps: 12000000
algo_kwargs:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: tanh
normalize: {obs: true, reward: true, clip_obs: 10.0}
eval: {freq: 1000000, episodes: 50}
checkpoint: {freq: 2000000}
seed: 0
