"""Carry a training checkpoint over to an observation with one more term.

    python -m rl_locomotion_policy.migrate_checkpoint OLD.pt NEW.pt --added-term base_heading

When a term is added to OBSERVATION_TERMS, the trained networks need not start again:
the first layer of actor and critic gets zero weights for the new inputs (so the
migrated policy acts exactly as before until PPO learns to use them), the observation
normaliser gets mean 0 and variance 1 for them, and Adam's moments get zeros. The new
term's position comes from this code's observation layout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from rl_locomotion_policy.average_checkpoints import NORMALIZER_MEAN, NORMALIZER_STD, NORMALIZER_VAR
from rl_locomotion_policy.observation import observation_layout

NORMALIZER_FILL = {NORMALIZER_MEAN: 0.0, NORMALIZER_VAR: 1.0, NORMALIZER_STD: 1.0}
FIRST_LAYER = "mlp.0.weight"


def term_position(term: str) -> tuple[int, int]:
    """(first index, size) of term in this code's observation."""
    start = 0
    for name, size in observation_layout():
        if name == term:
            return start, size
        start += size
    raise KeyError(f"observation has no term {term!r}; terms: {[n for n, _ in observation_layout()]}")


def insert_columns(tensor: torch.Tensor, at: int, count: int, fill: float) -> torch.Tensor:
    """tensor with `count` columns of `fill` inserted before column `at` of its last axis."""
    block = torch.full((*tensor.shape[:-1], count), fill, dtype=tensor.dtype)
    return torch.cat([tensor[..., :at], block, tensor[..., at:]], -1)


def widen_network(state: dict[str, torch.Tensor], at: int, count: int) -> dict[str, torch.Tensor]:
    widened = dict(state)
    for key, fill in NORMALIZER_FILL.items():
        if key in state:
            widened[key] = insert_columns(state[key], at, count, fill)
    widened[FIRST_LAYER] = insert_columns(state[FIRST_LAYER], at, count, 0.0)
    return widened


def widen_optimizer(optimizer: dict, old_width: int, at: int, count: int) -> dict:
    """Adam's moments of the first layers (the only parameters whose last axis is the input)."""
    def widen_slot(slot: dict) -> dict:
        return {key: insert_columns(value, at, count, 0.0)
                if key in ("exp_avg", "exp_avg_sq") and isinstance(value, torch.Tensor) and value.dim() == 2
                and value.shape[1] == old_width else value
                for key, value in slot.items()}
    return {**optimizer, "state": {index: widen_slot(slot) for index, slot in optimizer["state"].items()}}


def migrate(checkpoint: dict, term: str) -> dict:
    at, count = term_position(term)
    new_width = sum(size for _, size in observation_layout())
    old_width = checkpoint["actor_state_dict"][FIRST_LAYER].shape[1]
    if old_width != new_width - count:
        raise ValueError(f"checkpoint takes {old_width} inputs; adding {term!r} ({count}) to it does not give "
                         f"this code's {new_width}")
    migrated = dict(checkpoint)
    for net in ("actor_state_dict", "critic_state_dict"):
        migrated[net] = widen_network(checkpoint[net], at, count)
    if "optimizer_state_dict" in checkpoint:
        migrated["optimizer_state_dict"] = widen_optimizer(checkpoint["optimizer_state_dict"], old_width, at, count)
    return migrated


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--added-term", required=True, help="the observation term the checkpoint lacks")
    args = p.parse_args(argv)
    try:
        checkpoint = torch.load(args.old, map_location="cpu", weights_only=False)
        migrated = migrate(checkpoint, args.added_term)
    except (OSError, RuntimeError, KeyError, ValueError) as err:
        print(f"migrate_checkpoint: {err}", file=sys.stderr)
        return 2
    args.new.parent.mkdir(parents=True, exist_ok=True)
    torch.save(migrated, args.new)
    print(f"migrate_checkpoint: {args.old} -> {args.new}: inserted {args.added_term!r} "
          f"at input {term_position(args.added_term)[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
