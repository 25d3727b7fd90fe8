"""PPO settings (paper Table II) for rsl-rl-lib, with the CPU adaptations written down."""

from __future__ import annotations

from typing import Any


def ppo_runner_config(
    run_name: str, save_interval: int = 25, epochs: int = 5, mini_batches: int = 4, init_std: float = 1.0,
    mirror_loss: float = 0.0,
) -> dict[str, Any]:
    """The OnPolicyRunner configuration.

    Paper Table II: horizon 24, Adam lr 1e-5 with the adaptive KL schedule (target 0.01),
    5 epochs x 4 mini-batches, gamma 0.99, lambda 0.95, clip 0.2, max grad norm 1,
    entropy 0.01, actor/critic 3 x 256 ELU, initial noise std 1.0, input normalisation.
    CPU adaptation: 1024 environments instead of 4096 (env.num_envs), nothing else changed
    by default; epochs, mini-batches and the initial noise std are arguments (see
    docs/training.md for the values of the shipped run and why).
    mirror_loss > 0: rsl-rl's symmetry extension with that mirror-loss coefficient and our
    left-right mirror (symmetry.py; not in the paper, against the limp described there);
    0 leaves it off.
    """
    if mirror_loss < 0.0:
        raise ValueError(f"mirror_loss must be >= 0, got {mirror_loss}")
    model = {
        "class_name": "MLPModel",
        "hidden_dims": [256, 256, 256],
        "activation": "elu",
        "obs_normalization": True,
    }
    symmetry = None if mirror_loss == 0.0 else {
        "data_augmentation_func": "rl_locomotion_policy.symmetry:augment_with_mirror",
        "use_data_augmentation": False, "use_mirror_loss": True, "mirror_loss_coeff": mirror_loss,
    }
    return {
        "num_steps_per_env": 24,
        "save_interval": save_interval,
        "run_name": run_name,
        "logger": "tensorboard",
        "check_for_nan": True,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": epochs,
            "num_mini_batches": mini_batches,
            "clip_param": 0.2,
            "gamma": 0.99,
            "lam": 0.95,
            "value_loss_coef": 1.0,
            "entropy_coef": 0.01,
            "learning_rate": 1e-5,
            "max_grad_norm": 1.0,
            "use_clipped_value_loss": True,
            "schedule": "adaptive",
            "desired_kl": 0.01,
            "symmetry_cfg": symmetry,
        },
        "actor": {**model, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": init_std}},
        "critic": dict(model),
    }
