"""morph_rl: co-design a robot's body and its controller with evolution strategies."""

from __future__ import annotations

from morph_rl import envs as envs  # registers the gymnasium env ids
from morph_rl.augmentations import Augmentation, available_augmentations, register_augmentation
from morph_rl.morphology import BodyParameter, MorphologySpec, available_specs, get_spec

__all__ = [
    "Augmentation",
    "BodyParameter",
    "MorphologySpec",
    "available_augmentations",
    "available_specs",
    "get_spec",
    "register_augmentation",
]
__version__ = "0.1.0"
