"""The walker's lidar for many walkers at once, bit for bit the Box2D ray casts it replaces.

Each step the stock walker casts 10 rays from its hull with ``b2World.RayCast`` and a Python
callback per fixture hit: about as much time as the physics step itself. The fixtures a ray can
hit (category bit 1) are the terrain's edges and, on the hardcore terrain, its obstacles (4-vertex
polygons), all static at the origin; a ray's result is the smallest hit fraction over them.
:class:`BatchLidar` computes it for all the running slots of a population env with a few numpy
operations over the edges and polygons around each hull, repeating Box2D 2.3's
``b2EdgeShape::RayCast`` and ``b2PolygonShape::RayCast`` operation by operation in float32, so
every fraction (and so every observation and trajectory) is the one Box2D returns: tests compare
them ray by ray and over whole episodes.

Box2D clips each ray at its nearest hit so far, and a polygon's cast starts from that clip; a
polygon whose entry lies before the clip is accepted or refused the same either way (its exit
test compares against an entry below the clip), so the nearest hit does not depend on the order
Box2D visits the fixtures in, and the casts here all start from the full ray.

A slot whose terrain has other hittable fixtures is not covered: :meth:`BatchLidar.covers` says
so and the walker casts its own rays.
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


_FAR = _F32(1e6)  # padding polygons far to the right: never hit
_EDGE_BACK = _F32(1.0)  # edge windows start with the edge 1 m left of the hull


def _window(starts: np.ndarray, back: float) -> int:
    """Most of these sorted left ends between ``back`` left of a hull and the rays' reach to its
    right, over all hull positions, plus margin."""
    reach = back + stock.LIDAR_RANGE + 1.0
    counts = np.searchsorted(starts, starts + reach, side="right") - np.arange(len(starts))
    return int(counts.max(initial=0)) + 2


class BatchLidar:
    """Lidar fractions of many walkers per call.

    Args:
        num_slots: slots of the population env.

    Call :meth:`set_terrain` after each slot's reset, then :meth:`fractions` each step.
    """

    def __init__(self, num_slots: int) -> None:
        self._num_slots = num_slots
        self._covered = np.zeros(num_slots, dtype=bool)
        self._edges: np.ndarray | None = None  # (slots, E, 2, 2) float32, sorted by left x
        self._edge_starts: np.ndarray | None = None  # (slots, E)
        self._edge_window = 0
        self._polygons = np.zeros((num_slots, 0, 2, 4, 2), _F32)  # vertices, normals
        self._polygon_starts = np.zeros((num_slots, 0), _F32)
        self._polygon_window = 0
        # per slot, how far left of the hull its window starts: its widest polygon + margin
        self._polygon_back = np.zeros(num_slots, _F32)

    @property
    def covered(self) -> np.ndarray:
        """``(num_slots,)`` bool: the slots :meth:`fractions` can serve."""
        return self._covered

    def covers(self, slot: int) -> bool:
        """Whether :meth:`fractions` can serve ``slot``."""
        return bool(self._covered[slot])

    def set_terrain(
        self,
        slot: int,
        edges: tuple[np.ndarray, np.ndarray],
        polygons: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        """The slot's hittable fixtures: edge end points ``(v1, v2)``, ``(E, 2)`` each, and
        polygon ``(vertices, normals)``, ``(P, 4, 2)`` each, float32 (``polygons=None``: the
        terrain has other hittable fixtures, the slot is not covered)."""
        self._covered[slot] = False
        if polygons is None:
            return
        v1, v2 = edges
        order = np.argsort(v1[:, 0], kind="stable")  # gymnasium lists them right to left
        v1, v2 = v1[order], v2[order]
        if np.any(v2[:, 0] <= v1[:, 0]):
            return  # an edge that does not run left to right: windows would miss it
        if self._edges is None or self._edges.shape[1] != len(v1):
            if self._covered.any():
                return  # another edge count than the other slots: not batched
            self._edges = np.zeros((self._num_slots, len(v1), 2, 2), _F32)
            self._edge_starts = np.zeros((self._num_slots, len(v1)), _F32)
            self._edge_window = 0
        window = _window(v1[:, 0], float(_EDGE_BACK + np.max(v2[:, 0] - v1[:, 0])))
        if window > len(v1):
            return
        self._edges[slot, :, 0], self._edges[slot, :, 1] = v1, v2
        self._edge_starts[slot] = v1[:, 0]
        self._edge_window = max(self._edge_window, window)
        self._set_polygons(slot, *polygons)
        self._covered[slot] = True

    def _set_polygons(self, slot: int, vertices: np.ndarray, normals: np.ndarray) -> None:
        left = vertices[:, :, 0].min(axis=1) if len(vertices) else np.zeros(0, _F32)
        order = np.argsort(left, kind="stable")
        vertices, normals, left = vertices[order], normals[order], left[order]
        if len(vertices):
            back = _F32(np.max(vertices[:, :, 0].max(axis=1) - left) + 1.0)
            self._polygon_back[slot] = back
            self._polygon_window = max(self._polygon_window, _window(left, float(back)))
        # room for the slot's polygons plus a window of padding, for every slot
        needed = len(vertices) + self._polygon_window
        if needed > self._polygons.shape[1]:
            grow = needed - self._polygons.shape[1]
            pad = np.full((self._num_slots, grow, 2, 4, 2), _FAR, _F32)
            pad[:, :, 1] = _ONE  # normals of the padding (never reached)
            self._polygons = np.concatenate([self._polygons, pad], axis=1)
            self._polygon_starts = np.concatenate(
                [self._polygon_starts, np.full((self._num_slots, grow), _FAR, _F32)], axis=1
            )
        self._polygons[slot] = _FAR
        self._polygons[slot, :, 1] = _ONE
        self._polygon_starts[slot] = _FAR
        self._polygons[slot, : len(vertices), 0] = vertices
        self._polygons[slot, : len(vertices), 1] = normals
        self._polygon_starts[slot, : len(vertices)] = left

    def fractions(self, slots: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """``(K, 10)`` float32 lidar fractions of covered ``slots`` with hulls at ``positions``
        (``(K, 2)``, the hull positions as Box2D holds them)."""
        if len(slots) == 0:
            return np.zeros((0, NUM_RAYS), _F32)
        px64 = positions[:, 0].astype(np.float64)
        py64 = positions[:, 1].astype(np.float64)
        # the stock code builds p2 in float64; Box2D rounds both points to float32
        p1x = positions[:, 0].astype(_F32)[:, None, None]
        p1y = positions[:, 1].astype(_F32)[:, None, None]
        p2x = (px64[:, None] + RAY_OFFSETS[:, 0]).astype(_F32)[:, :, None]
        p2y = (py64[:, None] - RAY_OFFSETS[:, 1]).astype(_F32)[:, :, None]
        dx, dy = p2x - p1x, p2y - p1y
        ray = (p1x, p1y, dx, dy)
        nearest = self._edge_casts(slots, p1x[:, 0, 0], ray)
        if self._polygon_window:
            nearest = np.minimum(nearest, self._polygon_casts(slots, p1x[:, 0, 0], ray))
        return nearest

    def _around(self, starts: np.ndarray, x: np.ndarray, back, window: int):
        """``(K, window)`` indices of the fixtures from ``back`` left of each hull on."""
        first = (starts <= (x - back)[:, None]).sum(axis=1) - 1
        first = np.clip(first, 0, starts.shape[1] - window)
        return first[:, None] + np.arange(window)

    def _edge_casts(self, slots, x, ray) -> np.ndarray:
        """``b2EdgeShape::RayCast`` of the edges around each hull, one float32 operation at a
        time (a static body at the origin: the transform into the edge's frame is exact)."""
        p1x, p1y, dx, dy = ray
        index = self._around(self._edge_starts[slots], x, _EDGE_BACK, self._edge_window)
        edges = self._edges[slots[:, None], index]  # (K, W, 2 ends, 2)
        v1x, v1y = edges[:, None, :, 0, 0], edges[:, None, :, 0, 1]
        v2x, v2y = edges[:, None, :, 1, 0], edges[:, None, :, 1, 1]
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
        return np.where(hit, t, _ONE).min(axis=2)

    def _polygon_casts(self, slots, x, ray) -> np.ndarray:
        """``b2PolygonShape::RayCast`` of the polygons around each hull, face by face."""
        p1x, p1y, dx, dy = ray
        back = self._polygon_back[slots]
        index = self._around(self._polygon_starts[slots], x, back, self._polygon_window)
        polygons = self._polygons[slots[:, None], index]  # (K, W, vertices|normals, 4, 2)
        shape = (len(slots), NUM_RAYS, index.shape[1])
        lower, upper = np.zeros(shape, _F32), np.ones(shape, _F32)
        alive, entered = np.ones(shape, bool), np.zeros(shape, bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for i in range(4):
                vx, vy = polygons[:, None, :, 0, i, 0], polygons[:, None, :, 0, i, 1]
                nx, ny = polygons[:, None, :, 1, i, 0], polygons[:, None, :, 1, i, 1]
                numerator = nx * (vx - p1x) + ny * (vy - p1y)
                denominator = nx * dx + ny * dy
                alive &= ~((denominator == _ZERO) & (numerator < _ZERO))
                enter = alive & (denominator < _ZERO) & (numerator < lower * denominator)
                leave = alive & (denominator > _ZERO) & (numerator < upper * denominator)
                ratio = numerator / denominator
                lower = np.where(enter, ratio, lower)
                upper = np.where(leave, ratio, upper)
                entered |= enter
                alive &= ~(upper < lower)
        hit = alive & entered
        return np.where(hit, lower, _ONE).min(axis=2)
