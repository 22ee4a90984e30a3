"""Run a study: every run of an experiment's sweep, side by side, then long evaluations and the report.

Usage::

    python -m morph_rl.study study_b [--out DIR] [--jobs N] [--episodes 100] [overrides ...]

The study's runs are the grid of the experiment's ``hydra.sweeper.params`` (``conf/experiment/
<name>.yaml``); an override ``key=a,b`` on this command line replaces or adds an axis, any other
override applies to every run. Each run is an ordinary training run (``python -m
morph_rl.train``, the installed entry point) in
``<out>/<key-value_...>`` (default ``out``: ``outputs/studies/<experiment>``), ``--jobs`` at a
time (default: all local cores), each on one core (``evaluator=serial``) because independent
runs scale better than one run's workers.

Re-running the same command continues the study: a run with a checkpoint is resumed (one that
has already spent its budget does nothing), so a study killed at any point loses no finished
generation. A budget override (``max_env_steps=...``, ``time_limit_minutes=...``) extends every
run. Then each finished run's best genome is scored over ``--episodes`` episodes of the test
seeds (``--seeds selection`` for a screening study) with
``python -m morph_rl.evaluate`` (skipped when its evaluation is newer than the run's checkpoint),
and ``python -m morph_rl.report`` writes ``<out>/report``. A failed run is reported and the
others go on; the exit code is then 1.

``--publish DIR`` then copies what a results folder under version control should hold into
``DIR``: per run its ``metrics.csv``, ``config.yaml``, ``summary.json``, last checkpoint
(``checkpoints/last.pt``, a few hundred KB: its genomes and the state to resume from) and long
evaluation (numbers and body picture), the report, and in ``videos/`` one episode video per
group (of the run whose ``best_eval`` genome scored best on the test seeds); no wandb files and
no other videos. A ``README.md``
there records the command, the commit and the date. With ``--publish``, a run that has no local
checkpoint but a published one starts from it, so the same command continues a published study
on another machine. While the runs train, the study also publishes them as they stand whenever
one ends and every ``--publish-every`` minutes (default 10), so that committing ``DIR`` at any
moment keeps the runs' progress.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from hydra import compose, initialize_config_dir

from morph_rl.checkpoint import checkpoint_path
from morph_rl.cli import ArgumentParser
from morph_rl.composition import build_run
from morph_rl.config import register_configs
from morph_rl.evaluation.backends import local_cores
from morph_rl.interrupts import deferred_signals, interrupted_by, signals_as_interrupts
from morph_rl.paths import CONFIG_DIR, OUTPUTS_DIR, REPO_ROOT, check_output_dir
from morph_rl.run_files import (
    CONFIG,
    EVALUATION,
    EVALUATION_DIR,
    METRICS_CSV,
    METRICS_JSONL,
    PUBLISHED,
    SUMMARY,
    holds_run,
    jsonl_from_csv,
    parse_jsonl,
    published_name,
    write_json,
)
from morph_rl.train import describe_config_error

log = logging.getLogger(__name__)

#: The training command every run of a study is.
TRAIN = [sys.executable, "-m", "morph_rl.train"]
#: The long evaluation and the report run as processes of their own too, on the code on disk: a
#: study process started before a config key was added could not read the configs of the runs
#: it started after.
EVALUATE = [sys.executable, "-m", "morph_rl.evaluate"]
REPORT = [sys.executable, "-m", "morph_rl.report"]


@dataclass(frozen=True)
class StudyRun:
    """One run of a study: its grid point and its directory."""

    grid: tuple[tuple[str, str], ...]
    run_dir: Path

    @property
    def name(self) -> str:
        return self.run_dir.name

    @property
    def overrides(self) -> list[str]:
        return [f"{key}={value}" for key, value in self.grid]


def split_sweep(value: str) -> list[str]:
    """``"free,small"`` -> ``["free", "small"]``; commas inside brackets are not separators."""
    parts, depth, current = [], 0, ""
    for char in value:
        depth += char in "[({"
        depth -= char in "])}"
        if char == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += char
    return [*parts, current]


def study_grid(experiment: str, overrides: Sequence[str]) -> tuple[list[dict[str, str]], list[str]]:
    """The grid points of ``experiment`` with ``overrides`` applied, and the plain overrides.

    Raises:
        ValueError: the experiment does not compose, has no sweep, or a run's config is invalid.
    """
    grid: dict[str, list[str]] = {}
    plain: list[str] = []
    register_configs()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose("config", [f"experiment={experiment}"], return_hydra_config=True)
    except Exception as err:
        reason = describe_config_error(err, [f"experiment={experiment}"])
        raise ValueError(f"experiment={experiment!r} does not compose: {reason}") from err
    for key, value in (cfg.hydra.sweeper.params or {}).items():
        grid[str(key)] = split_sweep(str(value))
    for override in overrides:
        if "=" not in override:
            raise ValueError(f"override {override!r} is not key=value")
        key, value = override.split("=", 1)
        values = split_sweep(value)
        if key in grid or len(values) > 1:
            grid[key] = values
        else:
            plain.append(override)
    if not grid:
        raise ValueError(f"experiment={experiment!r} has no hydra.sweeper.params: nothing to run")
    # the seed axis outermost: every group's first run starts before any group's second, so a
    # study cut short has runs of every group; the names keep the sweep's key order
    order = sorted(grid, key=lambda key: key != "seed")
    points = [
        {key: dict(zip(order, combo, strict=True))[key] for key in grid}
        for combo in itertools.product(*(grid[key] for key in order))
    ]
    # every run's config is checked before any run starts
    static: list[bool] = []
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        for point in points:
            run_overrides = [f"experiment={experiment}", *_overrides(point), *plain]
            try:
                layout = build_run(compose("config", run_overrides)).layout
            except Exception as err:
                reason = describe_config_error(err, run_overrides)
                raise ValueError(f"run {_overrides(point)} is invalid: {reason}") from err
            static.append(layout.body_size == 0 or layout.evolve == "policy")
    return _one_augmentation_per_static_body(points, static), plain


def _one_augmentation_per_static_body(
    points: list[dict[str, str]], static: Sequence[bool]
) -> list[dict[str, str]]:
    """A body that never changes (``morphology=fixed``) has one factor, so each augmentation
    would only scale all its rewards by one constant: such points run with the augmentation
    axis's first value only (``study_b``'s original body: ``augmentation=free``)."""
    if not points or "augmentation" not in points[0]:
        return points
    first = points[0]["augmentation"]  # the first point holds every axis's first value
    kept = [p for p, s in zip(points, static, strict=True) if not s or p["augmentation"] == first]
    if len(kept) < len(points):
        log.info(
            "%d grid points dropped: a body that never changes runs with augmentation=%s only",
            len(points) - len(kept),
            first,
        )
    return kept


def _overrides(point: dict[str, str]) -> list[str]:
    return [f"{key}={value}" for key, value in point.items()]


def check_arguments(args: argparse.Namespace) -> Path:
    """The command line's values and the directories the study writes (``--out``, checked
    like a run's, and ``--publish``, which may be below ``results/``), before any work;
    returns the study's directory.

    Raises:
        ValueError: one line naming the option and its value.
    """
    for option in ("jobs", "episodes"):
        if getattr(args, option) < 1:
            raise ValueError(f"--{option}={getattr(args, option)} must be >= 1")
    if not 0 <= args.publish_every < float("inf"):
        raise ValueError(f"--publish-every={args.publish_every} must be a number of minutes >= 0")
    if args.jobs > local_cores():
        log.warning(
            "--jobs=%d is more than the %d cores this process may use: the runs share them",
            args.jobs,
            local_cores(),
        )
    out = (args.out or OUTPUTS_DIR / "studies" / args.experiment).resolve()
    check_output_dir("--out", out, value=str(args.out) if args.out else None)
    if args.publish is not None:
        check_output_dir("--publish", args.publish, published=True)
    return out


def run_name(point: dict[str, str]) -> str:
    """``{"augmentation": "free", "seed": "0"}`` -> ``augmentation-free_seed-0`` (a directory
    name that Hydra's override grammar takes unquoted)."""
    parts = [f"{key.rsplit('.', 1)[-1]}-{value}" for key, value in point.items()]
    return re.sub(r"[^A-Za-z0-9._-]", "-", "_".join(parts))


def plan_runs(out: Path, points: Sequence[dict[str, str]]) -> list[StudyRun]:
    """A directory per grid point, named by :func:`run_name`."""
    runs = [StudyRun(tuple(point.items()), out / run_name(point)) for point in points]
    if len({run.run_dir for run in runs}) < len(runs):
        raise ValueError(f"grid points share a directory name: {[r.name for r in runs]}")
    return runs


def train_command(run: StudyRun, experiment: str, plain: Sequence[str]) -> list[str]:
    """The training command of ``run``: a fresh run, or ``resume=`` of the run its directory
    holds (one stopped before its first checkpoint too)."""
    command = [*TRAIN, f"experiment={experiment}", *run.overrides]
    command += ["evaluator=serial", "logger.progress_bar=false", *plain]
    command.append(f"hydra.run.dir={run.run_dir}")
    if holds_run(run.run_dir):
        command.append(f"resume={run.run_dir}")
    return command


def run_all(
    runs: Sequence[StudyRun],
    experiment: str,
    plain: Sequence[str],
    jobs: int,
    tick: Callable[[bool], None] | None = None,
) -> dict[str, int]:
    """Train every run, ``jobs`` at a time; returns each run's exit code.

    ``tick(ended)`` is called about once a second while runs train, ``ended`` telling whether
    a run has ended since the last call (the periodic publication hangs on it).

    SIGINT or SIGTERM (:class:`~morph_rl.interrupts.Interrupted`) stops the runs in flight the
    way a signal stops any run (each saves its last checkpoint and says ``interrupted``), then
    is raised again.
    """
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", WANDB_SILENT="true")
    env.setdefault("WANDB_MODE", "offline")
    queue, running, codes = list(runs), {}, {}
    try:
        while queue or running:
            while queue and len(running) < jobs:
                run = queue.pop(0)
                run.run_dir.parent.mkdir(parents=True, exist_ok=True)
                log_file = open(run.run_dir.parent / f"{run.name}.log", "a")  # noqa: SIM115
                command = train_command(run, experiment, plain)
                log.info("start %s%s", run.name, " (resumed)" if "resume=" in command[-1] else "")
                with deferred_signals():  # a run is started and known, or not started
                    running[run] = (
                        subprocess.Popen(command, stdout=log_file, stderr=log_file, env=env),
                        log_file,
                    )
            time.sleep(1.0)
            ended = False
            for run, (process, log_file) in list(running.items()):
                if process.poll() is not None:
                    ended = True
                    log_file.close()
                    codes[run.name] = process.returncode
                    del running[run]
                    if process.returncode:
                        log.error(
                            "%s failed (exit %d): see %s.log",
                            run.name,
                            process.returncode,
                            run.run_dir,
                        )
                    else:
                        log.info("done %s", run.name)
            if tick is not None:
                tick(ended)
    except KeyboardInterrupt:
        with deferred_signals():
            for process, _ in running.values():
                process.send_signal(signal.SIGTERM)
            for run, (process, log_file) in running.items():
                codes[run.name] = process.wait()
                log_file.close()
                log.warning(
                    "%s: stopped (exit %d); it resumes from its checkpoint",
                    run.name,
                    codes[run.name],
                )
        raise
    return codes


def needs_evaluation(run: StudyRun, seeds: str = "test") -> bool:
    """Finished, and its evaluation on the ``seeds`` set is missing, older than its last
    checkpoint, or on another seed set (or from before the seed sets existed)."""
    try:
        summary = json.loads((run.run_dir / SUMMARY).read_text())
    except (OSError, ValueError):
        return False
    if summary.get("status") != "finished":
        return False
    evaluation = run.run_dir / EVALUATION
    checkpoint = checkpoint_path(run.run_dir)
    if not evaluation.exists() or evaluation.stat().st_mtime < checkpoint.stat().st_mtime:
        return True
    try:
        return json.loads(evaluation.read_text()).get("seed_set") != seeds
    except ValueError:
        return True


def evaluate_runs(runs: Sequence[StudyRun], episodes: int, seeds: str, workers: int) -> list[str]:
    """Score the best genome of each finished run not yet scored on ``seeds`` over ``episodes``
    episodes (``python -m morph_rl.evaluate``, ``workers`` processes); returns the names of
    the runs whose evaluation failed (the others go on)."""
    failed = []
    for run in runs:
        if not needs_evaluation(run, seeds):
            continue
        log.info("evaluating %s over %d %s episodes", run.name, episodes, seeds)
        command = [*EVALUATE, str(run.run_dir), "--genome", "best_eval", "-q"]
        command += ["--episodes", str(episodes), "--seeds", seeds, "--num-workers", str(workers)]
        if subprocess.run(command, check=False).returncode:
            failed.append(run.name)
    return failed


def publish_run(run_dir: Path, target: Path) -> Path:
    """Copy a run's :data:`~morph_rl.run_files.PUBLISHED` files (its last checkpoint among
    them) into ``target``; returns ``target``."""
    for name in PUBLISHED:
        source = run_dir / name
        if source.is_file():
            path = target / published_name(name)
            path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, path)
            if name == EVALUATION:
                # flattened beside the metrics: the run is the evaluation's own folder now
                evaluation = json.loads(source.read_text())
                evaluation["run_dir"] = "."
                write_json(path, evaluation)
    return target


def restore_from_published(run: StudyRun, dest: Path) -> bool:
    """Give a run with no local checkpoint the published one of ``dest/<run name>`` (its
    config, summary, checkpoint and metrics, the JSONL rows rebuilt from the CSV), so that the
    study resumes it here; returns whether it did."""
    published = dest / run.name
    if checkpoint_path(run.run_dir).exists() or not checkpoint_path(published).is_file():
        return False
    for name in (CONFIG, SUMMARY, METRICS_CSV):
        if not (published / name).is_file():
            return False
    target = checkpoint_path(run.run_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    for name in (CONFIG, SUMMARY, METRICS_CSV):
        shutil.copy2(published / name, run.run_dir / name)
    jsonl_from_csv(published / METRICS_CSV, run.run_dir / METRICS_JSONL)
    shutil.copy2(checkpoint_path(published), target)
    log.info("%s: continues from the published checkpoint in %s", run.name, published)
    return True


def progress_table(runs: Sequence[StudyRun]) -> str:
    """A markdown table of where each run stands: status, generations, env steps, the last and
    the best mean-genome evaluation (eval seeds), and the solve (env steps of the confirmed one)."""
    lines = [
        "| run | status | generations | env steps | last eval (generation) | best eval | solved at |",
        "|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        try:
            summary = json.loads((run.run_dir / SUMMARY).read_text())
            rows = [row for _, row in parse_jsonl((run.run_dir / METRICS_JSONL).read_text())[0]]
        except (OSError, ValueError):
            lines.append(f"| {run.name} | not started | | | | | |")
            continue
        evals = [
            (row["generation"], row["train/env_steps"], row["eval/mean/raw_return_mean"])
            for row in rows
            if row.get("eval/mean/raw_return_mean") is not None
        ]
        steps = rows[-1]["train/env_steps"] if rows else 0
        last = f"{evals[-1][2]:.1f} ({evals[-1][0]})" if evals else "-"
        best = f"{max(e[2] for e in evals):.1f}" if evals else "-"
        solved = f"{steps / 1e6:.2f}M" if summary.get("stop_reason") == "solved" else "-"
        generation = rows[-1]["generation"] if rows else 0
        lines.append(
            f"| {run.name} | {summary.get('status')} | {generation} | {steps / 1e6:.2f}M "
            f"| {last} | {best} | {solved} |"
        )
    return "\n".join(lines) + "\n"


def best_videos(runs: Sequence[StudyRun], seeds: str = "test") -> dict[str, Path]:
    """Per group (a grid point but its seed), the episode video of the run whose long
    evaluation on ``seeds`` scored best: ``{video name: its file}``."""
    best: dict[tuple, tuple[float, Path]] = {}
    for run in runs:
        video = run.run_dir / EVALUATION_DIR / "episode_best_eval.mp4"
        try:
            evaluation = json.loads((run.run_dir / EVALUATION).read_text())
            score = float(evaluation["raw_return_mean"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if evaluation.get("seed_set") != seeds or not video.is_file():
            continue
        group = tuple((key, value) for key, value in run.grid if key != "seed")
        if group not in best or score > best[group][0]:
            best[group] = (score, video)
    return {f"{run_name(dict(group)) or 'all'}.mp4": video for group, (_, video) in best.items()}


def publish(runs: Sequence[StudyRun], out: Path, dest: Path, command: str) -> Path:
    """Copy the runs' :data:`~morph_rl.run_files.PUBLISHED` files and ``<out>/report`` into ``dest``, with a
    ``README.md`` giving ``command``, the git commit, the date and :func:`progress_table`;
    returns ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    for run in runs:
        publish_run(run.run_dir, dest / run.name)
    if (out / "report").is_dir():
        shutil.copytree(out / "report", dest / "report", dirs_exist_ok=True)
    for name, video in best_videos(runs).items():  # a short video of each group's best body
        (dest / "videos").mkdir(exist_ok=True)
        shutil.copy2(video, dest / "videos" / name)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True
    ).stdout.strip()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    (dest / "README.md").write_text(
        f"# {out.name}\n\nPublished {stamp} at commit `{commit or 'unknown'}` by\n\n"
        f"```bash\n{command}\n```\n\nPer run: `metrics.csv` (every generation), `config.yaml`, "
        "`summary.json`, the last checkpoint (`checkpoints/last.pt`: its genomes, so "
        "`python -m morph_rl.evaluate <run>` re-scores it, and the state a study resumes "
        "from), the long evaluation of its best genome (`evaluation.json`, "
        "`body_best_eval.png`); `report/`: the figures and `summary.md` of "
        "`python -m morph_rl.report` over these runs; `videos/`: an episode of each group's "
        "best body (the run whose `best_eval` genome scored best on the test seeds).\n\n"
        f"## Where the runs stand\n\n{progress_table(runs)}"
    )
    return dest


class PeriodicPublisher:
    """Publishes a study's runs while they train: whenever a run ends and every ``minutes``
    (0: only then), so that a machine lost mid-session loses at most that much of the runs'
    progress once the published folder is committed."""

    def __init__(
        self, runs: Sequence[StudyRun], out: Path, dest: Path, command: str, minutes: float
    ):
        self.runs, self.out, self.dest, self.command = runs, out, dest, command
        self.seconds = minutes * 60.0
        self.last = time.monotonic()

    def __call__(self, ended: bool) -> None:
        due = self.seconds > 0 and time.monotonic() - self.last >= self.seconds
        if ended or due:
            publish(self.runs, self.out, self.dest, self.command)
            self.last = time.monotonic()
            log.info("published the runs as they stand to %s", self.dest)


def main(argv: Sequence[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m morph_rl.study", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiment", help="a conf/experiment/ name with a sweep (study_a, ...)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides; key=a,b is a grid axis")
    parser.add_argument("--out", type=Path, default=None, help="default: outputs/studies/<name>")
    parser.add_argument("--jobs", type=int, default=local_cores(), help="runs at a time")
    parser.add_argument("--episodes", type=int, default=100, help="long evaluation episodes")
    parser.add_argument(
        "--seeds",
        choices=("test", "selection"),
        default="test",
        help="the long evaluations' episode seeds: test (final scores), or selection (a "
        "screening study, whose scores choose a recipe, never sees the test seeds)",
    )
    parser.add_argument("--no-report", action="store_true", help="train only")
    parser.add_argument(
        "--no-train",
        action="store_true",
        help="train nothing: score, report and publish the runs as they are",
    )
    parser.add_argument(
        "--publish",
        type=Path,
        default=None,
        help="copy the results (last checkpoints included) here, and continue from them",
    )
    parser.add_argument(
        "--publish-every",
        type=float,
        default=10.0,
        metavar="MINUTES",
        help="with --publish: also publish the runs as they stand every MINUTES while they "
        "train and whenever one ends (0: only when the study stops)",
    )
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s] %(message)s")
    try:
        args = parser.parse_intermixed_args(argv)  # overrides before or after the options
        out = check_arguments(args)
        points, plain = study_grid(args.experiment, args.overrides)
        runs = plan_runs(out, points)
    except ValueError as err:
        print(f"error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    log.info("study %s: %d runs in %s, %d at a time", args.experiment, len(runs), out, args.jobs)
    if args.publish is not None:
        # the same command continues a published study on another machine
        for run in runs:
            restore_from_published(run, args.publish)
    command = "python -m morph_rl.study " + " ".join(
        [args.experiment, *args.overrides, f"--episodes {args.episodes}"]
        + ([f"--seeds {args.seeds}"] if args.seeds != "test" else [])
    )
    try:
        with signals_as_interrupts():
            tick = None
            if args.publish is not None:
                tick = PeriodicPublisher(runs, out, args.publish, command, args.publish_every)
            codes = {} if args.no_train else run_all(runs, args.experiment, plain, args.jobs, tick)
    except KeyboardInterrupt as err:
        # the runs in flight are saved: publish them, so that another machine resumes them
        if args.publish is not None:
            log.info("published to %s", publish(runs, out, args.publish, command))
        return interrupted_by(err).exit_code
    report_code, unscored = 0, []
    if not args.no_report:
        unscored = evaluate_runs(runs, args.episodes, args.seeds, args.jobs)
        report = [*REPORT, str(out), "--out", str(out / "report"), "-q"]
        report_code = subprocess.run(report, check=False).returncode
    if args.publish is not None:
        log.info("published to %s", publish(runs, out, args.publish, command))
    failed = [name for name, code in codes.items() if code]
    if failed:
        print(f"failed runs: {', '.join(failed)} (logs beside them)", file=sys.stderr)
    if unscored:
        print(f"failed evaluations: {', '.join(unscored)} (the error above)", file=sys.stderr)
    return int(bool(failed) or bool(unscored) or bool(report_code))


if __name__ == "__main__":
    sys.exit(main())
