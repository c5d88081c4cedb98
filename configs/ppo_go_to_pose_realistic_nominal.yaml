# PPO on the realistic go-to-pose with one robot only: the same drive, latency and noise, but no randomisation
# (the nominal Robotino in every episode); the robustness comparison's policy trained without randomisation.
env:
  id: Omni3GoToPoseRealistic-v0
  kwargs: {randomize: null}
algo: ppo
policy: MlpPolicy
n_envs: 32
total_timesteps: 1000000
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
