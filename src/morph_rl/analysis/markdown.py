"""The summary as markdown: ``summary.md``'s sections from :func:`morph_rl.analysis.summary.summarize`'s
plain data, and the number formats the other tables share (:func:`format_steps`,
:func:`format_mean_std`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from morph_rl.analysis.measures import threshold_text
from morph_rl.robots import DEFAULT_ROBOT, Robot, get_robot


def format_steps(steps: float) -> str:
    """``12345678 -> '12.3M'``."""
    if not math.isfinite(steps):
        return "—"
    for unit, size in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(steps) >= size:
            return f"{steps / size:.3g}{unit}"
    return f"{steps:.0f}"


def format_mean_std(stats: Mapping[str, Any], fmt: str = ".1f", unit: str = "") -> str:
    """``'312.4 ± 5.1'`` (no ``±`` for a single run, ``—`` for none). ``fmt="n"`` writes at
    most one decimal and drops a trailing ``.0`` (generation counts)."""
    if stats["n"] == 0:
        return "—"

    def number(x: float) -> str:
        return f"{x:.1f}".removesuffix(".0") if fmt == "n" else f"{x:{fmt}}"

    text = number(stats["mean"])
    if stats["n"] > 1:
        text += f" ± {number(stats['std'])}"
    return text + unit


def _confirmed_lines(summary: Mapping[str, Any]) -> list[str]:
    """The table of runs that ``stop_when_solved`` stopped, when there are any."""
    groups = summary["groups"]
    if not any(g["confirmed_solved"]["n_reached"] for g in groups.values()):
        return []
    rows = []
    for label, g in groups.items():
        c = g["confirmed_solved"]
        rows.append(
            [
                label,
                f"{c['n_reached']}/{c['n_runs']}",
                _format_solved(c, "generations"),
                _format_solved(c, "env_steps"),
                _format_solved(c, "wall_minutes"),
                "—"
                if not c["n_reached"]
                else f"{format_mean_std(c['raw_return_mean'])} "
                f"({', '.join(map(str, c['episodes']))} episodes)",
            ]
        )
    header = [
        "augmentation",
        "stopped as solved",
        "generation",
        "env steps",
        "training time",
        "check raw return",
    ]
    note = (
        "`stop_when_solved`: the first evaluation whose top genome scored >= "
        f"{threshold_text(summary['solved_threshold'])} on the eval seeds and again over the "
        "check's episodes (the check seeds of `morph_rl.seeds`, never a test seed; runs from "
        "before the seed sets checked on the seeds `morph_rl.evaluate` had then)."
    )
    return ["## Stopped as solved", "", *_table(header, rows), "", note, ""]


def _format_solved(solved: Mapping[str, Any], key: str) -> str:
    k, n = solved["n_reached"], solved["n_runs"]
    if k == 0:
        return "not reached"
    stats = solved[key]
    if key == "generations":
        value = format_mean_std(stats, "n")
    elif key == "wall_minutes":
        value = format_mean_std(stats, ".0f", " min")
    else:
        value = format_steps(stats["mean"]) + (f" ± {format_steps(stats['std'])}" if k > 1 else "")
    return f"{value} ({k}/{n})"


def _format_reached(stats: Mapping[str, Any]) -> str:
    k, n = stats["n"], len(stats["values"])
    if k == 0:
        return f"not reached (0/{n})"
    spread = f" ± {format_steps(stats['std'])}" if k > 1 else ""
    return f"{format_steps(stats['mean'])}{spread} ({k}/{n})"


def _learning_speed_lines(summary: Mapping[str, Any]) -> list[str]:
    groups, marks = summary["groups"], summary["milestones"]
    lines = ["## Learning speed", ""]
    header = ["augmentation"]
    header += [
        f"eval raw at {format_steps(m)} steps ({100 * f:g} %)"
        for f, m in zip(marks["fractions"], marks["env_steps"], strict=True)
    ]
    thresholds = list(next(iter(groups.values()))["env_steps_to"]) if groups else []
    header += [f"env steps to eval raw > {t}" for t in thresholds]
    rows = [
        [label]
        + [format_mean_std(stats) for stats in g["eval_raw_at"]]
        + [
            _format_reached(g["env_steps_to"][t]) if t in g["env_steps_to"] else "—"
            for t in thresholds
        ]
        for label, g in groups.items()
    ]
    lines += _table(header, rows)
    lines += [
        "",
        "Eval raw: the distribution mean genome's raw return on the fixed evaluation seeds, at "
        "the last evaluation at or before that many env steps (percentages of the shortest "
        "run). Env steps to a return: mean over the runs that got there (k/n).",
        "",
    ]
    return lines


def _long_eval_lines(summary: Mapping[str, Any]) -> list[str]:
    lines = ["## Long evaluation (`python -m morph_rl.evaluate`)", ""]
    rows = []
    for label, g in summary["groups"].items():
        ev = g["long_eval"]
        if not ev["n_runs"]:
            continue
        rows.append(
            [
                label,
                ", ".join(ev["genomes"]),
                ", ".join(str(e) for e in ev["episodes"]),
                f"{ev['n_runs']}/{g['n_runs']}",
                format_mean_std(ev["raw"]),
                "; ".join(ev["per_run"]),
                format_mean_std(ev["fall_fraction"], ".2f"),
                f"{ev['solved']}/{ev['n_runs']}",
            ]
        )
    if not rows:
        return lines + [
            "None: `python -m morph_rl.evaluate <run dir> --episodes 100` adds one.",
            "",
        ]
    lines += _table(
        [
            "augmentation",
            "genome",
            "episodes",
            "runs",
            "raw return (± over runs)",
            "per run (± over episodes)",
            "falls",
            f"solved (mean >= {threshold_text(summary['solved_threshold'])})",
        ],
        rows,
    )
    return lines + [""]


def _display_paths(summary: Mapping[str, Any]) -> dict[str, str]:
    paths = [r["path"] for r in summary["runs"]] + [s["path"] for s in summary["skipped"]]
    if not paths:
        return {}
    root = os.path.commonpath(paths) if len(paths) > 1 else os.path.dirname(paths[0])
    return {p: os.path.relpath(p, root) if p != root else os.path.basename(p) for p in paths}


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return lines


def _size_label(robot: Robot, name: str) -> str:
    unit = robot.units.get(name, "")
    return f"{name} ({unit})" if unit else name


def _body_rows(robot: Robot, groups: Mapping[str, Any], labels: Sequence[str]) -> list[list[str]]:
    """The final-body table of one robot's groups: its sizes, statistics and the factor."""
    rows = []
    sizes = [n for n in robot.quantities if any(n in groups[lb]["body"] for lb in labels)]
    for name in sizes:
        row = [_size_label(robot, name), f"{robot.quantities[name]:g}"]
        for label in labels:
            stats = groups[label]["body"].get(name)
            if stats is None or stats["n"] == 0:
                row.append("—")
            else:
                row.append(f"{format_mean_std(stats, '.2f')} ({stats['pct_of_original']:.0f} %)")
        rows.append(row)
    stock = robot.stock_stats
    for stat in robot.stat_labels:
        rows.append(
            [stat.label, f"{stock[stat.key]:g}"]
            + [format_mean_std(groups[lb]["body"][stat.key], stat.fmt) for lb in labels]
        )
    rows.append(
        ["augmentation factor", "—"]
        + [format_mean_std(groups[lb]["body"]["factor"], ".3f") for lb in labels]
    )
    return rows


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The report's tables as markdown."""
    names = _display_paths(summary)
    lines = _header_lines(summary)
    lines += _returns_lines(summary)
    lines += [""]
    lines += _confirmed_lines(summary)
    lines += _learning_speed_lines(summary)
    lines += _long_eval_lines(summary)
    lines += _body_lines(summary)
    lines += _speed_lines(summary)
    lines += _runs_lines(summary, names)
    lines += _status_lines(summary, names)
    return "\n".join(lines) + "\n"


def _header_lines(summary: Mapping[str, Any]) -> list[str]:
    groups = summary["groups"]
    threshold = summary["solved_threshold"]
    lines = ["# morph_rl report", ""]
    n_runs = len(summary["runs"])
    lines += [
        f"{n_runs} run(s) in {len(groups)} group(s); {len(summary['skipped'])} skipped, "
        f"{len(summary['in_progress'])} in progress. ± is the {summary['std']}. "
        f"Final values are each run's last logged row (evaluation returns: its last evaluation "
        f"row). Solved: the first evaluation of the distribution mean genome with raw return "
        f"> {threshold_text(threshold)}; the group value is the mean over the runs that got "
        "there (k/n).",
        "",
    ]
    lines += [f"*Note: {note}.*" for note in summary["notes"]]
    if summary["notes"]:
        lines.append("")

    return lines


def _returns_lines(summary: Mapping[str, Any]) -> list[str]:
    groups = summary["groups"]
    threshold = summary["solved_threshold"]
    lines: list[str] = []
    lines += ["## Returns", ""]
    rows = []
    for label, g in groups.items():
        gens = g["generations_done"]
        gen_text = (
            str(gens["min"]) if gens["min"] == gens["max"] else f"{gens['min']}–{gens['max']}"
        )
        seeds = ", ".join("?" if s is None else str(s) for s in g["seeds"])
        rows.append(
            [
                label,
                f"{g['n_runs']} ({seeds})"
                + (f", {g['in_progress']} in progress" if g["in_progress"] else ""),
                gen_text,
                format_steps(g["env_steps"]["mean"]),
                format_mean_std(g["final_eval_raw"]),
                format_mean_std(g["final_eval_augmented"]),
                format_mean_std(g["final_eval_best_raw"]),
                _format_solved(g["solved"], "generations"),
                _format_solved(g["solved"], "env_steps"),
                _format_solved(g["solved"], "wall_minutes"),
            ]
        )
    lines += _table(
        [
            "augmentation",
            "runs (seeds)",
            "generations",
            "env steps (mean)",
            "final eval raw",
            "final eval augmented",
            "final eval raw, best-ever genome",
            f"generations to {threshold_text(threshold)}",
            f"env steps to {threshold_text(threshold)}",
            f"training time to {threshold_text(threshold)}",
        ],
        rows,
    )

    return lines


def _body_lines(summary: Mapping[str, Any]) -> list[str]:
    groups = summary["groups"]
    lines: list[str] = []
    lines += ["## Final bodies (distribution mean, last row)", ""]
    by_robot: dict[str, list[str]] = {}
    for label, g in groups.items():
        by_robot.setdefault(g.get("robot", DEFAULT_ROBOT), []).append(label)
    for name, labels in by_robot.items():
        robot = get_robot(name)
        if len(by_robot) > 1:
            lines += [f"### {robot.title}", ""]
        lines += _table(["quantity", "stock", *labels], _body_rows(robot, groups, labels))
        lines += [""]
    lines += ["Sizes: mean ± sample std over seeds (mean as % of the original size).", ""]

    return lines


def _speed_lines(summary: Mapping[str, Any]) -> list[str]:
    lines: list[str] = []
    lines += ["## Evolution speed", ""]
    rows = []
    for label, g in summary["groups"].items():
        first, last = g["evolution_speed"]["first_tenth"], g["evolution_speed"]["last_tenth"]
        ratio = (
            last["mean"] / first["mean"] if first["n"] and last["n"] and first["mean"] else math.nan
        )
        rows.append(
            [
                label,
                format_mean_std(first, ".3g"),
                format_mean_std(last, ".3g"),
                f"{ratio:.3g}" if math.isfinite(ratio) else "—",
            ]
        )
    lines += _table(
        ["augmentation", "first tenth of training", "last tenth of training", "last / first"], rows
    )
    lines += [
        "",
        "Mean of `body/evolution_speed` (L2 norm of the change of the normalized mean body per "
        "generation) over the first and the last tenth of each run's generations.",
        "",
    ]

    return lines


def _runs_lines(summary: Mapping[str, Any], names: Mapping[str, str]) -> list[str]:
    threshold = summary["solved_threshold"]
    lines: list[str] = []
    lines += ["## Runs", ""]
    rows = []
    for r in summary["runs"]:
        planned = r["generations_planned"]
        gens = f"{r['generations_done']}/{planned}" if planned else str(r["generations_done"])
        eval_text = (
            f"{r['final_eval_raw']:.1f} (gen {r['final_eval_generation']})"
            if r["final_eval_generation"] is not None
            else "—"
        )
        solved = r["solved_generation"]
        rows.append(
            [
                names.get(r["path"], r["path"]),
                r["augmentation"],
                "?" if r["seed"] is None else str(r["seed"]),
                r["status"],
                gens,
                format_steps(r["env_steps"]),
                eval_text,
                f"{solved:.0f}" if math.isfinite(solved) else "not reached",
                "; ".join(n for n in r["notes"] if not n.startswith("no summary.json")) or "",
            ]
        )
    lines += _table(
        [
            "run",
            "augmentation",
            "seed",
            "status",
            "generations",
            "env steps",
            "final eval raw",
            f"gen to {threshold_text(threshold)}",
            "notes",
        ],
        rows,
    )

    return lines


def _status_lines(summary: Mapping[str, Any], names: Mapping[str, str]) -> list[str]:
    lines: list[str] = []
    lines += ["", "## In progress", ""]
    if summary["in_progress"]:
        for r in summary["in_progress"]:
            planned = r["generations_planned"]
            done = f"{r['generations_done']}/{planned}" if planned else str(r["generations_done"])
            lines.append(f"- `{names.get(r['path'], r['path'])}`: {r['status']}, generation {done}")
    else:
        lines.append("None.")
    if summary["failed"]:
        lines += ["", "## Failed (drawn up to where they stopped)", ""]
        lines += [f"- `{names.get(p, p)}`" for p in summary["failed"]]
    lines += ["", "## Skipped", ""]
    if summary["skipped"]:
        lines += [
            f"- `{names.get(s['path'], s['path'])}`: {s['reason']}" for s in summary["skipped"]
        ]
    else:
        lines.append("None.")
    return lines
