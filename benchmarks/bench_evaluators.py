"""Population evaluation throughput: the back-ends against a plain loop and EvoTorch.

    python benchmarks/bench_evaluators.py [--members 128] [--rounds 3] [--json out.json]

Measures env steps per second of evaluating one population (``--members`` members sampled
around one random policy, the original body, one episode each, the stock 1600-step limit) by:

* ``plain``: stock ``gym.make("BipedalWalker-v3")`` and a numpy MLP (:class:`NumpyMLP`), one
  member after the other, in this process (one core);
* ``serial``: the serial back-end (one persistent population env in this process);
* ``local``: the local back-end, one worker process per core;
* ``ray``: the Ray back-end, one actor per core;
* ``evotorch``: EvoTorch 0.6.1's ``GymNE`` + ``PGPE`` (``searcher.step()``: one generation of
  the same population size, the same 24-40-40-4 tanh policy as a torch module, ``num_actors``
  = cores, 1 episode each, around the same center with the same sigma). EvoTorch does not
  take episode seeds, so its episodes are not the same ones; every other path runs exactly the
  same episodes.

Every evaluator is built and warmed up (one untimed generation) before the timed rounds; the
paths run in interleaved rounds and each ratio is taken within a round (the machine is shared),
the median over rounds is reported. Beside wall-clock steps per second it reports steps per
CPU-second of the process and its workers (read from ``/proc``; Ray's own daemons not counted)
and CPU-seconds per wall-second: on a machine shared with other jobs a parallel path gets less
than a core per worker, and the per-CPU figure tells its efficiency apart from that. It also times the ES overhead: ``ask`` + ``tell`` of PEPG at
population 128 on the 2812-parameter genome, as a fraction of one generation's evaluation of
128 members by the local back-end.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from morph_rl.evaluation.backends import Evaluator, local_cores, make_evaluator
from morph_rl.evaluation.rollout import NO_SHAPING, RolloutConfig
from morph_rl.genome import GenomeLayout
from morph_rl.morphology import LEGS
from morph_rl.policy import MLPSpec, NumpyMLP

log = logging.getLogger("bench_evaluators")

PATHS = ("plain", "serial", "local", "ray", "evotorch")
RATIOS = {  # name: (numerator, denominator, target)
    "serial / plain": ("serial", "plain", 1.0),
    "local / serial": ("local", "serial", 1.8),
    "local / evotorch": ("local", "evotorch", 2.5),
    "ray / serial": ("ray", "serial", None),
}


class SeedMLP(nn.Module):
    """The seed's policy, 24 -> 40 -> 40 -> 4 with tanh everywhere, as a torch module."""

    def __init__(self, obs_length: int = 24, act_length: int = 4, hidden: int = 40) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(obs_length, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
            nn.Linear(hidden, act_length),
            nn.Tanh(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def to_torch_layout(spec: MLPSpec, flat: np.ndarray) -> torch.Tensor:
    """Our flat weights (per layer ``(in, out)`` row-major, then bias) in ``nn.Linear`` order."""
    parts = []
    for w, b in spec.unflatten(torch.as_tensor(flat, dtype=torch.float64)):
        parts += [w.T.reshape(-1), b]
    return torch.cat(parts)


def sample_population(layout: GenomeLayout, members: int, seed: int, sigma: float):
    """Members around one random policy with the original body (body genes 0); one seed each."""
    g = torch.Generator().manual_seed(seed)
    center = torch.randn(layout.num_params, generator=g, dtype=torch.float64) * 0.2
    noise = torch.randn(members, layout.num_params, generator=g, dtype=torch.float64) * sigma
    genomes = center + noise
    genomes[:, layout.slices["body"]] = 0.0
    center[layout.slices["body"]] = 0.0
    seeds = (np.arange(members, dtype=np.int64) + 1000 * seed)[:, None]
    return center.numpy(), genomes.numpy(), seeds


def plain_loop(layout: GenomeLayout, genomes: np.ndarray, seeds: np.ndarray) -> tuple[int, float]:
    env = gym.make("BipedalWalker-v3")
    weights = layout.split(genomes)[0].numpy()
    steps, start = 0, time.perf_counter()
    for w, seed in zip(weights, seeds[:, 0], strict=True):
        policy = NumpyMLP(layout.policy, w)
        obs, _ = env.reset(seed=int(seed))
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            done = terminated or truncated
            steps += 1
    elapsed = time.perf_counter() - start
    env.close()
    return steps, elapsed


def process_cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds so far of other processes (0 for one that is gone)."""
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                stat = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(stat[11]) + int(stat[12])  # utime, stime
    return total / os.sysconf("SC_CLK_TCK")


def ray_actor_pids(class_name: str) -> list[int]:
    """Pids of this machine's Ray actor processes of a class (Ray titles them ``ray::Class``)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    if f.read().startswith(f"ray::{class_name}".encode()):
                        pids.append(int(entry))
            except OSError:
                continue
    return pids


def timed(
    run: Callable[[], tuple[int, float]], worker_pids: Callable[[], list[int]] | None = None
) -> tuple[int, float, float]:
    """``(steps, wall seconds, CPU seconds of this process and the workers)`` of one run."""
    pids = worker_pids() if worker_pids is not None else []
    cpu0, own0 = process_cpu_seconds(pids), time.process_time()
    steps, wall = run()
    cpu = process_cpu_seconds(pids) - cpu0 + time.process_time() - own0
    return steps, wall, cpu


def backend_path(evaluator: Evaluator, genomes, seeds) -> Callable[[], tuple[int, float]]:
    def run() -> tuple[int, float]:
        start = time.perf_counter()
        results = evaluator.evaluate(genomes, seeds, shaping=NO_SHAPING)
        return int(results.lengths.sum()), time.perf_counter() - start

    return run


def make_evotorch_path(layout, center, members, sigma, actors) -> Callable[[], tuple[int, float]]:
    from evotorch.algorithms import PGPE
    from evotorch.neuroevolution import GymNE

    problem = GymNE(
        env="BipedalWalker-v3",
        network=SeedMLP,
        num_actors=actors,
        num_episodes=1,
        observation_normalization=False,
    )
    searcher = PGPE(
        problem,
        popsize=members,
        center_learning_rate=0.01,
        stdev_learning_rate=0.1,
        stdev_init=sigma,
        center_init=to_torch_layout(layout.policy, center[layout.slices["policy"]]).float(),
        optimizer="adam",
    )

    def run() -> tuple[int, float]:
        before = problem.interaction_count
        start = time.perf_counter()
        searcher.step()
        elapsed = time.perf_counter() - start
        return int(searcher.status["total_interaction_count"] - before), elapsed

    return run


def es_overhead(num_params: int, population: int = 128, generations: int = 10) -> float | None:
    """Median seconds of PEPG ``ask`` + ``tell`` per generation; ``None`` if not available."""
    try:
        from morph_rl.es import make_strategy
    except ImportError as e:
        print(f"ES overhead skipped: morph_rl.es is not available ({e})")
        return None
    strategy = make_strategy("pepg", num_params, population_size=population)
    g = torch.Generator().manual_seed(0)
    times = []
    for gen in range(generations + 2):
        start = time.perf_counter()
        x = strategy.ask()
        ask = time.perf_counter() - start
        fitness = torch.randn(x.shape[0], generator=g, dtype=torch.float64)
        start = time.perf_counter()
        strategy.tell(fitness)
        if gen >= 2:
            times.append(ask + time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--members", type=int, default=128)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sigma", type=float, default=0.1)
    parser.add_argument("--workers", type=int, default=None, help="default: all local cores")
    parser.add_argument("--chunks-per-worker", type=int, default=1)
    parser.add_argument("--paths", nargs="+", default=list(PATHS), choices=PATHS)
    parser.add_argument(
        "--also-chunks-per-worker",
        type=int,
        nargs="*",
        default=[],
        help="extra local back-end rows with these chunks_per_worker values",
    )
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(1)

    workers = args.workers or local_cores()
    layout = GenomeLayout(MLPSpec(), LEGS)
    config = RolloutConfig(layout)
    center, genomes, seeds = sample_population(layout, args.members, args.seed, args.sigma)
    load_before = os.getloadavg()

    evaluators: list[Evaluator] = []
    paths: dict[str, Callable[[], tuple[int, float]]] = {}
    pid_finders: dict[str, Callable[[], list[int]]] = {}
    ray_started = False
    setup = time.perf_counter()
    if {"ray", "evotorch"} & set(args.paths):
        import ray

        # both Ray users share one Ray: our actors hold one CPU each, EvoTorch's need one
        # free CPU to be placed, and only one path runs at a time
        ray.init(num_cpus=2 * workers, include_dashboard=False, log_to_driver=False)
        ray_started = True
    for name in args.paths:
        if name == "plain":
            paths[name] = lambda: plain_loop(layout, genomes, seeds)
        elif name == "evotorch":
            paths[name] = make_evotorch_path(layout, center, args.members, args.sigma, workers)
            pid_finders[name] = lambda: ray_actor_pids("EvaluationActor")
        else:
            kwargs = {} if name == "serial" else {"num_workers": workers}
            if name != "serial":
                kwargs["chunks_per_worker"] = args.chunks_per_worker
            evaluator = make_evaluator(name, config, **kwargs)
            evaluators.append(evaluator)
            paths[name] = backend_path(evaluator, genomes, seeds)
            if name != "serial":
                pid_finders[name] = lambda ev=evaluator: ev.worker_pids
    for cpw in args.also_chunks_per_worker:
        evaluator = make_evaluator("local", config, num_workers=workers, chunks_per_worker=cpw)
        evaluators.append(evaluator)
        paths[f"local/cpw={cpw}"] = backend_path(evaluator, genomes, seeds)
        pid_finders[f"local/cpw={cpw}"] = lambda ev=evaluator: ev.worker_pids
    for name in paths:
        if name != "plain":
            paths[name]()  # warm-up: workers started, envs built, actors placed
    setup = time.perf_counter() - setup

    rounds = []
    for k in range(args.rounds):
        rounds.append({name: timed(run, pid_finders.get(name)) for name, run in paths.items()})
        log.warning("round %d: %s", k, {n: round(r[0] / r[1]) for n, r in rounds[-1].items()})

    es_seconds = es_overhead(layout.num_params) if "local" in paths else None
    local_gen_seconds = (
        float(np.median([r["local"][1] for r in rounds])) if "local" in paths else None
    )
    for evaluator in evaluators:
        evaluator.close()
    if ray_started:
        ray.shutdown()
    load_after = os.getloadavg()

    lengths = None
    table = {}
    for name in paths:
        sps = [r[name][0] / r[name][1] for r in rounds]
        per_cpu = [r[name][0] / r[name][2] for r in rounds]
        table[name] = {
            "steps": [r[name][0] for r in rounds],
            "seconds": [r[name][1] for r in rounds],
            "cpu_seconds": [r[name][2] for r in rounds],
            "steps_per_second": float(np.median(sps)),
            "steps_per_second_rounds": sps,
            "steps_per_cpu_second": float(np.median(per_cpu)),
            "cores_busy": float(np.median([r[name][2] / r[name][1] for r in rounds])),
        }
    with make_evaluator("serial", config) as serial:
        lengths = serial.evaluate(genomes, seeds, shaping=NO_SHAPING).lengths[:, 0]
    ratios = {}
    for label, (num, den, target) in RATIOS.items():
        if num in paths and den in paths:
            within = [(r[num][0] / r[num][1]) / (r[den][0] / r[den][1]) for r in rounds]
            ratios[label] = {"median": float(np.median(within)), "rounds": within, "target": target}

    print(
        f"\n{args.members} members x 1 episode, lengths min {lengths.min()} median "
        f"{int(np.median(lengths))} max {lengths.max()} ({lengths.sum()} steps); {workers} "
        f"workers on {local_cores()} cores ({platform.processor() or platform.machine()}); "
        f"median of {args.rounds} interleaved rounds; load average {load_before[0]:.2f} before, "
        f"{load_after[0]:.2f} after; setup {setup:.0f} s"
    )
    print(
        "\n| path | env steps | steps/s (median) | steps/s per round | steps per CPU-second "
        "| CPU-s / wall-s |"
    )
    print("|---|---|---|---|---|---|")
    for name, row in table.items():
        per_round = ", ".join(f"{s:.0f}" for s in row["steps_per_second_rounds"])
        print(
            f"| {name} | {row['steps'][0]} | {row['steps_per_second']:.0f} | {per_round} | "
            f"{row['steps_per_cpu_second']:.0f} | {row['cores_busy']:.2f} |"
        )
    print("\n| ratio | median | per round | target |")
    print("|---|---|---|---|")
    for label, row in ratios.items():
        per_round = ", ".join(f"{s:.2f}" for s in row["rounds"])
        target = "-" if row["target"] is None else f">= {row['target']}x"
        verdict = (
            ""
            if row["target"] is None
            else (" (met)" if row["median"] >= row["target"] else " (missed)")
        )
        print(f"| {label} | {row['median']:.2f}x | {per_round} | {target}{verdict} |")
    es = None
    if es_seconds is not None and local_gen_seconds is not None:
        generation_128 = local_gen_seconds * 128 / args.members
        es = {
            "ask_tell_seconds": es_seconds,
            "local_generation_seconds_128": generation_128,
            "fraction": es_seconds / generation_128,
        }
        print(
            f"\nES overhead: PEPG ask + tell at population 128, {layout.num_params} params: "
            f"{1e3 * es_seconds:.1f} ms = {100 * es['fraction']:.2f} % of one generation's "
            f"evaluation by the local back-end ({generation_128:.2f} s for 128 members"
            f"{'' if args.members == 128 else ', scaled from ' + str(args.members)})"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "args": vars(args),
                    "workers": workers,
                    "cores": local_cores(),
                    "episode_lengths": lengths.tolist(),
                    "load_average": {"before": load_before, "after": load_after},
                    "paths": table,
                    "ratios": ratios,
                    "es_overhead": es,
                },
                f,
                indent=2,
            )


if __name__ == "__main__":
    main()
