"""CMA-ES through the ``cmaes`` package (``cmaes.CMA`` / ``cmaes.SepCMA``), not re-written."""

from __future__ import annotations

import pickle
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import cmaes
import numpy as np
import torch
from torch import Tensor

from morph_rl.es.base import (
    DTYPE,
    ParamGroup,
    Strategy,
    _warn_ignored_group_settings,
    register_strategy,
)

__all__ = ["CMAES"]

#: Above this genome size ``variant="auto"`` picks the separable (diagonal) CMA-ES: the full
#: covariance of the 2812-parameter walker genome costs an O(n^3) eigendecomposition and
#: O(n^2) memory per update, and the separable variant is the usual choice at that scale.
SEP_THRESHOLD = 1000


@register_strategy("cmaes")
class CMAES(Strategy):
    """CMA-ES (Hansen) via ``cmaes.CMA`` (full covariance) or ``cmaes.SepCMA`` (diagonal).

    ``ask`` calls the wrapped optimizer's ``ask()`` ``population_size`` times; ``tell``
    shapes the fitness (weight decay, and centred ranks if asked: CMA-ES is rank-based
    anyway, so by default only weight decay is applied, as in estool) and passes
    ``[(x, -fitness)]``, since ``cmaes`` minimizes. The optimizer's own NumPy generator,
    seeded by ``seed``, does the sampling.

    Antithetic sampling does not apply (CMA-ES draws its own population), so
    ``antithetic`` must be ``False``. ``groups`` only name per-group metrics.

    Args:
        num_params: genome length.
        population_size: members per generation (CMA's lambda).
        groups: genome slices for metrics.
        init_mu: initial mean (zeros by default).
        seed: seed of the ``cmaes`` optimizer's generator.
        weight_decay: coefficient of the L2 fitness penalty.
        rank_fitness: whether to rank-shape before the penalty (default ``False``).
        antithetic: must be ``False``.
        sigma_init: initial global step size.
        variant: ``"full"`` (``cmaes.CMA``), ``"sep"`` (``cmaes.SepCMA``) or ``"auto"``:
            ``"sep"`` when ``num_params > 1000``, else ``"full"``.
    """

    def __init__(
        self,
        num_params: int,
        *,
        population_size: int,
        groups: Sequence[ParamGroup] | None = None,
        init_mu: Tensor | None = None,
        seed: int = 0,
        weight_decay: float = 0.005,
        rank_fitness: bool = False,
        antithetic: bool = False,
        sigma_init: float = 0.1,
        variant: Literal["auto", "full", "sep"] = "auto",
    ) -> None:
        if antithetic:
            raise ValueError(
                "antithetic=True is not applicable to CMA-ES, which samples its own population"
            )
        if not sigma_init > 0:
            raise ValueError(f"sigma_init={sigma_init} must be > 0")
        if variant not in ("auto", "full", "sep"):
            raise ValueError(f"variant={variant!r} must be 'auto', 'full' or 'sep'")
        if variant == "auto":
            variant = "sep" if num_params > SEP_THRESHOLD else "full"
        if variant == "sep" and num_params < 2:
            raise ValueError(f"variant='sep' needs num_params >= 2, got {num_params}")
        super().__init__(
            num_params,
            population_size=population_size,
            groups=groups,
            init_mu=init_mu,
            seed=seed,
            weight_decay=weight_decay,
            rank_fitness=rank_fitness,
            antithetic=False,
        )
        _warn_ignored_group_settings(self)
        self.variant: Literal["full", "sep"] = variant
        optimizer_cls = cmaes.SepCMA if variant == "sep" else cmaes.CMA
        self.optimizer = optimizer_cls(
            mean=self._init_mu.numpy().copy(),
            sigma=float(sigma_init),
            seed=self.seed,
            population_size=population_size,
        )

    @property
    def mu(self) -> Tensor:
        return torch.tensor(self.optimizer.mean, dtype=DTYPE)

    @property
    def sigma(self) -> Tensor:
        # cmaes exposes no public covariance accessor; per-coordinate std = sigma * sqrt(C_dd).
        cov = self.optimizer._C
        diag = cov if self.variant == "sep" else np.diag(cov)
        return torch.tensor(self.optimizer._sigma * np.sqrt(diag), dtype=DTYPE)

    def _ask(self) -> Tensor:
        return torch.tensor(
            np.stack([self.optimizer.ask() for _ in range(self.population_size)]), dtype=DTYPE
        )

    def _tell(self, solutions: Tensor, fitness: Tensor) -> dict[str, float]:
        shaped = self.shape_fitness(fitness, solutions)
        xs = solutions.numpy()
        self.optimizer.tell([(xs[i].copy(), -float(shaped[i])) for i in range(len(xs))])
        return {
            "es/cma_step_size": float(self.optimizer._sigma),
            "es/cma_should_stop": float(self.optimizer.should_stop()),
        }

    def _strategy_state_dict(self) -> dict[str, Any]:
        # The optimizer's own __getstate__ drops its RandomState and round-trips the full
        # covariance through a triangular packing that re-symmetrizes it (not bit-exact), so
        # its attribute dict is pickled as is.
        return {"variant": self.variant, "optimizer": pickle.dumps(dict(vars(self.optimizer)))}

    def _load_strategy_state_dict(self, state: Mapping[str, Any]) -> None:
        if state["variant"] != self.variant:
            raise ValueError(
                f"state_dict is for variant {state['variant']!r}, not {self.variant!r}"
            )
        optimizer = type(self.optimizer).__new__(type(self.optimizer))
        optimizer.__dict__.update(pickle.loads(state["optimizer"]))
        self.optimizer = optimizer
