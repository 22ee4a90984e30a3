"""The learning-speed table: per training recipe, env steps and minutes to a walking and a
solved walker, and the final score on test episodes.

A *configuration* is what a run was trained with apart from its seed: the preset
(``preset_name``), the morphology and the augmentation, plus any other recipe key in which the
runs differ (:data:`RECIPE_KEYS`). Per configuration the table gives, over its seeds:

* env steps (and training minutes) to the first evaluation whose distribution-mean genome scores
  a raw return above 0 and above 200 on the eval seeds, and to the confirmed solve that stopped
  the run (``stop_when_solved``): median and min-max over the runs that got there, and how many
  did (k/n);
* the final test score: the raw return of the genome ``morph_rl.evaluate`` scored (it names it)
  over the test episodes, mean and sample std (ddof = 1) over the seeds, and every seed's value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morph_rl.analysis.markdown import format_steps
from morph_rl.analysis.measures import confirmed_solved, first_above
from morph_rl.analysis.runs import Run
from morph_rl.run_files import relative_paths, to_jsonable

#: The walker's eval raw returns whose first crossing the table reports (a robot's:
#: :attr:`morph_rl.robots.Robot.milestones`).
MILESTONES = (0.0, 200.0)
#: Config keys that tell configurations apart (shown only where the runs differ in them).
RECIPE_KEYS = (
    "robot.name",
    "preset_name",
    "morphology.name",
    "augmentation.name",
    "es.name",
    "es.population_size",
    "es.policy.learning_rate",
    "es.policy.learning_rate_decay",
    "es.policy.sigma_init",
    "es.weight_decay",
    "es.options",
    "es.body.learning_rate",
    "es.body.sigma_init",
    "policy.hidden",
    "policy.obs_norm",
    "evaluator.episodes_per_member",
    "shaping.fall_penalty",
    "shaping.action_cost",
    "shaping.max_episode_steps",
    "shaping.reward_shift",
    "refine.after_eval",
    "refine.learning_rate_scale",
    "refine.sigma_scale",
    "refine.body_learning_rate_scale",
    "refine.body_sigma_scale",
    "refine.episodes_per_member",
    "refine.shaping",
)


@dataclass
class Reached:
    """How a configuration's runs reached one milestone."""

    env_steps: list[float]  # per run, NaN where not reached
    minutes: list[float]

    @property
    def k(self) -> int:
        return int(np.isfinite(self.env_steps).sum())

    @property
    def n(self) -> int:
        return len(self.env_steps)

    def summary(self) -> dict[str, Any]:
        steps = np.array(self.env_steps, dtype=float)
        minutes = np.array(self.minutes, dtype=float)
        ok = np.isfinite(steps)
        out: dict[str, Any] = {"k": self.k, "n": self.n, "env_steps": list(steps)}
        out["minutes"] = list(minutes)
        if ok.any():
            out["env_steps_median"] = float(np.median(steps[ok]))
            out["env_steps_min"], out["env_steps_max"] = (
                float(steps[ok].min()),
                float(steps[ok].max()),
            )
            fm = minutes[ok & np.isfinite(minutes)]
            if fm.size:
                out["minutes_median"] = float(np.median(fm))
                out["minutes_min"], out["minutes_max"] = float(fm.min()), float(fm.max())
        return out


#: What a run's config means by a key it predates (the key's behaviour before it existed).
ABSENT_MEANS = {
    "preset_name": "default",
    "policy.obs_norm": False,
    "shaping.action_cost": 0.0,
    "shaping.reward_shift": 0.0,
    "refine.learning_rate_scale": 1.0,
    "refine.sigma_scale": 1.0,
    "refine.shaping": {},
}


def recipe(run: Run, keys: Sequence[str] = RECIPE_KEYS) -> dict[str, Any]:
    """The run's values of ``keys``; a key its config predates takes :data:`ABSENT_MEANS`
    (``robot.name``: the walker)."""
    values = {key: run.cfg(key) for key in keys}
    for key, meaning in ABSENT_MEANS.items():
        if key in values and values[key] is None:
            values[key] = meaning
    if "robot.name" in values and values["robot.name"] is None:
        values["robot.name"] = run.robot_name  # runs from before there were robots
    return values


def _label(values: Mapping[str, Any], varying: Sequence[str]) -> str:
    parts = []
    for key in varying:
        value = values[key]
        short = key.removesuffix(".name").removesuffix("_name")
        parts.append(f"{short}={json.dumps(value) if isinstance(value, list) else value}")
    return ", ".join(parts) or "all runs"


def test_score(run: Run) -> dict[str, Any] | None:
    """The run's final test evaluation (``evaluation.json`` over test seeds), or ``None``."""
    ev = run.evaluation
    if not ev or ev.get("seed_set") != "test":
        return None
    source = ev.get("genome_source") or {}
    return {
        "raw_return_mean": float(ev["raw_return_mean"]),
        "episodes": int(ev["episodes"]),
        "genome": ev.get("genome"),
        "source": source.get("source"),
        "generation": source.get("generation"),
        "fall_fraction": float(ev.get("fall_fraction", math.nan)),
    }


def learning_speed(
    runs: Sequence[Run], milestones: Sequence[float] | None = None
) -> list[dict[str, Any]]:
    """One row per configuration (runs sorted by seed), as plain data; ``milestones``: the eval
    raw returns reported (default: the first run's robot's, the walker's 0 and 200)."""
    if milestones is None:
        milestones = runs[0].robot.milestones if runs else MILESTONES
    recipes = [recipe(run) for run in runs]
    varying = [k for k in RECIPE_KEYS if len({json.dumps(r[k]) for r in recipes}) > 1]
    groups: dict[str, list[Run]] = {}
    for run, values in zip(runs, recipes, strict=True):
        groups.setdefault(_label(values, varying), []).append(run)
    rows = []
    for label, members in groups.items():
        members.sort(key=lambda r: (r.seed is None, r.seed or 0))
        reached = {}
        for level in milestones:
            points = [first_above(run, level) for run in members]
            reached[f"eval>{level:g}"] = Reached(
                [p[1] for p in points], [p[2] / 60 for p in points]
            ).summary()
        solved = [confirmed_solved(run) for run in members]
        reached["solved"] = Reached(
            [s["env_steps"] for s in solved], [s["wall_seconds"] / 60 for s in solved]
        ).summary()
        tests = [test_score(run) for run in members]
        scores = np.array([t["raw_return_mean"] if t else math.nan for t in tests])
        ok = np.isfinite(scores)
        rows.append(
            {
                "configuration": label,
                "seeds": [run.seed for run in members],
                "runs": [str(run.path) for run in members],
                "env_steps_done": [run.env_steps for run in members],
                "reached": reached,
                "check": [
                    None if math.isnan(c["raw_return_mean"]) else c["raw_return_mean"]
                    for c in solved
                ],
                "test": tests,
                "test_mean": float(scores[ok].mean()) if ok.any() else None,
                "test_std": float(scores[ok].std(ddof=1)) if ok.sum() > 1 else None,
            }
        )
    return rows


def _format_reached(stats: Mapping[str, Any]) -> str:
    if not stats["k"]:
        return f"not reached (0/{stats['n']})"
    median = format_steps(stats["env_steps_median"])
    span = f"{format_steps(stats['env_steps_min'])}-{format_steps(stats['env_steps_max'])}"
    text = f"{median} ({span}; {stats['k']}/{stats['n']})"
    if "minutes_median" in stats:
        text += f", {stats['minutes_median']:.0f} min ({stats['minutes_min']:.0f}-{stats['minutes_max']:.0f})"
    return text


def _falls(test: Mapping[str, Any]) -> str:
    falls = test.get("fall_fraction", math.nan)
    return "" if math.isnan(falls) else f" ({falls:.0%} falls)"


def _format_check(row: Mapping[str, Any]) -> str:
    checks = row.get("check") or []
    if not any(c is not None for c in checks):
        return "-"
    return ", ".join(
        f"{seed}: {c:.1f}" if c is not None else f"{seed}: -"
        for seed, c in zip(row["seeds"], checks, strict=True)
    )


def _format_test(row: Mapping[str, Any]) -> str:
    tests = [t for t in row["test"] if t]
    if not tests:
        return "not evaluated"
    per_seed = ", ".join(
        f"{seed}: {t['raw_return_mean']:.1f}{_falls(t)}" if t else f"{seed}: -"
        for seed, t in zip(row["seeds"], row["test"], strict=True)
    )
    std = "" if row["test_std"] is None else f" ± {row['test_std']:.1f}"
    genomes = sorted({f"{t['genome']} ({t['source']})" for t in tests})
    episodes = sorted({t["episodes"] for t in tests})
    return (
        f"{row['test_mean']:.1f}{std} (n={len(tests)}; {per_seed}) on "
        f"{'/'.join(map(str, episodes))} test episodes, genome {', '.join(genomes)}"
    )


def learning_speed_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The table as markdown, with how to read it."""
    levels = [k for k in rows[0]["reached"] if k.startswith("eval>")] if rows else []
    header = ["configuration", "seeds"]
    header += [f"env steps to eval > {level.removeprefix('eval>')}" for level in levels]
    header += ["env steps to a confirmed solve", "solved check score (raw)"]
    header += ["env steps trained", "final test score (raw)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for row in rows:
        cells = [row["configuration"], ", ".join(str(s) for s in row["seeds"])]
        cells += [
            _format_reached(row["reached"][level]) if level in row["reached"] else "—"
            for level in levels
        ]
        trained = ", ".join(format_steps(steps) for steps in row["env_steps_done"])
        cells += [_format_reached(row["reached"]["solved"]), _format_check(row)]
        cells += [trained, _format_test(row)]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        "Env steps: training env steps when the distribution-mean genome first scored a raw "
        "return above the level on the eval seeds, and when the solved check that stopped the "
        "run passed; median (min-max; k of n runs that got there), then the training minutes "
        "at that point (the run's own `time/wall`, on the back-end it ran on). Env steps "
        "trained: each run's last logged generation, in seed order (the budget a 'not "
        "reached' stands for). Solved check score: the raw return over the check's episodes "
        "that stopped each run as solved, in seed order. Final test "
        "score: raw return over test episodes (seeds no training, selection or stopping "
        "decision saw) of the genome named, mean ± sample std over seeds (ddof = 1), then each "
        "seed's value and its episodes' fall fraction.",
    ]
    return "\n".join(lines) + "\n"


def write_learning_speed(
    runs: Sequence[Run], out_dir: str | Path, milestones: Sequence[float] | None = None
) -> tuple[Path, Path]:
    """Write ``learning_speed.md`` and ``learning_speed.json`` (the runs' paths relative to
    ``out_dir``) into ``out_dir``; ``milestones`` as in :func:`learning_speed`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = learning_speed(runs, milestones)
    md, js = out / "learning_speed.md", out / "learning_speed.json"
    md.write_text("# Learning speed\n\n" + learning_speed_markdown(rows))
    js.write_text(json.dumps(relative_paths(to_jsonable(rows), out), indent=2) + "\n")
    return md, js
