# SAC with hindsight experience replay on the goal-conditioned navigation and its sparse reward; as
# sac_her_go_to_pose_goal.yaml, the policy acts at 10 Hz (dt 0.1 s, ten 10 ms substeps) over the env's
# 10 s episodes (100 steps), so that a reached goal is felt within gamma^k of its steps.
env:
  id: Omni3NavigationGoal-v0
  kwargs: {reward_type: sparse, dt: 0.1, substeps: 10}
algo: sac
policy: MultiInputPolicy
n_envs: 4
total_timesteps: 200000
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
eval: {freq: 20000, episodes: 50}
checkpoint: {freq: 50000}
seed: 0
