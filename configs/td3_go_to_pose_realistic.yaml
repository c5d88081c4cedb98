# TD3 on the realistic go-to-pose (body-velocity setpoints on the Robotino's motors, randomised robots, 40-60 ms of latency, sensor noise); one environment step in 8 is a gradient step (train_freq 1 on 8 envs).
env:
  id: Omni3GoToPoseRealistic-v0
  kwargs: {}
algo: td3
policy: MlpPolicy
n_envs: 8
total_timesteps: 300000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  action_noise: {type: normal, std: 0.1}
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 25000, episodes: 16}
checkpoint: {freq: 100000}
seed: 0
