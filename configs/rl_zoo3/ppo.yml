# rl-baselines3-zoo hyperparameters (its format: keyed by env id; policy_kwargs as a string it evaluates)
Omni3GoToPose-v0:
  n_envs: 32
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh)"

Omni3PathFollowing-v0:
  n_envs: 32
  n_timesteps: !!float 4e6
  policy: 'MlpPolicy'
  normalize: true
  n_steps: 256
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.Tanh)"
