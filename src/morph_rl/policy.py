"""The controller: the seed's MLP, as flat weights, for one member or a whole population chunk.

Flat weight layout (estool's): for each layer, the ``(in, out)`` weight matrix row-major, then
its bias. The default 24 -> 40 -> 40 -> 4 tanh network has 2804 weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

Activation = Literal["tanh", "relu", "elu", "identity"]
_TORCH_ACTIVATIONS = {
    "tanh": torch.tanh,
    "relu": torch.relu,
    "elu": torch.nn.functional.elu,
    "identity": lambda x: x,
}
_NUMPY_ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "identity": lambda x: x,
}


@dataclass(frozen=True)
class MLPSpec:
    """Sizes and activations of the policy network.

    Args:
        obs_dim: observation size (24 for the walker, plus the body size when body-conditioned).
        action_dim: action size (4).
        hidden: hidden layer sizes (the seed: ``(40, 40)``).
        activation: hidden activation.
        output_activation: output activation (``tanh`` keeps actions in [-1, 1]).
    """

    obs_dim: int = 24
    action_dim: int = 4
    hidden: tuple[int, ...] = field(default=(40, 40))
    activation: Activation = "tanh"
    output_activation: Activation = "tanh"

    def __post_init__(self) -> None:
        if any(int(s) != s or s < 1 for s in self.hidden):
            raise ValueError(f"hidden={list(self.hidden)}; expected layer sizes >= 1")
        if any(int(s) != s or s < 1 for s in (self.obs_dim, self.action_dim)):
            raise ValueError(
                f"obs_dim={self.obs_dim}, action_dim={self.action_dim} must be integers >= 1"
            )
        for key in ("activation", "output_activation"):
            name = getattr(self, key)
            if name not in _TORCH_ACTIVATIONS:
                raise ValueError(f"{key}={name!r}; expected one of {sorted(_TORCH_ACTIVATIONS)}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @property
    def layer_shapes(self) -> list[tuple[int, int]]:
        sizes = [self.obs_dim, *self.hidden, self.action_dim]
        return list(zip(sizes[:-1], sizes[1:], strict=True))

    @property
    def num_params(self) -> int:
        return sum(i * o + o for i, o in self.layer_shapes)

    def param_names(self) -> list[tuple[str, tuple[int, ...]]]:
        """``(name, shape)`` of each tensor in the flat layout."""
        names = []
        for k, (i, o) in enumerate(self.layer_shapes):
            names += [(f"layer{k}.weight", (i, o)), (f"layer{k}.bias", (o,))]
        return names

    def unflatten(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``[(W, b), ...]`` with a leading batch dim kept: ``(..., P) -> (..., in, out), (..., out)``."""
        if flat.shape[-1] != self.num_params:
            raise ValueError(
                f"policy weights have {flat.shape[-1]} values; the MLP {self.layer_shapes} "
                f"needs {self.num_params}"
            )
        lead = flat.shape[:-1]
        layers, offset = [], 0
        for i, o in self.layer_shapes:
            w = flat[..., offset : offset + i * o].reshape(*lead, i, o)
            offset += i * o
            b = flat[..., offset : offset + o]
            offset += o
            layers.append((w, b))
        return layers


class PopulationMLP(nn.Module):
    """One MLP per population member, evaluated for a batch of slots in one batched operation.

    Args:
        spec: the network's sizes.
        weights: ``(num_members, spec.num_params)`` flat weights, one row per member.

    ``forward(observation, member)`` takes the slots' observations ``(K, obs_dim)`` and the
    member each slot runs ``(K,)`` and returns actions ``(K, action_dim)``. Each slot's action
    depends only on its own member's weights and observation (bit for bit, whatever ``K``).
    """

    def __init__(self, spec: MLPSpec, weights: torch.Tensor) -> None:
        super().__init__()
        self.spec = spec
        weights = torch.as_tensor(weights, dtype=torch.float32)
        if weights.ndim != 2:
            raise ValueError(
                f"weights must be (num_members, num_params), got {tuple(weights.shape)}"
            )
        for k, (w, b) in enumerate(spec.unflatten(weights)):
            self.register_buffer(f"w{k}", w.contiguous())
            self.register_buffer(f"b{k}", b.contiguous())
        self._act = _TORCH_ACTIVATIONS[spec.activation]
        self._out_act = _TORCH_ACTIVATIONS[spec.output_activation]
        self.num_layers = len(spec.layer_shapes)

    @property
    def num_members(self) -> int:
        return self.w0.shape[0]

    def forward(self, observation: torch.Tensor, member: torch.Tensor) -> torch.Tensor:
        h = observation.to(torch.float32)
        last = self.num_layers - 1
        for k, (w, b) in enumerate(self._slot_weights(member)):
            h = torch.baddbmm(b, h.unsqueeze(1), w).squeeze(1)
            h = self._out_act(h) if k == last else self._act(h)
        return h

    def _slot_weights(self, member: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        # Gathering every layer's weights per slot costs more than the matmuls; slots change
        # member only when an episode ends, so keep the gathered copy until they do.
        cached = getattr(self, "_cache", None)
        if (
            cached is not None
            and cached[0].shape == member.shape
            and torch.equal(cached[0], member)
        ):
            return cached[1]
        layers = [
            (getattr(self, f"w{k}")[member], getattr(self, f"b{k}")[member].unsqueeze(1))
            for k in range(self.num_layers)
        ]
        self._cache = (member.clone(), layers)
        return layers


class PopulationPolicy(TensorDictModule):
    """A :class:`PopulationMLP` as a ``TensorDictModule`` over the population env's tensordicts.

    Reads ``observation_key`` and ``member_key``, writes ``action_key``. Its forward skips the
    generic ``TensorDictModule`` dispatch (about 100 us a call, as much as the MLP itself):
    this runs once per env step of the hot loop.
    """

    def __init__(
        self,
        module: PopulationMLP,
        observation_key: NestedKey = "observation",
        member_key: NestedKey = "member",
        action_key: NestedKey = "action",
    ) -> None:
        super().__init__(module, in_keys=[observation_key, member_key], out_keys=[action_key])

    def forward(self, tensordict: TensorDictBase, *args, **kwargs) -> TensorDictBase:
        observation_key, member_key = self.in_keys
        action = self.module(tensordict.get(observation_key), tensordict.get(member_key))
        tensordict.set(self.out_keys[0], action)
        return tensordict


def make_population_policy(
    spec: MLPSpec,
    weights: torch.Tensor,
    observation_key: NestedKey = "observation",
    member_key: NestedKey = "member",
    action_key: NestedKey = "action",
) -> PopulationPolicy:
    """The population policy of ``weights`` (``(num_members, spec.num_params)``)."""
    return PopulationPolicy(PopulationMLP(spec, weights), observation_key, member_key, action_key)


class NumpyMLP:
    """One member's MLP in numpy, for plain gymnasium loops (benchmarks, single-env rendering)."""

    def __init__(self, spec: MLPSpec, weights: np.ndarray | Sequence[float]) -> None:
        flat = torch.as_tensor(np.asarray(weights, dtype=np.float64))
        self.layers = [(w.numpy(), b.numpy()) for w, b in spec.unflatten(flat)]
        self._act = _NUMPY_ACTIVATIONS[spec.activation]
        self._out_act = _NUMPY_ACTIVATIONS[spec.output_activation]

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        h = np.asarray(observation, dtype=np.float64)
        last = len(self.layers) - 1
        for k, (w, b) in enumerate(self.layers):
            h = h @ w + b
            h = self._out_act(h) if k == last else self._act(h)
        return h
