"""RL step-tracking policy: training environment, PPO training, export and the runtime policy node."""
