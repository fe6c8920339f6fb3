"""Variant recognition of the part in the gripper from one PTSS depth frame (paper §4.3).

:func:`recognize` crops the frame around the projected TCP (``crop.py``), runs the network and
answers a class name, or ``UNKNOWN`` when the largest class probability is below the calibrated
threshold (the network's reject output, if it has one, takes the rest of the probability) or
when no usable crop exists. The shipped weights in ``weights/`` load on first
use; ``kittingbot train-recognizer`` rebuilds them.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import NDArray

from kittingbot.core.records import RGBDFrame
from kittingbot.perception.variants.crop import Crop, CropParams, crop_at_tcp
from kittingbot.perception.variants.model import NetConfig, VariantNet, logits
from kittingbot.perception.variants.train import METADATA_FILE, WEIGHTS_FILE, load_weights

F64 = NDArray[np.float64]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
"""Directory of the shipped ``recognizer.msgpack`` and ``metadata.json``."""
UNKNOWN = "unknown"
"""Label of a part that is none of the known variants (or that could not be cropped)."""


@dataclass(frozen=True)
class VariantPrediction:
    """A recognition. ``label``: a class name ("es1", "es2") or ``UNKNOWN``; ``probabilities``
    (n_classes,) the classes' softmax outputs in the order of ``classes`` (NaN when no crop was
    possible); ``confidence`` the largest of them; ``crop`` the network's input; ``reason`` why
    the answer is ``UNKNOWN`` (empty otherwise); ``reject_probability`` the network's "none of
    them" output (0 for a network without one): with it the probabilities sum to 1."""

    label: str
    probabilities: F64
    confidence: float
    classes: tuple[str, ...]
    crop: Crop
    reason: str = ""
    reject_probability: float = 0.0


class VariantRecognizer:
    """A loaded network with its classes, crop geometry and threshold; apply is jitted."""

    def __init__(
        self,
        params: Any,
        net: NetConfig,
        classes: tuple[str, ...],
        threshold: float,
        crop: CropParams,
    ) -> None:
        if len(classes) != net.n_classes:
            raise ValueError(f"{len(classes)} class names for {net.n_classes} outputs")
        self.params = params
        self.net = net
        self.classes = classes
        self.threshold = float(threshold)
        self.crop_params = crop
        model = VariantNet(net)
        self._apply = jax.jit(lambda p, x: jax.nn.softmax(logits(model, p, x)))

    @classmethod
    def from_dir(cls, directory: Path = WEIGHTS_DIR) -> VariantRecognizer:
        """Load ``recognizer.msgpack`` + ``metadata.json`` from ``directory``."""
        meta = json.loads((directory / METADATA_FILE).read_text())
        n = meta["net"]
        net = NetConfig(
            n["n_classes"], tuple(n["conv_features"]), tuple(n["hidden"]), n.get("reject", False)
        )
        params = load_weights(directory / WEIGHTS_FILE, net)
        return cls(
            params, net, tuple(meta["classes"]), meta["threshold"], CropParams(**meta["crop"])
        )

    def outputs(self, images: NDArray[np.float32]) -> F64:
        """Softmax (n, n_outputs) of crops (n, 64, 64) or (n, 64, 64, 1): the classes, then the
        reject output if the network has one."""
        x = np.asarray(images, np.float32)
        if x.ndim == 3:
            x = x[..., None]
        return np.asarray(self._apply(self.params, jnp.asarray(x)), dtype=np.float64)

    def probabilities(self, images: NDArray[np.float32]) -> F64:
        """The classes' softmax outputs (n, n_classes) of crops (n, 64, 64) or (n, 64, 64, 1)."""
        return self.outputs(images)[:, : self.net.n_classes]

    def label_of(self, probs: F64) -> str:
        """Class name, or ``UNKNOWN`` below the threshold, of one vector of class
        probabilities (n_classes,)."""
        k = int(np.argmax(probs))
        return self.classes[k] if probs[k] >= self.threshold else UNKNOWN

    def recognize(self, frame: RGBDFrame, T_world_tcp: F64) -> VariantPrediction:
        """Recognize the part held at ``T_world_tcp`` (4, 4, world; from the arm's kinematics)
        in the PTSS ``frame``."""
        crop = crop_at_tcp(frame, T_world_tcp, self.crop_params)
        if not crop.ok:
            nan = np.full(self.net.n_classes, np.nan)
            return VariantPrediction(
                UNKNOWN, nan, float("nan"), self.classes, crop, crop.reason, float("nan")
            )
        out = self.outputs(crop.image[None])[0]
        probs = out[: self.net.n_classes]
        reject = float(out[self.net.n_classes]) if self.net.reject else 0.0
        label = self.label_of(probs)
        conf = float(probs.max())
        reason = "" if label != UNKNOWN else f"confidence {conf:.3f} < {self.threshold:.3f}"
        return VariantPrediction(label, probs, conf, self.classes, crop, reason, reject)


@functools.lru_cache(maxsize=1)
def shipped_recognizer() -> VariantRecognizer:
    """The recognizer of the weights shipped with the package (loaded once)."""
    return VariantRecognizer.from_dir(WEIGHTS_DIR)


def recognize(frame: RGBDFrame, T_world_tcp: F64) -> VariantPrediction:
    """:meth:`VariantRecognizer.recognize` with the shipped weights."""
    return shipped_recognizer().recognize(frame, T_world_tcp)


__all__ = [
    "UNKNOWN",
    "WEIGHTS_DIR",
    "VariantPrediction",
    "VariantRecognizer",
    "recognize",
    "shipped_recognizer",
]
