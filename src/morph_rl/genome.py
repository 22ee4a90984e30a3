"""One search space: the policy's weights followed by the body genes, as one flat vector."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch

from morph_rl.morphology import MorphologySpec
from morph_rl.policy import MLPSpec

Evolve = Literal["joint", "policy", "body"]


@dataclass(frozen=True)
class GenomeLayout:
    """Names, shapes and slices of a genome, from the policy spec and the morphology spec.

    Args:
        policy: the MLP's sizes.
        morphology: the body parameters (its genes follow the weights).
        evolve: ``"joint"`` (weights and body), ``"policy"`` (weights only; the body is
            ``fixed_body_genes``) or ``"body"`` (body only; the weights are ``fixed_policy``).
        fixed_body_genes: the body genes when they do not evolve (default: 0, the original body).
        fixed_policy: the weights when they do not evolve (required for ``"body"``).
    """

    policy: MLPSpec
    morphology: MorphologySpec
    evolve: Evolve = "joint"
    fixed_body_genes: tuple[float, ...] | None = None
    fixed_policy: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.evolve not in ("joint", "policy", "body"):
            raise ValueError(f"evolve={self.evolve!r}; expected 'joint', 'policy' or 'body'")
        if self.evolve == "body" and self.fixed_policy is None:
            raise ValueError("evolve='body' needs fixed_policy (the weights to keep)")
        if self.evolve == "body" and self.morphology.dim == 0:
            raise ValueError(f"evolve='body' with morphology {self.morphology.name!r}: no genes")
        if self.fixed_policy is not None and len(self.fixed_policy) != self.policy.num_params:
            raise ValueError(
                f"fixed_policy has {len(self.fixed_policy)} values, expected {self.policy.num_params}"
            )
        if self.fixed_body_genes is not None and len(self.fixed_body_genes) != self.morphology.dim:
            raise ValueError(
                f"fixed_body_genes has {len(self.fixed_body_genes)} values, "
                f"expected {self.morphology.dim}"
            )

    @property
    def policy_size(self) -> int:
        return self.policy.num_params if self.evolve != "body" else 0

    @property
    def body_size(self) -> int:
        return self.morphology.dim if self.evolve != "policy" else 0

    @property
    def num_params(self) -> int:
        return self.policy_size + self.body_size

    @property
    def slices(self) -> dict[str, slice]:
        """``{"policy": slice, "body": slice}`` of the parts that evolve."""
        out = {}
        if self.policy_size:
            out["policy"] = slice(0, self.policy_size)
        if self.body_size:
            out["body"] = slice(self.policy_size, self.num_params)
        return out

    def names(self) -> list[str]:
        """A name for every genome entry (``layer0.weight[3,7]``, ``body.leg1_top_w`` ...)."""
        names = []
        if self.policy_size:
            for name, shape in self.policy.param_names():
                names += [f"{name}[{','.join(map(str, i))}]" for i in np.ndindex(*shape)]
        if self.body_size:
            names += [f"body.{n}" for n in self.morphology.names]
        return names

    def split(self, genomes: torch.Tensor | np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """``(..., num_params)`` genomes -> policy weights ``(..., P)`` and body genes ``(..., B)``."""
        genomes = torch.as_tensor(genomes)
        if genomes.shape[-1] != self.num_params:
            raise ValueError(
                f"genome has {genomes.shape[-1]} values; the layout ({self.evolve}) expects "
                f"{self.num_params} ({self.policy_size} policy + {self.body_size} body)"
            )
        lead = genomes.shape[:-1]
        if self.policy_size:
            weights = genomes[..., : self.policy_size]
        else:
            weights = torch.tensor(self.fixed_policy, dtype=genomes.dtype).expand(*lead, -1)
        if self.body_size:
            body = genomes[..., self.policy_size :]
        else:
            fixed = self.fixed_body_genes or (0.0,) * self.morphology.dim
            body = torch.tensor(fixed, dtype=genomes.dtype).expand(*lead, self.morphology.dim)
        return weights, body

    def body(self, genomes: torch.Tensor | np.ndarray) -> np.ndarray:
        """Physical body sizes of genomes, ``(..., morphology.dim)``."""
        return self.morphology.genes_to_body(self.split(genomes)[1].double().numpy())

    def initial_genome(self) -> torch.Tensor:
        """The starting mean: zero weights and zero genes (the original body)."""
        return torch.zeros(self.num_params, dtype=torch.float64)
