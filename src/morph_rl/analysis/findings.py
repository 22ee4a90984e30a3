"""The seed paper's five findings, each answered with numbers per run and per group.

* **F1** each augmentation moves the body its way: ``symmetric`` lowers the asymmetry, ``small``
  the leg area and ``tall`` raises the shorter leg, against free evolution (final
  distribution-mean body of each run).
* **F2** all solve: how many runs of each group reach a confirmed solve, and at how many steps.
* **F3** constrained evolution learns more slowly than free: env steps to the mean genome's
  eval > 0, > 200 and to a confirmed solve, each constrained group against free (a run that
  never got there counts as slower than every run that did), and the area under the eval curve
  (:func:`eval_auc`: the mean genome's mean eval return over the first env steps of the longest
  run, a run held at its last evaluation once it has ended).
* **F4** evolution speed falls, and the reward improves fastest once the body has settled:
  the speed of the mean body per tenth of the run, in body space (``body/evolution_speed``:
  change of the sizes relative to the stock ones) and in gene space (``es/body/mu_change_norm``),
  the first tenth (the optimizer's warm-up: Adam's first steps are near sign-sized) shown but
  not used, the claim tested as *last tenth below second tenth*; and per run the lag between
  the generation the body settles (its distance to its final value stays below
  :data:`SETTLED_FRACTION` of the largest distance from then on) and the generation of the
  steepest rise of the eval return (largest rise over :data:`RISE_WINDOW` consecutive
  evaluations). The second half is reproduced when the steepest rise comes after the body has
  settled in every run.
* **F5** free co-design against the original body (Ha 2019: 359 against 347): the test score of
  each run's ``best_eval`` genome (its long evaluation on the test seeds), the free group of
  evolving bodies above the ``morphology=fixed`` one of the same setting.

Group differences follow the rule of :mod:`morph_rl.analysis.statistics`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from morph_rl.analysis.grouping import RunGroup, group_runs
from morph_rl.analysis.markdown import format_steps
from morph_rl.analysis.measures import confirmed_solved, first_above, long_evaluation
from morph_rl.analysis.runs import Run
from morph_rl.analysis.statistics import RULE, all_runs, sample_stats, verdict
from morph_rl.robots import Robot

EVAL_RAW = "eval/mean/raw_return_mean"
BODY_SPEED = "body/evolution_speed"
GENE_SPEED = "es/body/mu_change_norm"
_DIRECTIONS = {"symmetric": "below", "small": "below", "tall": "above"}


def f1_targets(robot: Robot) -> dict[str, tuple[str, str]]:
    """The statistic each of the robot's augmentations reads (its ``_pct`` form where the robot
    logs one), and which way it should move against free."""
    stats = robot.stock_stats
    out = {}
    for augmentation, key in robot.augmentation_stats.items():
        out[augmentation] = (
            f"{key}_pct" if f"{key}_pct" in stats else key,
            _DIRECTIONS[augmentation],
        )
    return out


def f3_milestones(robot: Robot) -> tuple[str, ...]:
    """The robot's two learning-speed milestones (:attr:`Robot.milestones`), then the solve."""
    return (*(f"eval>{level:g}" for level in robot.milestones), "solved")


SETTLED_FRACTION = 0.2
RISE_WINDOW = 3


# -- per run --------------------------------------------------------------------------------------
def steps_to(run: Run, milestone: str) -> float:
    """Env steps to a milestone; ``inf`` when the run never got there."""
    if milestone == "solved":
        steps = confirmed_solved(run)["env_steps"]
    else:
        steps = first_above(run, float(milestone.removeprefix("eval>")))[1]
    return steps if math.isfinite(steps) else math.inf


def speed_by_tenths(run: Run, key: str) -> list[float]:
    """Mean of ``key`` over each tenth of the run's generations (NaN where none logged)."""
    values = run.metrics.get(key)
    if values.size < 10:
        return [math.nan] * 10
    return [
        float(np.nanmean(part)) if np.isfinite(part).any() else math.nan
        for part in np.array_split(values, 10)
    ]


def settle_and_rise(run: Run) -> dict[str, float]:
    """The generation the mean body settles, the generation of the eval return's steepest
    rise, and the lag between them (rise minus settle; NaN where either is undefined)."""
    gens = run.metrics.get("generation")
    names = [f"body/mean/{n}" for n in run.robot.limbs if f"body/mean/{n}" in run.metrics]
    out = dict.fromkeys(("settled_generation", "rise_generation", "lag"), math.nan)
    if names:
        original = np.array([run.original_body[n.rsplit("/", 1)[-1]] for n in names])
        body = np.stack([run.metrics.get(n) for n in names], axis=1) / original
        ok = np.isfinite(body).all(1)
        if ok.sum() > 2:
            body, body_gens = body[ok], gens[ok]
            distance = np.linalg.norm(body - body[-1], axis=1)
            far = np.flatnonzero(distance > SETTLED_FRACTION * distance.max())
            settled = (
                body_gens[far[-1] + 1]
                if far.size and far[-1] + 1 < len(body_gens)
                else body_gens[0]
            )
            out["settled_generation"] = float(settled)
    raw = run.metrics.get(EVAL_RAW)
    rows = np.flatnonzero(np.isfinite(raw))
    if rows.size > RISE_WINDOW:
        rise = raw[rows[RISE_WINDOW:]] - raw[rows[:-RISE_WINDOW]]
        k = int(np.argmax(rise))
        # the middle of the steepest window
        out["rise_generation"] = float(gens[rows[k + RISE_WINDOW // 2]])
    out["lag"] = out["rise_generation"] - out["settled_generation"]
    return out


def eval_auc(run: Run, horizon: float) -> float:
    """The mean genome's mean eval raw return over the first ``horizon`` env steps: the area
    under its eval curve (linear between evaluations; its first value before the first one, its
    last after the last, so a run that stopped solved keeps its solved score) over ``horizon``."""
    raw = run.metrics.get(EVAL_RAW)
    steps = run.metrics.get("train/env_steps")
    ok = np.isfinite(raw) & np.isfinite(steps)
    if not ok.any() or not horizon > 0:
        return math.nan
    x, y = steps[ok], raw[ok]
    points = np.unique(np.concatenate(([0.0, horizon], x[(x > 0) & (x < horizon)])))
    values = np.interp(points, x, y)  # exact for a piecewise-linear curve
    return float(np.sum((values[1:] + values[:-1]) / 2 * np.diff(points)) / horizon)


def test_score(run: Run) -> float:
    """The raw return of the run's long evaluation on the test seeds (NaN without one)."""
    ev = long_evaluation(run)
    if ev is None or (run.evaluation or {}).get("seed_set") != "test":
        return math.nan
    return ev["raw_mean"]


def run_findings(run: Run, horizon: float = math.nan) -> dict[str, Any]:
    """Every per-run number the findings use (``horizon``: the env steps of :func:`eval_auc`)."""
    stats = run.body_stats("mean")
    robot = run.robot
    body_tenths = speed_by_tenths(run, BODY_SPEED)
    gene_tenths = speed_by_tenths(run, GENE_SPEED)
    return {
        "seed": run.seed,
        "path": str(run.path),
        "env_steps_done": run.env_steps,
        "body": {k: stats.get(k, math.nan) for k, _ in f1_targets(robot).values()},
        "steps_to": {m: steps_to(run, m) for m in f3_milestones(robot)},
        "eval_auc": eval_auc(run, horizon),
        "test_score": test_score(run),
        "speed": {"body": body_tenths, "gene": gene_tenths},
        "speed_falls": {
            space: (t[9] < t[1]) if math.isfinite(t[9]) and math.isfinite(t[1]) else None
            for space, t in (("body", body_tenths), ("gene", gene_tenths))
        },
        **settle_and_rise(run),
    }


# -- groups ---------------------------------------------------------------------------------------
def findings(runs: Sequence[Run]) -> dict[str, Any]:
    """F1-F5 for every group of ``runs``, constrained groups against the free group of the same
    setting (morphology, preset, ...), free evolving bodies against the original one."""
    groups = group_runs(runs)
    horizon = max((r.env_steps for r in runs if math.isfinite(r.env_steps)), default=math.nan)
    per_group = {g.label: [run_findings(r, horizon) for r in g.runs] for g in groups}
    free = {_setting(g): g for g in groups if g.augmentation == "free"}
    out: dict[str, Any] = {"rule": RULE, "auc_env_steps": horizon, "groups": {}}
    for group in groups:
        rows = per_group[group.label]
        reference = free.get(_setting(group))
        ref_rows = per_group[reference.label] if reference and reference is not group else None
        entry: dict[str, Any] = {
            "augmentation": group.augmentation,
            "seeds": group.seeds,
            "runs": rows,
        }
        entry["F2"] = _f2(rows)
        if group.runs[0].cfg("morphology.name") != "fixed":  # a fixed body has no evolution speed
            entry["F4"] = _f4(rows)
        if ref_rows is not None:
            entry["against"] = reference.label
            targets = f1_targets(group.runs[0].robot)
            if group.augmentation in targets:
                entry["F1"] = _f1(targets[group.augmentation], rows, ref_rows)
            entry["F3"] = {
                m: {
                    "group": sample_stats([r["steps_to"][m] for r in rows]),
                    "free": sample_stats([r["steps_to"][m] for r in ref_rows]),
                    **verdict(
                        [r["steps_to"][m] for r in rows],
                        [r["steps_to"][m] for r in ref_rows],
                        "above",
                    ),
                }
                for m in f3_milestones(group.runs[0].robot)
            }
            ours, theirs = [r["eval_auc"] for r in rows], [r["eval_auc"] for r in ref_rows]
            entry["F3_auc"] = {
                "group": sample_stats(ours),
                "free": sample_stats(theirs),
                **verdict(ours, theirs, "below"),
            }
        out["groups"][group.label] = entry
    for evolving, fixed in _original_body_pairs(groups):
        ours = [r["test_score"] for r in per_group[evolving.label]]
        theirs = [r["test_score"] for r in per_group[fixed.label]]
        out["groups"][evolving.label]["F5"] = {
            "against": fixed.label,
            "group": sample_stats(ours),
            "original": sample_stats(theirs),
            **verdict(ours, theirs, "above"),
        }
    return out


def _original_body_pairs(groups: Sequence[RunGroup]) -> list[tuple[RunGroup, RunGroup]]:
    """(free group of an evolving body, free group of ``morphology=fixed``) of one setting."""

    def rest(group: RunGroup) -> str:
        return repr(sorted((k, v) for k, v in group.context.items() if k != "morphology.name"))

    free = [g for g in groups if g.augmentation == "free"]
    fixed = {rest(g): g for g in free if g.runs[0].cfg("morphology.name") == "fixed"}
    return [
        (g, fixed[rest(g)])
        for g in free
        if g.runs[0].cfg("morphology.name") != "fixed" and rest(g) in fixed
    ]


def _setting(group: RunGroup) -> str:
    return repr(sorted(group.context.items()))


def _f1(target: tuple[str, str], rows, ref_rows) -> dict[str, Any]:
    key, direction = target
    ours = [r["body"][key] for r in rows]
    theirs = [r["body"][key] for r in ref_rows]
    return {
        "statistic": key,
        "expected": direction,
        "group": sample_stats(ours),
        "free": sample_stats(theirs),
        **verdict(ours, theirs, direction),
    }


def _f2(rows) -> dict[str, Any]:
    steps = [r["steps_to"]["solved"] for r in rows]
    solved = [s for s in steps if math.isfinite(s)]
    return {
        "solved": len(solved),
        "runs": len(rows),
        "env_steps": sample_stats(solved),
        "median": float(np.median(solved)) if solved else None,
        "verdict": all_runs([math.isfinite(s) for s in steps]),
    }


def _f4(rows) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for space in ("body", "gene"):
        tenths = np.array([r["speed"][space] for r in rows], dtype=float)
        ratio = tenths[:, 9] / tenths[:, 1]
        out[space] = {
            "first": sample_stats(tenths[:, 0].tolist()),
            "second": sample_stats(tenths[:, 1].tolist()),
            "last": sample_stats(tenths[:, 9].tolist()),
            "last_over_second": sample_stats(ratio.tolist()),
            "verdict": all_runs([r["speed_falls"][space] for r in rows]),
        }
    lags = [r["lag"] for r in rows]
    out["lag"] = sample_stats(lags)
    out["rise_after_settling"] = all_runs(
        [None if not math.isfinite(lag) else lag > 0 for lag in lags]
    )
    return out


# -- markdown ---------------------------------------------------------------------------------------
def _num(value: float | None, fmt: str = ".1f") -> str:
    if value is None or not math.isfinite(value):
        return "never" if value == math.inf else "-"
    return format(value, fmt)


def _stat(stats: Mapping[str, Any], fmt: str = ".1f", steps: bool = False) -> str:
    show = (
        (lambda v: "never" if v is None else format_steps(v)) if steps else (lambda v: _num(v, fmt))
    )
    # a missing milestone was never reached; a missing value (a test score) was not measured
    missing = "never" if steps else "-"
    values = ", ".join(show(v) if v is not None else missing for v in stats["values"])
    if not stats["n"]:
        return f"none (n={len(stats['values'])})"
    spread = "" if stats["std"] is None else f" ± {show(stats['std'])}"
    return f"{show(stats['mean'])}{spread} (n={stats['n']}: {values})"


def _p(result: Mapping[str, Any]) -> str:
    return "-" if result.get("p") is None else f"{result['p']:.2f}"


def write_findings(runs: Sequence[Run], out_dir) -> tuple[Any, Any]:
    """Write ``findings.md`` and ``findings.json`` (the runs' paths relative to ``out_dir``)
    into ``out_dir``."""
    import json
    from pathlib import Path

    from morph_rl.run_files import relative_paths, to_jsonable

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = findings(runs)
    md, js = out / "findings.md", out / "findings.json"
    md.write_text(findings_markdown(result))
    js.write_text(json.dumps(relative_paths(to_jsonable(result), out), indent=2) + "\n")
    return md, js


def findings_markdown(result: Mapping[str, Any]) -> str:
    """F1-F5 as tables, each row with n, the per-seed values, sample std, p and the verdict."""
    groups = result["groups"]
    lines = ["# The seed paper's findings", "", f"Rule: {result['rule']}.", ""]
    lines += ["## F1: each augmentation moves the body its way", ""]
    lines += [
        "| group | statistic | group (mean ± sd, per seed) | free | p | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for label, g in groups.items():
        if "F1" in g:
            f = g["F1"]
            lines.append(
                f"| {label} | {f['statistic']} ({f['expected']} free) | {_stat(f['group'], '.2f')} | "
                f"{_stat(f['free'], '.2f')} | {_p(f)} | {f['verdict']} |"
            )
    lines += [
        "",
        "## F2: all solve",
        "",
        "| group | solved | env steps to a confirmed solve | verdict |",
        "|---|---|---|---|",
    ]
    for label, g in groups.items():
        f = g["F2"]
        lines.append(
            f"| {label} | {f['solved']}/{f['runs']} | {_stat(f['env_steps'], steps=True)} | {f['verdict']} |"
        )
    lines += ["", "## F3: constrained evolution learns more slowly than free", ""]
    lines += [
        "| group | milestone | env steps, group | env steps, free | p | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for label, g in groups.items():
        for milestone, f in g.get("F3", {}).items():
            lines.append(
                f"| {label} | {milestone} | {_stat(f['group'], steps=True)} | "
                f"{_stat(f['free'], steps=True)} | {_p(f)} | {f['verdict']} |"
            )
    auc_rows = [(label, g["F3_auc"]) for label, g in groups.items() if "F3_auc" in g]
    if auc_rows:
        lines += [
            "",
            "The area under the eval curve: the mean genome's mean eval return (raw) over the "
            f"first {format_steps(result['auc_env_steps'])} env steps (the longest run's), each "
            "run held at its last evaluation once it ended.",
            "",
            "| group | mean eval return, group | free | p | verdict (below free) |",
            "|---|---|---|---|---|",
        ]
        for label, f in auc_rows:
            lines.append(
                f"| {label} | {_stat(f['group'])} | {_stat(f['free'])} | {_p(f)} | {f['verdict']} |"
            )
    lines += [
        "",
        "## F4: evolution speed falls; the reward rises fastest once the body has settled",
        "",
    ]
    lines += [
        "| group | space | first tenth (warm-up) | second tenth | last tenth | last / second | falls |",
        "|---|---|---|---|---|---|---|",
    ]
    evolving = {label: g for label, g in groups.items() if "F4" in g}
    for label, g in evolving.items():
        for space in ("body", "gene"):
            f = g["F4"][space]
            lines.append(
                f"| {label} | {space} | {_stat(f['first'], '.4f')} | {_stat(f['second'], '.4f')} | "
                f"{_stat(f['last'], '.4f')} | {_stat(f['last_over_second'], '.2f')} | {f['verdict']} |"
            )
    lines += [
        "",
        "| group | settled at (gen) | steepest rise at (gen) | lag (gen) | rise after settling |",
        "|---|---|---|---|---|",
    ]
    for label, g in evolving.items():
        runs = g["runs"]
        settled = ", ".join(_num(r["settled_generation"], ".0f") for r in runs)
        rise = ", ".join(_num(r["rise_generation"], ".0f") for r in runs)
        lines.append(
            f"| {label} | {settled} | {rise} | {_stat(g['F4']['lag'], '.0f')} | {g['F4']['rise_after_settling']} |"
        )
    lines += [
        "",
        "Per-seed values are listed in seed order. Body space: the change of the mean body's "
        "sizes relative to the stock sizes per generation; gene space: the change of the body "
        "genes' mean. Settled: from that generation on the mean body stays within "
        f"{SETTLED_FRACTION:.0%} of its largest distance from its final body; steepest rise: "
        f"the middle of the {RISE_WINDOW}-evaluation window with the largest rise of the mean "
        "genome's eval return.",
        "",
    ]
    pairs = [(label, g["F5"]) for label, g in groups.items() if "F5" in g]
    if pairs:
        lines += [
            "## F5: free co-design against the original body",
            "",
            "Test score: raw return of each run's `best_eval` genome over its long evaluation on "
            "the test seeds (Ha 2019: 359 with evolved legs, 347 with the original body); -: a run "
            "without a test score.",
            "",
            "| group | test score | original body | test score | p | verdict (above) |",
            "|---|---|---|---|---|---|",
        ]
        for label, f in pairs:
            lines.append(
                f"| {label} | {_stat(f['group'])} | {f['against']} | {_stat(f['original'])} | "
                f"{_p(f)} | {f['verdict']} |"
            )
        lines.append("")
    return "\n".join(lines)
