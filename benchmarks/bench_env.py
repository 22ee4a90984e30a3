"""Env throughput on one core: plain gymnasium loop vs the TorchRL population env.

    python benchmarks/bench_env.py [--members 64] [--json out.json]

Measures, in one run pinned to one core, env steps per second of:

* ``plain``: stock ``BipedalWalker-v3`` (``gymnasium.make``) driven by a numpy MLP per member
  in a plain gymnasium loop;
* ``torchrl/K``: the population env with ``BodyParams`` and ``AugmentReward`` and the batched
  population policy, ``K`` slots (1, 16, 64), through :func:`rollout_episodes`;
* ``ceiling``: the simulator's own ceiling: the same episodes replayed from recorded actions on
  the walker, with no policy and no TorchRL (resets included).

The episodes are the same in every path: ``--members`` members sampled around one random
policy (so some fall at once and some stand for the whole 1600 steps), one seed each.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np
import torch

from morph_rl.envs.walker import EvolvableBipedalWalker
from morph_rl.evaluation.rollout import RolloutConfig, evaluate_genomes
from morph_rl.genome import GenomeLayout
from morph_rl.morphology import LEGS
from morph_rl.policy import MLPSpec, NumpyMLP


def sample_members(layout: GenomeLayout, members: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    center = torch.randn(layout.num_params, generator=g, dtype=torch.float64) * 0.2
    center[layout.slices["body"]] = 0.0
    return center + torch.randn(members, layout.num_params, generator=g, dtype=torch.float64) * 0.1


def plain_loop(layout, genomes, seeds) -> tuple[int, float]:
    env = gym.make("BipedalWalker-v3")
    weights = layout.split(genomes)[0].numpy()
    steps, start = 0, time.perf_counter()
    for w, seed in zip(weights, seeds, strict=True):
        policy = NumpyMLP(layout.policy, w)
        obs, _ = env.reset(seed=int(seed))
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            done = terminated or truncated
            steps += 1
    return steps, time.perf_counter() - start


def record_actions(layout, genomes, seeds) -> list[np.ndarray]:
    """Actions of each episode on the walker (untimed), to replay for the ceiling."""
    env = EvolvableBipedalWalker()
    weights = layout.split(genomes)[0].numpy()
    episodes = []
    for w, seed in zip(weights, seeds, strict=True):
        policy = NumpyMLP(layout.policy, w)
        obs, _ = env.reset(seed=int(seed))
        actions = []
        for _ in range(1600):
            action = policy(obs)
            actions.append(action)
            obs, _, terminated, _, _ = env.step(action)
            if terminated:
                break
        episodes.append(np.array(actions))
    return episodes


def replay(episodes, seeds) -> tuple[int, float]:
    env = EvolvableBipedalWalker()
    steps, start = 0, time.perf_counter()
    for actions, seed in zip(episodes, seeds, strict=True):
        env.reset(seed=int(seed))
        for action in actions:
            env.step(action)
        steps += len(actions)
    return steps, time.perf_counter() - start


def torchrl_path(layout, genomes, seeds, slots) -> tuple[int, float]:
    config = RolloutConfig(layout, num_slots=slots)
    env = config.make_env()
    start = time.perf_counter()
    results = evaluate_genomes(config, genomes, seeds[:, None], env=env)
    elapsed = time.perf_counter() - start
    env.close()
    return int(results.lengths.sum()), elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--members", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()

    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    torch.set_num_threads(1)
    layout = GenomeLayout(MLPSpec(), LEGS)
    genomes = sample_members(layout, args.members, args.seed)
    seeds = np.arange(args.members) + 1000 * args.seed

    episodes = record_actions(layout, genomes, seeds)
    lengths = np.array([len(a) for a in episodes])
    paths = {
        "plain": lambda: plain_loop(layout, genomes, seeds),
        "ceiling": lambda: replay(episodes, seeds),
        **{
            f"torchrl/{k}": (lambda k=k: torchrl_path(layout, genomes, seeds, k))
            for k in (1, 16, 64)
        },
    }
    # interleaved rounds: the machine is shared, so each ratio is taken within one round and
    # the median over rounds is reported
    rounds = [{name: run() for name, run in paths.items()} for _ in range(args.rounds)]
    print(
        f"{args.members} episodes, lengths min {lengths.min()} median {int(np.median(lengths))} "
        f"max {lengths.max()}, {lengths.sum()} steps; one core; median of {args.rounds} rounds"
    )
    print("| path | env steps | steps/s | vs plain | vs ceiling |")
    print("|---|---|---|---|---|")
    table = {}
    for name in paths:
        sps = [r[name][0] / r[name][1] for r in rounds]
        vs_plain = [s / (r["plain"][0] / r["plain"][1]) for s, r in zip(sps, rounds, strict=True)]
        vs_ceiling = [
            s / (r["ceiling"][0] / r["ceiling"][1]) for s, r in zip(sps, rounds, strict=True)
        ]
        table[name] = {
            "steps": rounds[0][name][0],
            "steps_per_second": float(np.median(sps)),
            "vs_plain": float(np.median(vs_plain)),
            "vs_ceiling": float(np.median(vs_ceiling)),
        }
        row = table[name]
        print(
            f"| {name} | {row['steps']} | {row['steps_per_second']:.0f} | "
            f"{row['vs_plain']:.2f}x | {row['vs_ceiling']:.2f}x |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=2)


if __name__ == "__main__":
    main()
