"""MuJoCo env throughput on one core: plain gymnasium loop vs the TorchRL population env.

    python benchmarks/bench_mujoco.py [--robot hopper] [--members 128] [--rounds 3]
        [--slots 16 64 128] [--json out.json] [--markdown out.md]

Measures, in one process pinned to one core, env steps per second of:

* ``plain``: the stock gymnasium env (``gymnasium.make("Hopper-v5")``, with its wrappers)
  driven by a numpy MLP per member (float64, :class:`NumpyMLP`), one episode after the other;
* ``torchrl/K``: the robot's population env (:mod:`morph_rl.envs.gym_population`, ``K`` slots)
  with ``BodyParams`` and ``AugmentReward`` and the batched population policy, through
  :func:`rollout_episodes`, every member with the original body;
* ``torchrl/K, new bodies``: the same with every member a body of its own near the stock one
  (body genes ``N(0, 0.1^2)``), so every episode compiles its MuJoCo model (what a training
  generation pays; its episodes differ from the others', so its ratio is indicative);
* ``ceiling``: the simulator alone: the torchrl paths' episodes replayed from their recorded
  float32 actions through the stock env's own ``step`` (unwrapped: no policy, no TorchRL, no
  gymnasium wrappers; resets included).

Two populations of ``--members`` members, one seed each, the same for every path:

* ``random``: members around one random policy (:func:`common.sample_population`): the
  hopper falls within 10 to 60 steps, so resets weigh most (early training);
* ``passive``: every weight 0 (zero torque): the episodes last 100 to 200 steps and the policy
  still runs its full arithmetic, so ``plain`` runs exactly the torchrl paths' episodes.

With random weights the float64 numpy policy's actions differ from the population policy's
float32 ones in the last bits and a few episodes end a step apart (the ``env steps`` column).
The paths run in interleaved rounds; each ratio is taken within a round (the machine may be
shared), and its median over rounds is reported with its min-max.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from bench_env import pin_to_one_core, torchrl_path
from common import (
    format_ratio,
    length_summary,
    machine_info,
    markdown_table,
    plain_episodes,
    rounds_table,
    sample_population,
)

from morph_rl.genome import GenomeLayout
from morph_rl.policy import MLPSpec
from morph_rl.robots import get_robot

SLOTS = (16, 64, 128)
POPULATIONS = ("random", "passive")


def population(layout: GenomeLayout, kind: str, members: int, seed: int):
    """``(genomes, seeds)`` of one of :data:`POPULATIONS`, the original body."""
    _, genomes, seeds = sample_population(layout, members, seed)
    if kind == "passive":
        genomes[:] = 0.0
    return genomes, seeds


def plain_loop(robot, layout: GenomeLayout, genomes, seeds, policy: str = "numpy", record=False):
    """The stock env (with gymnasium's wrappers) and one MLP per member, episode after episode
    (:func:`common.plain_episodes`): ``(steps, seconds)``, and with ``record=True`` every
    episode's actions."""
    stock_id = robot.terrain(next(iter(robot.terrains))).stock_id
    out = plain_episodes(
        layout, genomes, seeds, policy=policy, record=record, fresh_world=False, env_id=stock_id
    )
    steps = int(out.lengths.sum())
    return (steps, out.seconds, out.actions) if record else (steps, out.seconds)


def replay(robot, episodes, seeds) -> tuple[int, float]:
    """The recorded episodes through the stock env's unwrapped ``step``."""
    env = gym.make(robot.terrain(next(iter(robot.terrains))).stock_id).unwrapped
    steps, start = 0, time.perf_counter()
    for actions, seed in zip(episodes, seeds[:, 0], strict=True):
        env.reset(seed=int(seed))
        for action in actions:
            env.step(action)
        steps += len(actions)
    return steps, time.perf_counter() - start


def run_mujoco_benchmark(
    robot: str = "hopper",
    members: int = 128,
    seed: int = 0,
    rounds: int = 3,
    slots: Sequence[int] = SLOTS,
) -> dict[str, Any]:
    """Time every path of every population in ``rounds`` interleaved rounds, in this process
    as it is pinned; per population and path ``steps`` (first round), ``steps_per_second``
    (median over rounds) and the per-round ratios ``vs_plain`` and ``vs_ceiling``."""
    entry = get_robot(robot)
    layout = GenomeLayout(MLPSpec(entry.obs_dim, entry.action_dim), entry.spec())
    out: dict[str, Any] = {"robot": robot, "members": members, "seed": seed, "rounds": rounds}
    out["cores"] = sorted(os.sched_getaffinity(0))
    out["populations"] = {}
    for kind in POPULATIONS:
        genomes, seeds = population(layout, kind, members, seed)
        _, _, episodes = plain_loop(entry, layout, genomes, seeds, policy="exact", record=True)
        rng = np.random.default_rng(seed)

        def new_bodies(g=genomes, s=seeds, rng=rng):
            # drawn afresh every round: no model is in the process's cache yet
            bodies = g.copy()
            bodies[:, layout.slices["body"]] = rng.normal(0, 0.1, (members, layout.body_size))
            return torchrl_path(layout, bodies, s, max(slots))

        paths = {
            "plain": lambda g=genomes, s=seeds: plain_loop(entry, layout, g, s),
            "ceiling": lambda e=episodes, s=seeds: replay(entry, e, s),
            **{
                f"torchrl/{k}": (lambda k=k, g=genomes, s=seeds: torchrl_path(layout, g, s, k))
                for k in slots
            },
            f"torchrl/{max(slots)}, new bodies": new_bodies,
        }
        results = [{name: run() for name, run in paths.items()} for _ in range(rounds)]
        table = rounds_table(results, {"vs_plain": "plain", "vs_ceiling": "ceiling"})
        best = max((n for n in table if n.startswith("torchrl/") and "," not in n),
                   key=lambda n: table[n]["vs_plain"]["median"])  # fmt: skip
        out["populations"][kind] = {
            "episode_lengths": length_summary(episodes),
            "paths": table,
            "best_slots": best,
        }
    return out


def format_mujoco(result: dict[str, Any]) -> str:
    """Per population a summary line and a markdown table."""
    parts = []
    for kind, pop in result["populations"].items():
        lengths = pop["episode_lengths"]
        best = pop["paths"][pop["best_slots"]]
        parts.append(
            f"**{result['robot']}, {kind} population**: {result['members']} episodes, lengths "
            f"min {lengths['min']} median {lengths['median']} max {lengths['max']} "
            f"({lengths['total']} steps); one core; median of {result['rounds']} interleaved "
            f"rounds. Best slot count: {pop['best_slots']}, {format_ratio(best['vs_plain'])} "
            "the plain loop."
        )
        rows = [
            [name, row["steps"], f"{row['steps_per_second']:.0f}",
             format_ratio(row["vs_plain"]), format_ratio(row["vs_ceiling"])]
            for name, row in pop["paths"].items()
        ]  # fmt: skip
        parts.append(
            markdown_table(["path", "env steps", "steps/s", "vs plain", "vs ceiling"], rows)
        )
    return "\n\n".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="hopper")
    parser.add_argument("--members", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--slots", type=int, nargs="+", default=list(SLOTS))
    parser.add_argument("--json", default=None)
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args()
    core = pin_to_one_core()
    load_before = os.getloadavg()
    result = run_mujoco_benchmark(args.robot, args.members, args.seed, args.rounds, args.slots)
    result["machine"] = machine_info() | {"pinned_core": core, "load_before": list(load_before)}
    result["machine"]["load_after"] = list(os.getloadavg())
    text = format_mujoco(result)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    if args.markdown:
        with open(args.markdown, "w") as f:
            load = result["machine"]
            f.write(
                f"# MuJoCo env benchmark\n\n`{load['command']}` at commit `{load['git_commit']}`, "
                f"{load['date_utc']}, {load['cpu_model']}, load average {load_before[0]:.1f} "
                f"before and {load['load_after'][0]:.1f} after.\n\n{text}\n"
            )


if __name__ == "__main__":
    main()
