"""Report on training runs: the seed paper's Figures 4-6 and a summary table.

Usage::

    python -m morph_rl.report outputs/multirun/2025-01-01/12-00-00 [more run or sweep dirs]
        [--out REPORT_DIR] [--solved SCORE] [--milestones RETURN ...]

Writes ``fig4_bodies.png``, ``fig5_training_curves.png``, ``fig6_evolution_speed.png``,
``summary.md`` and ``summary.json``, and the learning-speed table (``learning_speed.md`` and
``.json``: env steps to a walking and a solved walker per configuration, final test scores) and
the seed paper's findings F1-F4 with the statistics rule (``findings.md`` and ``.json``) into ``REPORT_DIR`` (default: ``<first dir>/report``).
Damaged runs are skipped and listed with the reason; runs still in progress are drawn and flagged.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from morph_rl.analysis import (
    Run,
    SkippedRun,
    load_runs,
    plot_bodies,
    plot_evolution_speed,
    plot_training_curves,
    summarize,
    summary_markdown,
    write_summary,
)
from morph_rl.analysis.findings import write_findings
from morph_rl.analysis.learning_speed import write_learning_speed
from morph_rl.analysis.measures import solved_threshold
from morph_rl.cli import ArgumentParser
from morph_rl.paths import check_output_dir

log = logging.getLogger(__name__)

FIGURES = {
    "fig4": "fig4_bodies.png",
    "fig5": "fig5_training_curves.png",
    "fig6": "fig6_evolution_speed.png",
}


class NoRunsError(ValueError):
    """Nothing usable was found under the given directories (bad input: exit code 2)."""


@dataclass
class Report:
    """What :func:`write_report` wrote and the data it used."""

    out_dir: Path
    files: dict[str, Path]
    summary: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    skipped: list[SkippedRun] = field(default_factory=list)

    @property
    def markdown(self) -> str:
        return summary_markdown(self.summary)


def write_report(
    paths: Sequence[str | Path],
    out_dir: str | Path | None = None,
    *,
    solved: float | None = None,
    milestones: Sequence[float] | None = None,
) -> Report:
    """Load every run under ``paths`` and write the figures and the summary into ``out_dir``.

    ``solved``: the raw return that counts as solved; ``None``: the robot's solved score (the
    first run's robot), none for a robot without one. ``milestones``: the eval raw returns the
    learning-speed table reports (``None``: the robot's, the walker's 0 and 200).

    Raises:
        FileNotFoundError: a path does not exist.
        ValueError: ``out_dir`` cannot be written or is in the source tree, or ``solved`` is
            not a finite number.
        NoRunsError: no run directory was found, or every one was skipped.
    """
    if not paths:
        raise NoRunsError("no directories given")
    if solved is not None and not math.isfinite(solved):
        raise ValueError(
            f"solved={solved} must be a finite number (left out: the robot's solved score)"
        )
    bad = [m for m in milestones or () if not math.isfinite(m)]
    if bad:
        raise ValueError(f"milestones={bad[0]} must be a finite number (a raw eval return)")
    for path in paths:
        if not Path(path).is_dir():
            raise FileNotFoundError(f"no such directory: {path}")
    out = Path(out_dir) if out_dir is not None else Path(paths[0]) / "report"
    check_output_dir("out_dir", out, published=True)
    runs, skipped = load_runs(paths)
    if not runs:
        where = ", ".join(str(p) for p in paths)
        if skipped:
            reasons = "; ".join(f"{s.path}: {s.reason}" for s in skipped)
            raise NoRunsError(f"no usable runs under {where}; all were skipped ({reasons})")
        raise NoRunsError(
            f"no run directories (with metrics.jsonl or config.yaml) found under {where}"
        )
    solved = solved_threshold(runs[0], solved)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "fig4": out / FIGURES["fig4"],
        "fig5": out / FIGURES["fig5"],
        "fig6": out / FIGURES["fig6"],
    }
    plot_bodies(runs, files["fig4"])
    plot_training_curves(runs, files["fig5"], solved=solved)
    plot_evolution_speed(runs, files["fig6"])
    summary = summarize(runs, skipped, threshold=solved)
    files["summary_md"], files["summary_json"] = write_summary(summary, out)
    files["learning_speed_md"], files["learning_speed_json"] = write_learning_speed(
        runs, out, milestones
    )
    files["findings_md"], files["findings_json"] = write_findings(runs, out)
    return Report(out, files, summary, runs, skipped)


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="python -m morph_rl.report",
        description="Figures 4-6 of the seed paper and a summary table from run/sweep directories.",
    )
    parser.add_argument(
        "dirs", nargs="+", type=Path, help="run directories and/or sweep (multirun) directories"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="report directory (default: <first dir>/report)"
    )
    parser.add_argument(
        "--solved",
        type=float,
        default=None,
        help="raw evaluation return that counts as solved (default: the robot's solved score)",
    )
    parser.add_argument(
        "--milestones",
        type=float,
        nargs="+",
        default=None,
        help="eval raw returns for the learning-speed table (default: the robot's, e.g. 0 200)",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="print only where it wrote")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The command; returns 0, or 2 with one line on stderr for bad input (an option, a missing
    directory, one without usable runs, an unreadable file, an output directory it may not
    write)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        args = build_parser().parse_args(argv)
        report = write_report(args.dirs, args.out, solved=args.solved, milestones=args.milestones)
    except (FileNotFoundError, ValueError) as err:  # NoRunsError too
        message = " ".join(str(err).split())
        for name, option in (
            ("out_dir=", "--out="),
            ("solved=", "--solved="),
            ("milestones=", "--milestones="),
        ):
            if message.startswith(name):
                message = option + message[len(name) :]
        print(f"error: {message}", file=sys.stderr)
        return 2
    print(f"wrote report to {report.out_dir}")
    for path in report.files.values():
        print(f"  {path}")
    if not args.quiet:
        print()
        print(report.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
