"""Augmentations a user might register by mistake (``augmentation.module=tests.user_augmentations``):
the set-up check must refuse the first three by name; the last is finite where the check looks
(the stock body and the corners of the bounds) and NaN inside, so only training meets it."""

from __future__ import annotations

import math

from morph_rl import register_augmentation
from morph_rl.morphology import WALKER_DEFAULTS


@register_augmentation("test_nan")
def nan_everywhere(body):
    return math.nan


@register_augmentation("test_text")
def not_a_number(body):
    return "tall"


@register_augmentation("test_inf_at_a_corner")
def inf_at_a_corner(body):
    return math.inf if body["leg1_top_w"] < 3 else 1.0


@register_augmentation("test_nan_inside")
def nan_inside(body):
    """NaN for a body whose upper leg1 is wider than stock but not at its upper bound."""
    stock = WALKER_DEFAULTS["leg1_top_w"]
    return math.nan if stock < body["leg1_top_w"] < 1.75 * stock - 1e-6 else 1.0
