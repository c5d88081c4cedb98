# PPO on navigation among obstacles (medium difficulty: 8-12 obstacles, a 32-beam range sensor), dense reward.
# 18 M steps: about 28 min on one core of this machine (10,600 steps/s with the other core training too).
env:
  id: Omni3Navigation-v0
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
