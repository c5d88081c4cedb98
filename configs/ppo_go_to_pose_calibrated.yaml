# PPO on the calibrated go-to-pose (the Robotino the logs describe: slip contact, limit-surface friction, its 1 kHz
# speed loop; every surface and beyond, 100-140 ms of dead time, the last 8 actions observed), v0's hyperparameters.
env:
  id: Omni3GoToPoseRealistic-v1
  kwargs: {}
algo: ppo
policy: MlpPolicy
n_envs: 32
total_timesteps: 8000000
algo_kwargs:
  learning_rate: 3.0e-4
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: tanh
normalize: {obs: true, reward: true, clip_obs: 10.0}
eval: {freq: 500000, episodes: 50}
checkpoint: {freq: 1000000}
seed: 0
