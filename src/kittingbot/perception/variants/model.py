"""The variant network of paper §4.3 / Fig. 5 (Flax): 4 × (conv 3×3 + ReLU + 2×2 max-pool),
then 4 fully connected layers, softmax over ``n_classes`` (plus, with ``reject``, one output for
"none of them", trained on outlier shapes).

Input (batch, 64, 64, 1) float32 normalized depth (see ``crop.py``); output logits
(batch, n_outputs) and, on request, the last hidden layer's activations (batch, hidden[-1]):
the features of the recognizer's out-of-distribution distance. Channel and layer widths are
not given in the paper; these are chosen small for CPU inference (≈ 0.2 M parameters, < 1 MB
of float32 weights).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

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
    """Conv-pool ×4, dense ×4; returns logits (batch, n_outputs), with ``features`` also the
    last hidden layer (batch, hidden[-1])."""

    config: NetConfig

    @nn.compact
    def __call__(self, x: jax.Array, features: bool = False) -> Any:
        if x.ndim != 4 or x.shape[1:] != INPUT_SHAPE:
            raise ValueError(f"input must be (batch, 64, 64, 1), got {x.shape}")
        for f in self.config.conv_features:
            x = nn.Conv(f, (3, 3))(x)
            x = nn.relu(x)
            x = max_pool_2x2(x)
        x = x.reshape((x.shape[0], -1))
        for h in self.config.hidden:
            x = nn.relu(nn.Dense(h)(x))
        out = nn.Dense(self.config.n_outputs)(x)
        return (out, x) if features else out


def logits(net: VariantNet, params: Any, x: jax.Array) -> jax.Array:
    """Logits (batch, n_outputs) of ``net`` with ``params`` on crops ``x`` (batch, 64, 64, 1)."""
    return cast(jax.Array, net.apply({"params": params}, x))


def logits_and_features(net: VariantNet, params: Any, x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Logits (batch, n_outputs) and last hidden activations (batch, hidden[-1]) of crops
    ``x`` (batch, 64, 64, 1)."""
    out, feats = cast(tuple[jax.Array, jax.Array], net.apply({"params": params}, x, features=True))
    return out, feats


def param_shapes(config: NetConfig) -> Any:
    """The parameter pytree of ``config``'s network with ``jax.ShapeDtypeStruct`` leaves
    (traced, not computed)."""
    net = VariantNet(config)
    x = jnp.zeros((1, *INPUT_SHAPE), jnp.float32)
    return jax.eval_shape(lambda: net.init(jax.random.key(0), x))["params"]


_TRUNCATED_STD = 0.87962566103423978
"""Standard deviation of a unit normal truncated to ±2 (Flax's ``lecun_normal`` divides by it)."""


def init_params(config: NetConfig, rng: np.random.Generator) -> Any:
    """Fresh parameters (a pytree) for ``config``: Flax's default initialization — LeCun-normal
    kernels (normal truncated at ±2σ, σ = 1/√fan_in) and zero biases — drawn with numpy from
    ``rng`` (no XLA compilation of JAX's random kernels)."""

    def draw(s: jax.ShapeDtypeStruct) -> jax.Array:
        if len(s.shape) == 1:
            return jnp.zeros(s.shape, s.dtype)
        x = rng.standard_normal(s.shape)
        while (bad := np.abs(x) > 2.0).any():
            x[bad] = rng.standard_normal(int(bad.sum()))
        fan_in = math.prod(s.shape[:-1])
        return jnp.asarray(x / (math.sqrt(fan_in) * _TRUNCATED_STD), s.dtype)

    return jax.tree_util.tree_map(draw, param_shapes(config))


def parameter_count(params: Any) -> int:
    """Number of scalar parameters in a parameter pytree."""
    return int(sum(p.size for p in jax.tree_util.tree_leaves(params)))


__all__ = [
    "INPUT_SHAPE",
    "NetConfig",
    "VariantNet",
    "init_params",
    "logits",
    "logits_and_features",
    "max_pool_2x2",
    "param_shapes",
    "parameter_count",
]
