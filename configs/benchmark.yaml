# The benchmark of train/benchmark.py: every algorithm on every task for every seed, each run from
# configs/<algorithm>_<task>.yaml with the budget below, then evaluated (final model) on the fixed
# scenarios of train/evaluate.py; the baseline controller on the same scenarios.
seeds: 0-4
episodes: 100
tasks: [go_to_pose, go_to_pose_realistic, path_following, path_following_realistic]
algorithms:
  # on-policy: 1 M steps is about 100 s on one core of this machine
  ppo: {timesteps: 1000000}
  # off-policy: one gradient step (batch 256) per 8 environment steps, 7,500 in all; the settings of
  # the other off-policy configs, so that the three algorithms meet the same budget
  sac: {timesteps: 60000, set: [n_envs=8, algo_kwargs.train_freq=1, algo_kwargs.gradient_steps=1, algo_kwargs.learning_starts=5000, eval.freq=25000]}
  td3: {timesteps: 60000, set: [eval.freq=25000]}
  tqc: {timesteps: 60000, set: [eval.freq=25000]}
