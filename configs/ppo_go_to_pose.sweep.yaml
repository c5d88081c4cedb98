# The search space of configs/ppo_go_to_pose.yaml for train/sweep.py: each trial trains 300 k steps
# (about 30 s on one core) and is scored by the last periodic evaluation's mean reward; trials below
# the median of earlier ones at the same evaluation are pruned from the second evaluation on.
metric: mean_reward
timesteps: 300000
pruner: {n_startup_trials: 4, n_warmup_evaluations: 1}
params:
  algo_kwargs.learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  algo_kwargs.n_epochs: {type: int, low: 3, high: 10}
  algo_kwargs.gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}
  algo_kwargs.gae_lambda: {type: float, low: 0.9, high: 0.99}
  algo_kwargs.clip_range: {type: float, low: 0.1, high: 0.3}
