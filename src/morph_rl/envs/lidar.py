"""The walker's lidar for many walkers at once, bit for bit the Box2D ray casts it replaces.

Each step the stock walker casts 10 rays from its hull with ``b2World.RayCast`` and a Python
callback per fixture hit: about as much time as the physics step itself. On the normal terrain
every fixture a ray can hit (category bit 1) is a terrain edge, and a ray's result is the
smallest hit fraction over those edges. :class:`BatchLidar` computes it for all the running
slots of a population env with a few numpy operations, repeating Box2D 2.3's
``b2EdgeShape::RayCast`` operation by operation in float32, so every fraction (and so every
observation and trajectory) is the one Box2D returns: tests compare them over whole episodes.

A slot whose terrain has other hittable fixtures (the hardcore terrain's stumps, stairs and pit
walls are polygons) is not covered: :meth:`BatchLidar.covers` says so and the walker casts its
own rays.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium.envs.box2d import bipedal_walker as stock

NUM_RAYS = 10
#: The stock ray offsets from the hull, ``(sin, cos)(1.5 i / 10) * LIDAR_RANGE`` in float64.
RAY_OFFSETS = np.array(
    [
        (math.sin(1.5 * i / 10.0) * stock.LIDAR_RANGE, math.cos(1.5 * i / 10.0) * stock.LIDAR_RANGE)
        for i in range(NUM_RAYS)
    ]
)
_F32 = np.float32
_ONE = _F32(1.0)
_ZERO = _F32(0.0)


def edge_window(edge_x: np.ndarray) -> int | None:
    """Edges a window must hold so that every edge a ray can reach is in it, or ``None`` when
    the edges do not run left to right (the window would not be contiguous)."""
    starts, ends = edge_x[:, 0], edge_x[:, 1]
    if starts.size < 2 or np.any(ends <= starts) or np.any(np.diff(starts) <= 0):
        return None
    shortest = float(np.min(ends - starts))
    # the rays reach at most LIDAR_RANGE to the right of the hull; 2 edges of margin each side
    return int(math.ceil(stock.LIDAR_RANGE / shortest)) + 4


class BatchLidar:
    """Lidar fractions of many walkers per call, for slots whose terrain is all edges.

    Args:
        num_slots: slots of the population env.

    Call :meth:`set_terrain` after each slot's reset, then :meth:`fractions` each step.
    """

    def __init__(self, num_slots: int) -> None:
        self._v1: np.ndarray | None = None  # (slots, edges, 2) float32
        self._v2: np.ndarray | None = None
        self._starts: np.ndarray | None = None  # (slots, edges) float32: each edge's left x
        self._covered = np.zeros(num_slots, dtype=bool)
        self._num_slots = num_slots
        self._window = 0

    @property
    def covered(self) -> np.ndarray:
        """``(num_slots,)`` bool: the slots :meth:`fractions` can serve."""
        return self._covered

    def covers(self, slot: int) -> bool:
        """Whether :meth:`fractions` can serve ``slot`` (its terrain is edges only)."""
        return bool(self._covered[slot])

    def set_terrain(self, slot: int, edges: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The slot's hittable edges, ``(v1, v2)`` of shape ``(E, 2)`` float32 (``None``: the
        terrain has other hittable fixtures, the slot is not covered)."""
        self._covered[slot] = False
        if edges is None:
            return
        order = np.argsort(edges[0][:, 0], kind="stable")  # gymnasium lists them right to left
        v1, v2 = edges[0][order], edges[1][order]
        window = edge_window(np.stack([v1[:, 0], v2[:, 0]], axis=1))
        if window is None or window > len(v1):
            return
        if self._v1 is None or self._v1.shape[1] != len(v1):
            if self._covered.any():
                return  # a terrain with another edge count than the other slots: not batched
            shape = (self._num_slots, len(v1), 2)
            self._v1, self._v2 = np.zeros(shape, _F32), np.zeros(shape, _F32)
            self._starts = np.zeros(shape[:2], _F32)
            self._window = 0
        self._v1[slot], self._v2[slot] = v1, v2
        self._starts[slot] = v1[:, 0]
        self._window = max(self._window, window)
        self._covered[slot] = True

    def fractions(self, slots: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """``(K, 10)`` float32 lidar fractions of covered ``slots`` with hulls at ``positions``
        (``(K, 2)``, the hull positions as Box2D holds them)."""
        if len(slots) == 0:
            return np.zeros((0, NUM_RAYS), _F32)
        assert self._v1 is not None and self._starts is not None
        px64 = positions[:, 0].astype(np.float64)
        py64 = positions[:, 1].astype(np.float64)
        # the stock code builds p2 in float64; Box2D rounds both points to float32
        p1x = positions[:, 0].astype(_F32)[:, None, None]
        p1y = positions[:, 1].astype(_F32)[:, None, None]
        p2x = (px64[:, None] + RAY_OFFSETS[:, 0]).astype(_F32)[:, :, None]
        p2y = (py64[:, None] - RAY_OFFSETS[:, 1]).astype(_F32)[:, :, None]

        # the edges around each hull: from 2 left of the one under it, `window` of them
        num_edges = self._starts.shape[1]
        first = (self._starts[slots] <= positions[:, :1].astype(_F32)).sum(axis=1) - 3
        first = np.clip(first, 0, num_edges - self._window)
        index = first[:, None] + np.arange(self._window)
        v1 = self._v1[slots[:, None], index]  # (K, W, 2)
        v2 = self._v2[slots[:, None], index]
        v1x, v1y = v1[:, None, :, 0], v1[:, None, :, 1]
        v2x, v2y = v2[:, None, :, 0], v2[:, None, :, 1]

        # b2EdgeShape::RayCast, one float32 operation at a time (a static body at the origin:
        # the transform into the edge's frame is exact)
        dx, dy = p2x - p1x, p2y - p1y
        ex, ey = v2x - v1x, v2y - v1y
        nx, ny = ey, -ex
        length = np.sqrt(nx * nx + ny * ny)
        inv_length = _ONE / length
        nx, ny = nx * inv_length, ny * inv_length
        numerator = nx * (v1x - p1x) + ny * (v1y - p1y)
        denominator = nx * dx + ny * dy
        with np.errstate(divide="ignore", invalid="ignore"):
            t = numerator / denominator
            qx, qy = p1x + t * dx, p1y + t * dy
            rr = ex * ex + ey * ey
            s = ((qx - v1x) * ex + (qy - v1y) * ey) / rr
        hit = (denominator != _ZERO) & (t >= _ZERO) & (t <= _ONE) & (s >= _ZERO) & (s <= _ONE)
        hit &= rr != _ZERO
        # Box2D keeps the nearest hit: each accepted fraction becomes the ray's new maximum
        return np.where(hit, t, _ONE).min(axis=2)
