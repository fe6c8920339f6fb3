"""The variant network of paper §4.3 / Fig. 5 (Flax): 4 × (conv 3×3 + ReLU + 2×2 max-pool),
then 4 fully connected layers, softmax over ``n_classes`` (plus, with ``reject``, one output for
"none of them", trained on outlier shapes).

Input (batch, 64, 64, 1) float32 normalized depth (see ``crop.py``); output logits
(batch, n_outputs). Channel and layer widths are not given in the paper; these are chosen small
for CPU inference (≈ 0.2 M parameters, < 1 MB of float32 weights).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import flax.linen as nn
import jax
import jax.numpy as jnp

INPUT_SHAPE = (64, 64, 1)
"""(height, width, channels) of one input crop."""


@dataclass(frozen=True)
class NetConfig:
    """Widths: ``conv_features`` of the 4 conv layers, ``hidden`` of the 3 hidden dense layers
    (the 4th dense layer is the output: ``n_classes`` logits, plus a reject logit (last) with
    ``reject``)."""

    n_classes: int = 2
    conv_features: tuple[int, int, int, int] = (8, 16, 32, 64)
    hidden: tuple[int, int, int] = (128, 64, 32)
    reject: bool = False

    @property
    def n_outputs(self) -> int:
        """Logits per input: the classes, then the reject output if any."""
        return self.n_classes + int(self.reject)


def max_pool_2x2(x: jax.Array) -> jax.Array:
    """2 × 2 max-pooling with stride 2 of (b, h, w, c), h and w even, as a reshape + max (same
    values as ``nn.max_pool``; its gradient is far cheaper on XLA's CPU backend)."""
    b, h, w, c = x.shape
    return x.reshape(b, h // 2, 2, w // 2, 2, c).max(axis=(2, 4))


class VariantNet(nn.Module):
    """Conv-pool ×4, dense ×4; returns logits (batch, n_outputs)."""

    config: NetConfig

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if x.ndim != 4 or x.shape[1:] != INPUT_SHAPE:
            raise ValueError(f"input must be (batch, 64, 64, 1), got {x.shape}")
        for f in self.config.conv_features:
            x = nn.Conv(f, (3, 3))(x)
            x = nn.relu(x)
            x = max_pool_2x2(x)
        x = x.reshape((x.shape[0], -1))
        for h in self.config.hidden:
            x = nn.relu(nn.Dense(h)(x))
        return nn.Dense(self.config.n_outputs)(x)


def logits(net: VariantNet, params: Any, x: jax.Array) -> jax.Array:
    """Logits (batch, n_outputs) of ``net`` with ``params`` on crops ``x`` (batch, 64, 64, 1)."""
    return cast(jax.Array, net.apply({"params": params}, x))


def init_params(config: NetConfig, key: jax.Array) -> Any:
    """Fresh parameters (a pytree) for ``config`` from PRNG ``key``."""
    return VariantNet(config).init(key, jnp.zeros((1, *INPUT_SHAPE), jnp.float32))["params"]


def parameter_count(params: Any) -> int:
    """Number of scalar parameters in a parameter pytree."""
    return int(sum(p.size for p in jax.tree_util.tree_leaves(params)))


__all__ = [
    "INPUT_SHAPE",
    "NetConfig",
    "VariantNet",
    "init_params",
    "logits",
    "max_pool_2x2",
    "parameter_count",
]
