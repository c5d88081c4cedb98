# PPO on the realistic navigation (body-velocity setpoints on the Robotino's motors, randomised robots, 40-60 ms
# of latency, pose and velocity noise, a range sensor with 1 cm of noise and 2 % dropout); the ideal config's
# hyperparameters.
env:
  id: Omni3NavigationRealistic-v0
  kwargs: {}
algo: ppo
policy: MlpPolicy
n_envs: 64
total_timesteps: 18000000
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
