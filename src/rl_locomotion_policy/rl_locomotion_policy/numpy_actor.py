"""The exported actor's forward pass in numpy, for the 100 Hz control loop.

Why: in a control thread that sleeps between ticks a TorchScript call took 630 us (median,
each call after a 10 ms sleep) and this forward pass 360 us on the same weights, both about
90 us in a warm loop (2-core VM, 2026-12-22; the cold cost is the machine's, see
docs/real_time.md, "Where the time goes"): the interpreter and tensor set-up around four
small matrix products cost more than the products. Only the structure rsl-rl exports is taken: the empirical
observation normaliser, an MLP of Linear layers with ELU between them, the identity
deterministic output. `from_module` reads the weights and then checks itself against the
TorchScript module on observations spread around the normaliser's mean; a module of any
other structure, or one whose outputs differ, stays on torch.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# float64 here against torch's float32: the two agree to about 1e-6 on these networks
AGREEMENT_TOLERANCE = 1e-4  # largest |action difference| accepted in the self-check
CHECK_SAMPLES = 64
_LINEAR, _ELU = "Linear", "ELU"
_ENDS = ("EmpiricalNormalization", "_IdentityDeterministicOutput")  # class names of the normaliser and the output


class NumpyActor:
    """obs (B, n) -> actions (B, m): (obs - mean) / (std + eps), then Linear / ELU layers."""

    def __init__(self, mean: np.ndarray, scale: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self.mean, self.scale = mean, scale  # scale = 1 / (std + eps)
        self.layers = layers  # (W^T, b) per Linear, ELU between consecutive ones

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = (np.asarray(obs, dtype=float) - self.mean) * self.scale
        last = len(self.layers) - 1
        for i, (weight_t, bias) in enumerate(self.layers):
            x = x @ weight_t + bias
            if i < last:
                x = np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))  # ELU, alpha 1
        return x

    @classmethod
    def from_module(cls, module: Any, observation_size: int, seed: int = 0) -> NumpyActor | None:
        """The numpy twin of an rsl-rl TorchScript actor, or None when the module has another
        structure or its outputs disagree with torch by more than AGREEMENT_TOLERANCE."""
        actor = cls._read(module)
        if actor is None or actor.mean.shape != (observation_size,):
            return None
        return actor if actor.disagreement(module, seed) <= AGREEMENT_TOLERANCE else None

    @classmethod
    def _read(cls, module: Any) -> NumpyActor | None:
        children = dict(module.named_children())
        normalizer, mlp, output = (children.get(k) for k in ("obs_normalizer", "mlp", "deterministic_output"))
        if normalizer is None or mlp is None or output is None:
            return None
        if (normalizer.original_name, output.original_name) != _ENDS:
            return None
        kinds = [child.original_name for _, child in mlp.named_children()]
        expected = [_LINEAR if i % 2 == 0 else _ELU for i in range(len(kinds))]
        if not kinds or kinds != expected or kinds[-1] != _LINEAR:
            return None
        buffers = dict(normalizer.named_buffers())
        mean = buffers["_mean"].detach().double().numpy().reshape(-1)
        std = buffers["_std"].detach().double().numpy().reshape(-1)
        layers = [(child.weight.detach().double().numpy().T.copy(), child.bias.detach().double().numpy().copy())
                  for _, child in mlp.named_children() if child.original_name == _LINEAR]
        return cls(mean, 1.0 / (std + float(normalizer.eps)), layers)

    def disagreement(self, module: Any, seed: int = 0) -> float:
        """Largest |action difference| from the TorchScript module on CHECK_SAMPLES
        observations drawn around the normaliser's mean (three of its deviations wide)."""
        import torch

        rng = np.random.default_rng(seed)
        obs = self.mean + rng.standard_normal((CHECK_SAMPLES, self.mean.size)) * 3.0 / self.scale
        with torch.inference_mode():
            reference = module(torch.as_tensor(obs, dtype=torch.float32)).double().numpy()
        return float(np.abs(self(obs.astype(np.float32)) - reference).max())
