"""Train a body and its controller together: `python train.py augmentation=symmetric`.

Sweeps: `python train.py -m augmentation=free,symmetric,small,tall seed=0,1,2`, or an
experiment with its own sweep, `python train.py -m experiment=paper`. See README.md.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from morph_rl.config import register_configs
from morph_rl.training.cli import run_from_hydra

register_configs()


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> float:
    return run_from_hydra(cfg)


if __name__ == "__main__":
    main()
