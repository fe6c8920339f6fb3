"""Training of the variant network, its "unknown" threshold, and the weights file.

Loss: cross-entropy on the known classes plus, on outlier samples (label ``LABEL_UNKNOWN``: a
pipe or a bracket that is neither variant), weighted by ``outlier_weight`` ("outlier exposure",
Hendrycks et al., ICLR 2019): with a reject output (``NetConfig.reject``) the cross-entropy to
it, without one the cross-entropy to the uniform distribution over the classes. A part is
"unknown" when its largest class probability (:func:`confidence`) is below ``threshold``,
calibrated on held-out known samples so that at most ``target_false_unknown`` of them are
rejected. AdamW with a cosine schedule; the JAX PRNG key and
the shuffling generator both come from ``seed`` (CPU XLA: same seed, same weights).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import serialization
from numpy.typing import NDArray

from kittingbot.perception.variants.data import LABEL_UNKNOWN, VariantDataset, batches
from kittingbot.perception.variants.model import NetConfig, VariantNet, init_params, logits

WEIGHTS_FILE = "recognizer.msgpack"
METADATA_FILE = "metadata.json"


@dataclass(frozen=True)
class TrainConfig:
    """Optimizer and schedule: ``epochs`` over the training set, ``batch_size``, peak
    ``learning_rate`` (cosine decay to 0), AdamW ``weight_decay``; ``outlier_weight`` of the
    outlier-exposure term; ``target_false_unknown`` for the threshold calibration."""

    epochs: int = 8
    batch_size: int = 128
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4
    outlier_weight: float = 1.0
    target_false_unknown: float = 0.005
    net: NetConfig = field(default_factory=lambda: NetConfig(reject=True))


@dataclass(frozen=True)
class TrainResult:
    """Trained ``params`` (pytree), the calibrated ``threshold`` on the largest probability,
    ``history`` per epoch (mean training loss, validation accuracy), ``train_seconds`` (wall,
    s, optimization only) and validation ``metrics``."""

    params: Any
    threshold: float
    history: list[dict[str, float]]
    train_seconds: float
    metrics: dict[str, float]


def loss_fn(
    params: Any, x: jax.Array, y: jax.Array, net: VariantNet, outlier_weight: float
) -> jax.Array:
    """Mean loss of a batch: x (b, 64, 64, 1), y (b,) int (``LABEL_UNKNOWN`` for outliers)."""
    logp = jax.nn.log_softmax(logits(net, params, x))
    known = y >= 0
    target = jnp.where(known, y, net.config.n_classes if net.config.reject else 0)
    ce = -jnp.take_along_axis(logp, target[:, None], axis=1)[:, 0]
    outlier = ce if net.config.reject else -jnp.mean(logp, axis=1)
    return jnp.mean(jnp.where(known, ce, outlier_weight * outlier))


def make_optimizer(config: TrainConfig, steps: int) -> optax.GradientTransformation:
    """AdamW with cosine-decayed learning rate over ``steps``."""
    schedule = optax.cosine_decay_schedule(config.learning_rate, max(steps, 1))
    return optax.adamw(schedule, weight_decay=config.weight_decay)


def make_step(
    net: VariantNet, tx: optax.GradientTransformation, outlier_weight: float
) -> Callable[[Any, Any, jax.Array, jax.Array], tuple[Any, Any, jax.Array]]:
    """A jitted update ``step(params, opt_state, x, y) -> (params, opt_state, loss)``."""

    @jax.jit
    def step(params: Any, opt_state: Any, x: jax.Array, y: jax.Array) -> tuple[Any, Any, Any]:
        loss, grads = jax.value_and_grad(loss_fn)(params, x, y, net, outlier_weight)
        updates, opt_state = tx.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    return step


def predict_probs(
    params: Any, config: NetConfig, images: NDArray[Any], batch: int = 512
) -> NDArray[np.float64]:
    """Softmax probabilities (n, n_outputs) of crops (n, 64, 64, 1)."""
    net = VariantNet(config)
    apply = jax.jit(lambda p, x: jax.nn.softmax(logits(net, p, x)))
    out = [
        np.asarray(apply(params, jnp.asarray(images[i : i + batch], jnp.float32)))
        for i in range(0, len(images), batch)
    ]
    return np.concatenate(out).astype(np.float64) if out else np.zeros((0, config.n_outputs))


def confidence(probs: NDArray[np.float64], n_classes: int) -> NDArray[np.float64]:
    """Largest class probability (n,) of softmax outputs (n, n_outputs) (the reject output, if
    any, is last and not a class)."""
    return np.asarray(probs[:, :n_classes].max(axis=1), np.float64)


def calibrate_threshold(max_prob_known: NDArray[np.float64], target_false_unknown: float) -> float:
    """Largest-probability threshold that rejects at most ``target_false_unknown`` of the known
    samples given (their largest probabilities); a part below it is "unknown"."""
    if max_prob_known.size == 0:
        raise ValueError("threshold calibration needs known samples")
    return float(np.quantile(max_prob_known, target_false_unknown, method="lower"))


def evaluate(
    probs: NDArray[np.float64], labels: NDArray[np.int32], threshold: float, n_classes: int
) -> dict[str, float]:
    """accuracy (argmax over the classes on known samples), false_unknown_rate (known below the
    threshold), unknown_recall (outliers below the threshold); NaN where a set is empty."""
    known = labels >= 0
    conf = confidence(probs, n_classes)
    arg = probs[:, :n_classes].argmax(axis=1)
    nan = float("nan")
    return {
        "accuracy": float((arg[known] == labels[known]).mean()) if known.any() else nan,
        "false_unknown_rate": float((conf[known] < threshold).mean()) if known.any() else nan,
        "unknown_recall": float((conf[~known] < threshold).mean()) if (~known).any() else nan,
    }


def train(
    train_ds: VariantDataset,
    val_ds: VariantDataset,
    config: TrainConfig,
    seed: int,
    log: Callable[[str], None] | None = None,
) -> TrainResult:
    """Train on ``train_ds``, calibrate the threshold and evaluate on ``val_ds``."""
    if (train_ds.labels >= config.net.n_classes).any():
        raise ValueError(f"labels must be < n_classes = {config.net.n_classes} or {LABEL_UNKNOWN}")
    net = VariantNet(config.net)
    n = config.net.n_classes
    rng = np.random.default_rng([seed, 11])
    params = init_params(config.net, jax.random.PRNGKey(seed))
    steps = config.epochs * (len(train_ds) // config.batch_size)
    tx = make_optimizer(config, steps)
    opt_state = tx.init(params)
    step = make_step(net, tx, config.outlier_weight)
    history: list[dict[str, float]] = []
    t0 = time.perf_counter()
    for epoch in range(config.epochs):
        losses = []
        for x, y in batches(train_ds, config.batch_size, rng):
            params, opt_state, loss = step(params, opt_state, jnp.asarray(x), jnp.asarray(y))
            losses.append(loss)
        probs = predict_probs(params, config.net, val_ds.images)
        known = val_ds.labels >= 0
        acc = float((probs[known, :n].argmax(1) == val_ds.labels[known]).mean())
        history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "val_accuracy": acc})
        if log is not None:
            loss_mean = history[-1]["loss"]
            log(f"epoch {epoch + 1}/{config.epochs}: loss {loss_mean:.4f}, val acc {acc:.4f}")
    train_seconds = time.perf_counter() - t0
    probs = predict_probs(params, config.net, val_ds.images)
    known = val_ds.labels >= 0
    threshold = calibrate_threshold(confidence(probs, n)[known], config.target_false_unknown)
    metrics = evaluate(probs, val_ds.labels, threshold, n)
    return TrainResult(params, threshold, history, train_seconds, metrics)


def save_weights(out_dir: Path, params: Any, metadata: dict[str, Any]) -> Path:
    """Write ``recognizer.msgpack`` (float32 parameters) and ``metadata.json`` to ``out_dir``;
    returns the weights path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / WEIGHTS_FILE
    path.write_bytes(serialization.to_bytes(jax.device_get(params)))
    (out_dir / METADATA_FILE).write_text(json.dumps(metadata, indent=2, sort_keys=True))
    return path


def load_weights(path: Path, config: NetConfig) -> Any:
    """Parameters of ``config``'s network from a ``recognizer.msgpack`` file."""
    target = init_params(config, jax.random.PRNGKey(0))
    return serialization.from_bytes(target, path.read_bytes())


def config_dict(config: TrainConfig) -> dict[str, Any]:
    """``config`` as plain JSON-able data."""
    return asdict(config)


__all__ = [
    "METADATA_FILE",
    "WEIGHTS_FILE",
    "TrainConfig",
    "TrainResult",
    "calibrate_threshold",
    "confidence",
    "config_dict",
    "evaluate",
    "load_weights",
    "loss_fn",
    "make_optimizer",
    "make_step",
    "predict_probs",
    "save_weights",
    "train",
]
