"""The Hydra entry point's work: find the run directory, train, keep a sweep going on failure."""

from __future__ import annotations

import logging
import os

import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from morph_rl.training.loop import train

log = logging.getLogger(__name__)


def run_from_hydra(cfg: DictConfig) -> float:
    """Train ``cfg`` in Hydra's output directory; in a multirun a failed run is logged and
    scored ``-inf`` so the sweep goes on (a single run raises)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    torch.set_num_threads(1)
    hydra_cfg = HydraConfig.get()
    multirun = hydra_cfg.mode == RunMode.MULTIRUN
    sweep = os.path.basename(str(hydra_cfg.sweep.dir)) if multirun else None
    try:
        return train(
            cfg,
            hydra_cfg.runtime.output_dir,
            overrides=list(hydra_cfg.overrides.task),
            sweep=f"{cfg.experiment_name}-{sweep}" if sweep else None,
        )
    except Exception:
        if not multirun:
            raise
        log.exception("run %s failed; the sweep goes on", hydra_cfg.runtime.output_dir)
        return float("-inf")
