"""Score a trained genome: ``python -m morph_rl.evaluate <run dir> [--episodes 100]``.

Evaluates the run's final or best genome over the **test** episode seeds (:mod:`morph_rl.seeds`:
episodes no training, selection or stopping decision has seen) with the plain reward (no
training fitness rule), prints mean +/- sample std of the augmented and the raw return, which genome
was scored, and whether the task is solved (raw mean >= the robot's solved score, the walker's
300; ``null`` for a robot without one), and writes a picture of the body
and an episode video into ``<run dir>/evaluation/`` (or ``--out``), with the numbers and every
episode's return in ``evaluation.json``.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from morph_rl.checkpoint import describe_genome
from morph_rl.composition import build_run, load_genome
from morph_rl.config import load_run_config
from morph_rl.evaluation.backends import make_evaluator
from morph_rl.evaluation.base import evaluate_one_genome
from morph_rl.run_files import EVALUATION, EVALUATION_DIR, write_json
from morph_rl.seeds import SeedSet, seed_set
from morph_rl.training.media import record_episode, save_body_picture


def evaluate_run(
    run_dir: str | Path,
    which: str = "best_eval",
    episodes: int = 100,
    seeds: SeedSet = "test",
    seed: int | None = None,
    backend: str = "local",
    num_workers: int | None = None,
    out_dir: str | Path | None = None,
    video: bool = True,
) -> dict:
    """Evaluate a run's genome over ``episodes`` episodes of a seed set; returns the numbers
    written to ``evaluation.json`` (in ``out_dir``, default ``<run_dir>/evaluation``)."""
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    rollout = build_run(cfg).rollout
    solved_return = rollout.robot.solved_return
    genome, layout = load_genome(run_dir, which)
    provenance = describe_genome(run_dir, which)
    episode_seeds = seed_set(seeds, episodes, seed)
    with make_evaluator(backend, rollout, num_workers=num_workers) as evaluator:
        results = evaluate_one_genome(evaluator, genome.numpy(), episode_seeds)
    raw, augmented = results.raw_returns[:, 0], results.returns[:, 0]
    spec = layout.morphology
    body = spec.full_body(layout.body(genome))
    out = Path(out_dir) if out_dir else run_dir / EVALUATION_DIR
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "run_dir": str(run_dir),
        "genome": which,
        "genome_source": provenance,
        "seed_set": seeds if seed is None else f"{seeds} (seed {seed})",
        "episodes": episodes,
        "augmentation": cfg.augmentation.name,
        "raw_return_mean": float(raw.mean()),
        "raw_return_std": _sample_std(raw),
        "return_mean": float(augmented.mean()),
        "return_std": _sample_std(augmented),
        "fall_fraction": float(results.fell.mean()),
        "raw_returns": [round(float(x), 4) for x in raw],
        "solved": None if solved_return is None else bool(raw.mean() >= solved_return),
        "solved_return": solved_return,
        "body": body,
        "body_picture": str(
            save_body_picture(
                body,
                out / f"body_{which}.png",
                title=f"{cfg.augmentation.name} ({which})",
                robot=spec.robot,
            )
        ),
    }
    if video:
        path, _ = record_episode(rollout, genome, int(episode_seeds[0]), out / f"episode_{which}")
        if path is not None:
            summary["video"] = str(path)
    write_json(out / Path(EVALUATION).name, summary)
    return summary


def _sample_std(values) -> float | None:
    """The sample std (ddof = 1); ``None`` for a single value."""
    return float(values.std(ddof=1)) if len(values) > 1 else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m morph_rl.evaluate", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("run_dir", help="a training run directory (with checkpoints/last.pt)")
    parser.add_argument("--genome", default="best_eval", choices=["best_eval", "mean", "best_ever"])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--seeds",
        default="test",
        choices=["test", "check"],
        help="episode seed set: test (never seen in training, the default) or the solved check's",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="another generator seed for the seed set"
    )
    parser.add_argument("--backend", default="local", choices=["serial", "local", "ray"])
    parser.add_argument("--num-workers", type=int, default=None)
    parser.add_argument("--out", default=None, help="output folder (default: <run>/evaluation)")
    parser.add_argument("--no-video", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        s = evaluate_run(
            args.run_dir,
            args.genome,
            args.episodes,
            args.seeds,
            args.seed,
            args.backend,
            args.num_workers,
            args.out,
            not args.no_video,
        )
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    source = s["genome_source"]
    print(
        f"{s['augmentation']} / {s['genome']} genome ({source['source']} of generation "
        f"{source['generation']}: {source['note']}) over {s['episodes']} {s['seed_set']} episodes"
    )
    std = "n/a" if s["raw_return_std"] is None else f"{s['raw_return_std']:.1f}"
    astd = "n/a" if s["return_std"] is None else f"{s['return_std']:.1f}"
    print(f"  raw return       {s['raw_return_mean']:8.1f} +/- {std} (sample std)")
    print(f"  augmented return {s['return_mean']:8.1f} +/- {astd}")
    if s["solved"] is None:
        print("  solved: the robot has no solved score")
    else:
        print(f"  solved (raw mean >= {s['solved_return']:.0f}): {'yes' if s['solved'] else 'no'}")
    print(
        f"  body picture: {s['body_picture']}"
        + (f"\n  video: {s['video']}" if "video" in s else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
