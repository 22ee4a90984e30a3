"""The batched lidar returns Box2D's ray-cast fractions bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium.envs.box2d.bipedal_walker import BipedalWalkerHeuristics
from tensordict import TensorDict

from morph_rl.envs.lidar import RAY_OFFSETS, BatchLidar
from morph_rl.envs.population import PopulationWalkerEnv
from morph_rl.envs.walker import EvolvableBipedalWalker, _LidarCallback


def box2d_fractions(walker, x, y):
    ray = _LidarCallback()
    out = []
    for dx, dy in RAY_OFFSETS:
        ray.fraction = 1.0
        walker.world.RayCast(ray, (x, y), (x + dx, y - dy))
        out.append(ray.fraction)
    return np.array(out, dtype=np.float32)


def test_fractions_equal_box2d_ray_casts_anywhere_over_the_terrain():
    walkers = [EvolvableBipedalWalker() for _ in range(4)]
    lidar = BatchLidar(4)
    for slot, walker in enumerate(walkers):
        walker.reset(seed=slot)
        lidar.set_terrain(slot, walker.terrain_edges())
        assert lidar.covers(slot)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(300):
        slots = rng.choice(4, size=3, replace=False)
        # float32 positions, as Box2D holds them: over the whole course, low and high, and
        # right above terrain vertices (multiples of the terrain step)
        x = np.where(
            rng.random(3) < 0.5,
            rng.uniform(-1, 95, 3),
            np.round(rng.uniform(0, 95, 3) / (14 / 30)) * (14 / 30),
        )
        y = rng.uniform(2.0, 8.0, 3)
        positions = np.stack([x, y], 1).astype(np.float32).astype(np.float64)
        got = lidar.fractions(slots, positions)
        for row, slot in enumerate(slots):
            expected = box2d_fractions(walkers[slot], *positions[row])
            np.testing.assert_array_equal(got[row], expected)
            hits += int((expected < 1).sum())
    assert hits > 2000  # most rays hit the ground, some miss


def test_terrain_edges_are_the_box2d_edge_fixtures():
    walker = EvolvableBipedalWalker()
    walker.reset(seed=2)
    fixtures = sorted(
        tuple(map(tuple, f.shape.vertices))
        for body in walker.terrain
        for f in body.fixtures
        if f.filterData.categoryBits & 1
    )
    assert all(type(f.shape).__name__ == "b2EdgeShape" for b in walker.terrain for f in b.fixtures)
    assert all(tuple(b.position) == (0, 0) and b.angle == 0 for b in walker.terrain)
    v1, v2 = walker.terrain_edges()
    assert sorted(zip(map(tuple, v1.tolist()), map(tuple, v2.tolist()), strict=True)) == fixtures


def test_hardcore_terrain_is_left_to_box2d():
    walker = EvolvableBipedalWalker(hardcore=True)
    walker.reset(seed=1)
    assert walker.terrain_edges() is None  # stumps, stairs and pits are polygons
    lidar = BatchLidar(1)
    lidar.set_terrain(0, walker.terrain_edges())
    assert not lidar.covers(0)


def test_the_population_env_walks_the_stock_env_s_whole_course_bit_for_bit():
    seeds = [6, 9]  # the heuristic walks the whole course (6: to the end, 9: for 1600 steps)
    stock, actions = [], []
    for seed in seeds:
        env, controller = gym.make("BipedalWalker-v3"), BipedalWalkerHeuristics()
        obs, _ = env.reset(seed=seed)
        trace, acts, done = [obs], [], False
        while not done:
            acts.append(np.asarray(controller.step_heuristic(obs), dtype=np.float32))
            obs, reward, terminated, truncated, _ = env.step(acts[-1])
            trace.append(obs)
            done = terminated or truncated
        stock.append(trace)
        actions.append(acts)
    assert min(len(a) for a in actions) > 1500
    env = PopulationWalkerEnv(2)
    td = env.reset(
        TensorDict({"episode_seed": torch.tensor(seeds)}, batch_size=[2]), set_state=True
    )
    for slot in range(2):
        np.testing.assert_array_equal(td["observation"][slot].numpy(), stock[slot][0])
    for t in range(max(len(a) for a in actions)):
        action = np.stack([a[min(t, len(a) - 1)] for a in actions])
        td = env.step(TensorDict({"action": torch.from_numpy(action)}, batch_size=[2]))["next"]
        for slot in range(2):
            if t < len(actions[slot]):
                np.testing.assert_array_equal(td["observation"][slot].numpy(), stock[slot][t + 1])
