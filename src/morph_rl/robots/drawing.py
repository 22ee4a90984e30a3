"""Small drawing helpers the robots' ``draw_body`` functions share (matplotlib is imported by the
functions that draw, not by this module)."""

from __future__ import annotations

import math

#: The default colour of a drawn body (matplotlib's tab10 blue, the ``free`` augmentation's).
DEFAULT_COLOR = "#1f77b4"


def lighten(color: str, amount: float) -> tuple[float, float, float]:
    """``color`` mixed with white (``amount`` 0: unchanged, 1: white)."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(color)
    return (r + (1 - r) * amount, g + (1 - g) * amount, b + (1 - b) * amount)


def capsule_outline(
    start: tuple[float, float], end: tuple[float, float], radius: float, points: int = 12
) -> list[tuple[float, float]]:
    """The outline of a 2-D capsule (a segment from ``start`` to ``end`` thickened by
    ``radius``, round ends) as polygon vertices."""
    (x0, y0), (x1, y1) = start, end
    angle = math.atan2(y1 - y0, x1 - x0)
    outline = []
    for (cx, cy), base in (((x1, y1), angle - math.pi / 2), ((x0, y0), angle + math.pi / 2)):
        for k in range(points + 1):
            a = base + math.pi * k / points
            outline.append((cx + radius * math.cos(a), cy + radius * math.sin(a)))
    return outline


def hide_axes(ax) -> None:
    """No ticks and no frame: a drawing, not a plot."""
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
