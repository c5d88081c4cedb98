# PPO on the realistic go-to-pose (body-velocity setpoints on the Robotino's motors, randomised robots,
# 40-60 ms of latency, sensor noise), with the dense shaped reward; the ideal config's hyperparameters.
env:
  id: Omni3GoToPoseRealistic-v0
  kwargs: {}
algo: ppo
policy: MlpPolicy
n_envs: 32
total_timesteps: 3000000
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
eval: {freq: 250000, episodes: 50}
checkpoint: {freq: 500000}
seed: 0
