# SAC with hindsight experience replay on the goal-conditioned env and its sparse reward.
#
# The policy acts at 10 Hz (dt 0.1 s, ten 10 ms physics substeps: the default integration
# step) over 40-step episodes: the env's 4 s time limit at that dt. Under a reward of -1
# per step the values HER propagates reach back gamma^k, so the control period sets how far a reached goal is
# felt: at the default 50 Hz a 2 s approach is 100 steps and the same run reached 57 %
# after 300 k steps; at 10 Hz it is 20 steps.
env:
  id: Omni3GoToPoseGoal-v0
  kwargs: {reward_type: sparse, dt: 0.1, substeps: 10}
algo: sac
policy: MultiInputPolicy
n_envs: 4
total_timesteps: 100000
algo_kwargs:
  learning_rate: 1.0e-3
  buffer_size: 1000000
  learning_starts: 2000
  batch_size: 256
  tau: 0.05
  gamma: 0.95
  train_freq: 1
  gradient_steps: 2
  replay_buffer_class: her
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
  policy_kwargs:
    net_arch: [256, 256]
normalize: {obs: true, reward: false, clip_obs: 10.0}
eval: {freq: 10000, episodes: 50}
checkpoint: {freq: 50000}
seed: 0
