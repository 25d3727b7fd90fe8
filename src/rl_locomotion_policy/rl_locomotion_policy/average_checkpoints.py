"""Average the networks of several checkpoints of one run (not in the paper).

    python -m rl_locomotion_policy.average_checkpoints OUT.pt model_5800.pt model_5825.pt model_5850.pt

Why: evaluated deterministically, consecutive checkpoints of one run alternate between a
gait that passes most of the evaluation and one that falls into a slow gait (3 to 8 of 9
scenarios passed 25 iterations apart; history: docs/log/2026-12-14-training.md,
docs/log/2026-12-18-training.md). The weights of nearby checkpoints lie close together, and their element-wise mean
(the idea of stochastic weight averaging) acts as a smoothed policy. The observation
normaliser's mean and variance are averaged too and its std recomputed from the averaged
variance, as rsl-rl's EmpiricalNormalization keeps std = sqrt(var).

The output is a checkpoint like the inputs (export and --resume read it): the averaged actor
and critic, the optimiser state and iteration of the last input, and `averaged_from`, the
inputs' iterations.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import torch

NETWORKS = ("actor_state_dict", "critic_state_dict")
# rsl-rl's empirical observation normaliser inside a network's state dict (migrate_checkpoint too)
NORMALIZER_MEAN, NORMALIZER_VAR, NORMALIZER_STD = "obs_normalizer._mean", "obs_normalizer._var", "obs_normalizer._std"


class AverageError(ValueError):
    """The checkpoints cannot be averaged (named in the message)."""


def average_state_dicts(states: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Element-wise mean of floating-point tensors; other entries (counters) from the last."""
    if not states:
        raise AverageError("no state dicts to average")
    keys = list(states[-1])
    for i, state in enumerate(states):
        if set(state) != set(keys):  # by name: the order of a state dict's entries does not matter
            raise AverageError(f"input {i} has entries {sorted(set(state) ^ set(keys))} that input "
                               f"{len(states) - 1} does not share")
    averaged: dict[str, torch.Tensor] = {}
    for key in keys:
        values = [state[key] for state in states]
        shapes = {tuple(v.shape) for v in values}
        if len(shapes) > 1:
            raise AverageError(f"{key!r} has different shapes {sorted(shapes)}")
        if not torch.is_floating_point(values[-1]):
            averaged[key] = values[-1].clone()
            continue
        mean = torch.stack(values).mean(0)
        if not torch.isfinite(mean).all():
            raise AverageError(f"{key!r} is not finite in the inputs")
        averaged[key] = mean
    if NORMALIZER_VAR in averaged and NORMALIZER_STD in averaged:
        averaged[NORMALIZER_STD] = torch.sqrt(averaged[NORMALIZER_VAR])
    return averaged


def average_checkpoints(checkpoints: list[dict]) -> dict:
    """A checkpoint whose networks are the mean of the inputs' (see the module docstring)."""
    if len(checkpoints) < 2:
        raise AverageError(f"averaging needs at least two checkpoints, got {len(checkpoints)}")
    for i, checkpoint in enumerate(checkpoints):
        missing = [n for n in NETWORKS if not isinstance(checkpoint, dict) or n not in checkpoint]
        if missing:
            raise AverageError(f"input {i} is not a training checkpoint: no {missing}")
    averaged = dict(checkpoints[-1])
    for net in NETWORKS:
        averaged[net] = average_state_dicts([c[net] for c in checkpoints])
    averaged["averaged_from"] = [c.get("iter") for c in checkpoints]
    return averaged


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", type=Path, help="the averaged checkpoint to write")
    p.add_argument("checkpoints", type=Path, nargs="+", help="model_<it>.pt of one run, two or more")
    args = p.parse_args(argv)
    try:
        loaded = [torch.load(path, map_location="cpu", weights_only=False) for path in args.checkpoints]
        averaged = average_checkpoints(loaded)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError, AverageError) as err:
        print(f"average_checkpoints: {err}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(averaged, args.out)
    print(f"average_checkpoints: {len(loaded)} checkpoints (iterations {averaged['averaged_from']}) -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
