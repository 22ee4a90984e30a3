"""The seed paper's figures from loaded runs, and :func:`draw_body` for one body of a robot.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no global backend),
so they render headless through Agg when saved and display inline in a notebook.

* :func:`plot_bodies` (Figure 4): each augmentation's final body, to scale, one row per seed.
* :func:`plot_training_curves` (Figure 5): evaluation return against generations and env steps.
* :func:`plot_evolution_speed` (Figure 6): return and evolution speed per augmentation.

Every figure gives an augmentation the colour :func:`augmentation_color` returns.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import ticker
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from morph_rl.analysis.runs import Run, RunGroup, group_runs, nanmean, nanstd
from morph_rl.robots import Robot, get_robot
from morph_rl.robots.bipedal_walker import HIP_Y_PX, HULL_POLY_PX, body_extent  # noqa: F401
from morph_rl.task import SOLVED_RETURN

#: Fixed colours of the seed paper's augmentations (matplotlib's tab10).
AUGMENTATION_COLORS: dict[str, str] = {
    "free": "#1f77b4",  # blue
    "symmetric": "#2ca02c",  # green
    "small": "#ff7f0e",  # orange
    "tall": "#d62728",  # red
}
#: Colours for any other augmentation, picked by a stable hash of its name.
_OTHER_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#393b79", "#843c39")
_LINESTYLES = ("-", "--", "-.", ":")
#: The evolution-speed curve's colour (the return curve takes the augmentation's colour).
SPEED_COLOR = "#333333"


def augmentation_color(name: str) -> str:
    """The colour of an augmentation in every figure: fixed for free/symmetric/small/tall,
    a deterministic pick (by a CRC32 of the name) for any other."""
    if name in AUGMENTATION_COLORS:
        return AUGMENTATION_COLORS[name]
    return _OTHER_COLORS[zlib.crc32(name.encode()) % len(_OTHER_COLORS)]


def _group_styles(groups: Sequence[RunGroup]) -> dict[str, tuple[str, str]]:
    """``label -> (colour, linestyle)``: colour by augmentation, linestyle by setting within it."""
    seen: dict[str, int] = {}
    styles = {}
    for group in groups:
        k = seen.get(group.augmentation, 0)
        seen[group.augmentation] = k + 1
        styles[group.label] = (
            augmentation_color(group.augmentation),
            _LINESTYLES[k % len(_LINESTYLES)],
        )
    return styles


def _save(fig: Figure, path: str | Path | None) -> None:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=130, bbox_inches="tight")


# -- one body -------------------------------------------------------------------------------------
def draw_body(
    ax: Axes,
    body: Mapping[str, float],
    title: str | None = None,
    *,
    robot: str | Robot | None = None,
    **kwargs,
) -> Axes:
    """Draw one body of ``robot`` (default: the walker) to scale on ``ax``: the robot's own
    :attr:`~morph_rl.robots.Robot.draw_body` (the walker's:
    :func:`morph_rl.robots.bipedal_walker.draw_body`), with its keyword arguments."""
    return _robot(robot).draw_body(ax, body, title, **kwargs)


def _robot(robot: str | Robot | None) -> Robot:
    return robot if isinstance(robot, Robot) else get_robot(robot)


def _scale_bar(ax: Axes, length: float = 20.0, unit: str = "px") -> None:
    x0, _ = ax.get_xlim()
    y0, _ = ax.get_ylim()
    # the walker's bar sits 4 px in from the corner and its label 1.5 px above it (in body units)
    inset, lift = length / 5, length * 0.075
    x, y = x0 + inset, y0 + inset
    ax.plot([x, x + length], [y, y], color="black", linewidth=1.5, solid_capstyle="butt")
    ax.text(x + length / 2, y + lift, f"{length:g} {unit}", ha="center", va="bottom", fontsize=6)


# -- Figure 4 -------------------------------------------------------------------------------------
def plot_bodies(
    runs: Sequence[Run], path: str | Path | None = None, *, which: str = "mean"
) -> Figure:
    """Figure 4: the final body (last row's ``body/<which>/*``) of each augmentation, to scale.

    One column per augmentation group, one row per seed (all panels of one robot share the same
    scale: Box2D px for the walker, metres for a MuJoCo robot); a group without a given seed
    leaves that cell empty. Each body is drawn by its robot (:attr:`Robot.draw_body`).
    """
    groups = group_runs(runs)
    if not groups:
        raise ValueError("no runs to draw")
    styles = _group_styles(groups)
    # rows: every (seed, occurrence) present in any group, so one row shows one seed
    cells: dict[tuple, dict[str, Run]] = {}
    for group in groups:
        count: dict[int | None, int] = {}
        for run in group.runs:
            k = count.get(run.seed, 0)
            count[run.seed] = k + 1
            cells.setdefault((run.seed is None, run.seed or 0, k), {})[group.label] = run
    row_keys = sorted(cells)
    nrows, ncols = len(row_keys), len(groups)
    fig = Figure(figsize=(2.5 * ncols, 3.2 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    # panels of one robot share its limits, so they are all to the same scale
    limits: dict[str, tuple[float, float, float, float]] = {}
    robots: dict[str, Robot] = {}
    for runs_in_row in cells.values():
        for run in runs_in_row.values():
            robot = robots.setdefault(run.robot.name, run.robot)
            e = robot.body_extent(run.body(which))
            old = limits.get(robot.name, e)
            limits[robot.name] = (
                min(old[0], e[0]), max(old[1], e[1]), min(old[2], e[2]), max(old[3], e[3])
            )  # fmt: skip
    scale_bar_drawn: set[str] = set()
    for i, key in enumerate(row_keys):
        for j, group in enumerate(groups):
            ax = axes[i][j]
            run = cells[key].get(group.label)
            if run is None:
                ax.set_axis_off()
                continue
            seed = "?" if run.seed is None else run.seed
            flag = " (in progress)" if run.in_progress else ""
            title = f"{group.label}\nseed {seed} · gen {run.generations_done}{flag}"
            robot = robots[run.robot.name]
            robot.draw_body(
                ax, run.body(which), title, color=styles[group.label][0], set_limits=False
            )
            xmin, xmax, ymin, ymax = limits[robot.name]
            left, right, bottom, top = robot.draw_margins
            ax.set_xlim(xmin - left, xmax + right)
            ax.set_ylim(ymin - bottom, ymax + top)
            ax.title.set_color(styles[group.label][0])
            if robot.name not in scale_bar_drawn:
                _scale_bar(ax, *robot.scale_bar)
                scale_bar_drawn.add(robot.name)
    if set(robots) == {"bipedal_walker"}:
        scale = "to scale in Box2D px; dashed: stock legs"
    else:
        units = ", ".join(f"{r.title} in {r.scale_bar[1]}" for r in robots.values())
        scale = f"to scale ({units}); dashed: the stock body"
    fig.suptitle(
        f"Final bodies (distribution {which}, last logged generation), {scale}", fontsize=10
    )
    _save(fig, path)
    return fig


# -- curves over seeds ----------------------------------------------------------------------------
@dataclass
class Curve:
    """A quantity over seeds on a common x grid (each run interpolated within its own range)."""

    x: np.ndarray
    mean: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    std: np.ndarray
    n: np.ndarray  # runs covering each x
    n_runs: int


def aggregate(series: Sequence[tuple[np.ndarray, np.ndarray]]) -> Curve | None:
    """Mean, min, max and std over runs of ``(x, y)`` series with different x.

    The grid is the union of the runs' x values; each run is linearly interpolated inside its own
    x range and absent outside it, so a shorter run stops counting where it ends.
    """
    series = [(np.asarray(x, float), np.asarray(y, float)) for x, y in series]
    series = [(x, y) for x, y in series if len(x)]
    if not series:
        return None
    grid = np.unique(np.concatenate([x for x, _ in series]))
    values = np.full((len(series), len(grid)), np.nan)
    for i, (x, y) in enumerate(series):
        order = np.argsort(x, kind="stable")
        x, y = x[order], y[order]
        inside = (grid >= x[0]) & (grid <= x[-1])
        values[i, inside] = np.interp(grid[inside], x, y)
    n = np.isfinite(values).sum(axis=0)
    # every grid point is some run's own x, so no column is all NaN
    lo, hi = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
    return Curve(grid, nanmean(values, axis=0), lo, hi, nanstd(values, axis=0), n, len(series))


def _draw_curve(ax: Axes, curve: Curve, color: str, linestyle: str, label: str) -> None:
    ax.fill_between(curve.x, curve.lo, curve.hi, color=color, alpha=0.18, linewidth=0)
    full = curve.n == curve.n_runs
    # where fewer runs cover x (shorter runs ended), the mean is drawn thin
    ax.plot(curve.x, curve.mean, color=color, linestyle=linestyle, linewidth=0.9)
    ax.plot(
        curve.x, np.where(full, curve.mean, np.nan), color=color, linestyle=linestyle,
        linewidth=2.0, label=label,
    )  # fmt: skip


def _headroom(ax: Axes, fraction: float = 0.3) -> None:
    """Raise the top of the y axis so an upper-left legend sits above the curves."""
    lo, hi = ax.get_ylim()
    if ax.get_yscale() == "log" and lo > 0:
        ax.set_ylim(lo, hi * (hi / lo) ** fraction)
    else:
        ax.set_ylim(lo, hi + fraction * (hi - lo))


def _mark_solved(ax: Axes, threshold: float) -> None:
    ax.axhline(threshold, color="black", linestyle="--", linewidth=0.9)
    ax.annotate(
        f"solved ({threshold:g})",
        xy=(0.01, threshold),
        xycoords=("axes fraction", "data"),
        xytext=(0, 2),
        textcoords="offset points",
        fontsize=7,
    )


# -- Figure 5 -------------------------------------------------------------------------------------
EVAL_RAW = "eval/mean/raw_return_mean"
EVAL_AUG = "eval/mean/return_mean"


def plot_training_curves(
    runs: Sequence[Run], path: str | Path | None = None, *, solved: float | None = SOLVED_RETURN
) -> Figure:
    """Figure 5: evaluation return of the distribution mean over training, per augmentation.

    Four panels: raw and augmented return against generations (top) and against env steps
    (bottom). Lines: mean over seeds; bands: min–max over seeds; a thin line where some seeds'
    runs have already ended. The raw panels mark the ``solved`` threshold (``None``: none).
    """
    groups = group_runs(runs)
    if not groups:
        raise ValueError("no runs to draw")
    styles = _group_styles(groups)
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    panels = (
        (axes[0][0], "generation", EVAL_RAW, "raw reward"),
        (axes[0][1], "generation", EVAL_AUG, "augmented reward"),
        (axes[1][0], "train/env_steps", EVAL_RAW, "raw reward"),
        (axes[1][1], "train/env_steps", EVAL_AUG, "augmented reward"),
    )
    missing = []
    for ax, xkey, ykey, what in panels:
        for group in groups:
            curve = aggregate([run.metrics.series(xkey, ykey) for run in group.runs])
            color, ls = styles[group.label]
            if curve is None:
                if (xkey, ykey) == ("generation", EVAL_RAW):
                    missing.append(group.label)
                continue
            running = sum(run.in_progress for run in group.runs)
            extra = f", {running} in progress" if running else ""
            _draw_curve(ax, curve, color, ls, f"{group.label} (n={curve.n_runs}{extra})")
        if ykey == EVAL_RAW and solved is not None and math.isfinite(solved):
            _mark_solved(ax, solved)
        ax.set_xlabel("generation" if xkey == "generation" else "environment steps")
        ax.set_ylabel(f"evaluation return ({what})")
        ax.set_title(f"{what} vs {'generations' if xkey == 'generation' else 'env steps'}")
        ax.grid(alpha=0.3)
        if xkey == "generation":
            ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
        else:
            ax.xaxis.set_major_formatter(ticker.EngFormatter())
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        axes[0][0].legend(handles, labels, fontsize=8, loc="best")
    note = (
        "distribution mean genome on the fixed evaluation seeds; line: mean over seeds, "
        "thin where some seeds' runs have ended; band: min–max over seeds"
    )
    if missing:
        note += f"\nno evaluation rows yet: {', '.join(missing)}"
    fig.suptitle(f"Training progress ({note})", fontsize=10)
    _save(fig, path)
    return fig


# -- Figure 6 -------------------------------------------------------------------------------------
def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` points (odd), ignoring NaN; NaN where none."""
    values = np.asarray(values, float)
    window = max(1, int(window)) | 1
    # no wider than the series (np.convolve's "same" would return the kernel's length)
    window = min(window, values.size - (values.size % 2 == 0))
    if window <= 1 or values.size == 0:
        return values.copy()
    finite = np.isfinite(values)
    kernel = np.ones(window)
    total = np.convolve(np.where(finite, values, 0.0), kernel, mode="same")
    count = np.convolve(finite.astype(float), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


def default_window(n: int) -> int:
    """Smoothing window for ``n`` generations: about a twentieth of them, at least 3, odd."""
    return max(3, n // 20) | 1


def plot_evolution_speed(
    runs: Sequence[Run],
    path: str | Path | None = None,
    *,
    window: int | None = None,
    log_scale: bool | None = None,
) -> Figure:
    """Figure 6: return (left axis) and evolution speed (right axis) against generations.

    One panel per augmentation group. Return: ``eval/mean/raw_return_mean``, mean over seeds with
    a min–max band; a run without evaluation rows is drawn on its own, dashed, from
    ``train/raw_return_max``. Evolution speed (``body/evolution_speed``, the L2 norm of the change
    of the normalized mean body between generations): mean over seeds, faint, and its centred
    moving average over ``window`` generations (default :func:`default_window`). ``log_scale``
    ``None`` uses a log axis when the speeds are positive and span more than 1.5 decades.
    """
    groups = group_runs(runs)
    if not groups:
        raise ValueError("no runs to draw")
    styles = _group_styles(groups)
    n = len(groups)
    ncols = 2 if n in (2, 4) else min(n, 3)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(5.6 * ncols, 3.9 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for k, group in enumerate(groups):
        ax = axes[k // ncols][k % ncols]
        color, ls = styles[group.label]
        with_eval = [r for r in group.runs if r.metrics.has_values(EVAL_RAW)]
        without = [r for r in group.runs if not r.metrics.has_values(EVAL_RAW)]
        curve = aggregate([r.metrics.series("generation", EVAL_RAW) for r in with_eval])
        handles = []
        if curve is not None:
            _draw_curve(ax, curve, color, ls, f"eval return, mean genome (n={curve.n_runs})")
        for run in without:
            x, y = run.metrics.series("generation", "train/raw_return_max")
            ax.plot(
                x, y, color=color, linestyle="--", linewidth=1.0,
                label=f"train max return, seed {run.seed} (no eval rows)",
            )  # fmt: skip
        handles += ax.get_legend_handles_labels()[0]
        ax.set_xlabel("generation")
        ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
        ax.set_ylabel("cumulative reward (raw)", color=color)
        ax.tick_params(axis="y", colors=color)
        ax.grid(alpha=0.3)
        letter = chr(ord("a") + k) if k < 26 else str(k)
        ax.set_title(f"{letter}) {group.label}", color=color, fontsize=10)

        twin = ax.twinx()
        speed = aggregate(
            [r.metrics.series("generation", "body/evolution_speed") for r in group.runs]
        )
        if speed is not None:
            w = window or default_window(len(speed.x))
            smoothed = smooth(speed.mean, w)
            twin.plot(speed.x, speed.mean, color=SPEED_COLOR, alpha=0.25, linewidth=0.8)
            (line,) = twin.plot(
                speed.x, smoothed, color=SPEED_COLOR, linewidth=1.6,
                label=f"evolution speed ({w}-gen mean)",
            )  # fmt: skip
            handles.append(line)
            use_log = log_scale
            if use_log is None:
                finite = speed.mean[np.isfinite(speed.mean)]
                use_log = bool(
                    finite.size and finite.min() > 0 and finite.max() / finite.min() > 10**1.5
                )
            if use_log:
                twin.set_yscale("log")
        else:
            twin.text(0.98, 0.95, "no evolution speed logged", transform=twin.transAxes,
                      ha="right", va="top", fontsize=7)  # fmt: skip
        twin.set_ylabel("evolution speed (‖Δ body‖ per generation)", color=SPEED_COLOR)
        _headroom(ax)
        _headroom(twin)
        if handles:
            ax.legend(handles=handles, fontsize=7, loc="upper left")
    for k in range(n, nrows * ncols):
        axes[k // ncols][k % ncols].set_axis_off()
    fig.suptitle(
        "Cumulative reward and evolution speed (speed: mean over seeds, faint: per generation)",
        fontsize=10,
    )
    _save(fig, path)
    return fig
