"""The slots of a population env: what the walker's env and the gymnasium robots' env share.

TorchRL's tensordict work costs a few hundred microseconds per ``env.step`` call whatever the
env, more than one simulator step. One env whose batch dimension is the chunk of population
members a worker evaluates shares that cost among all its episodes.

Each slot of the batch runs its own episode. A slot whose episode ended is *idle* (done, not
stepped, zero reward) until the caller resets it with a partial ``"_reset"`` mask, typically with
the next pending episode, so the batch stays full while episodes of very different lengths run
(see :func:`morph_rl.evaluation.rollout.rollout_episodes`).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from morph_rl.morphology import MorphologySpec


class PopulationEnvBase(EnvBase):
    """What every population env shares: ``num_slots`` slots, each running its own episode of
    one population member with its own seed and body, idle once its episode ends.

    Subclasses build the slots' simulators (one gymnasium env per slot, in :attr:`slot_envs`),
    reset one slot (:meth:`_reset_slot`) and step the running ones (``_step``, ending with
    :meth:`_step_output`).

    Args:
        num_slots: the batch size (episodes stepped together).
        spec: the morphology spec of the bodies.
        obs_dim: the observation's size.
        action_dim: the action's size.
        max_episode_steps: the time limit (already resolved to a number).
        device: torch device of the tensordicts.
    """

    _supports_set_state = True

    def __init__(
        self,
        num_slots: int,
        spec: MorphologySpec,
        obs_dim: int,
        action_dim: int,
        max_episode_steps: int,
        device: str | torch.device = "cpu",
    ) -> None:
        if num_slots < 1:
            raise ValueError(f"num_slots={num_slots} must be >= 1")
        super().__init__(device=device, batch_size=torch.Size([num_slots]))
        self.morphology = spec
        self.max_episode_steps = int(max_episode_steps)
        self._obs = np.zeros((num_slots, obs_dim), dtype=np.float32)
        self._steps = np.zeros(num_slots, dtype=np.int64)
        self._active = np.zeros(num_slots, dtype=bool)
        self._seeds = np.zeros(num_slots, dtype=np.int64)
        self._members = np.zeros(num_slots, dtype=np.int64)
        self._pending_bodies: dict[int, np.ndarray] = {}
        self._rng = np.random.default_rng()
        self.slot_envs: list = []
        self._make_specs(num_slots, obs_dim, action_dim)

    def _make_specs(self, n: int, obs_dim: int, action_dim: int) -> None:
        self.observation_spec = Composite(
            observation=Unbounded((n, obs_dim), dtype=torch.float32),
            fell=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (n, action_dim), dtype=torch.float32)
        self.reward_spec = Unbounded((n, 1), dtype=torch.float32)
        self.full_done_spec = Composite(
            done=Categorical(2, (n, 1), dtype=torch.bool),
            terminated=Categorical(2, (n, 1), dtype=torch.bool),
            truncated=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )
        self.state_spec = Composite(
            episode_seed=Unbounded((n,), dtype=torch.int64),
            member=Unbounded((n,), dtype=torch.int64),
            shape=(n,),
        )

    # -- body hand-over ---------------------------------------------------------------------------
    def set_bodies(self, slots: np.ndarray, bodies: np.ndarray) -> None:
        """Bodies (physical units, spec order) for the next reset of ``slots``."""
        bodies = self.morphology.validate(bodies).reshape(len(slots), self.morphology.dim)
        for slot, body in zip(np.asarray(slots).tolist(), bodies, strict=True):
            self._pending_bodies[slot] = body

    def stop_slots(self, slots: np.ndarray) -> None:
        """End the episodes of ``slots`` now: they are idle (done, not stepped) until reset.
        For a caller's own time limit, e.g. shorter training episodes."""
        self._active[np.asarray(slots, dtype=np.int64)] = False

    # -- TorchRL hooks ----------------------------------------------------------------------------
    def _reset_slot(self, slot: int, seed: int, options: dict | None) -> None:
        """Start ``slot``'s episode: reset its simulator and write its first observation."""
        raise NotImplementedError

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        slots = np.arange(n)
        if tensordict is not None and "_reset" in tensordict.keys():
            slots = np.flatnonzero(tensordict.get("_reset").reshape(n).numpy())
        # an idle slot runs no episode, hence no member (a stale index from an earlier, larger
        # population would point past the policy's weights)
        self._members[~self._active] = 0
        seeds = members = None
        if tensordict is not None:
            keys = tensordict.keys()
            if "episode_seed" in keys:
                seeds = tensordict.get("episode_seed").reshape(n).numpy()
            if "member" in keys:
                members = tensordict.get("member").reshape(n).numpy()
        for slot in slots.tolist():
            seed = int(seeds[slot]) if seeds is not None else int(self._rng.integers(2**31))
            self._seeds[slot] = seed
            self._members[slot] = members[slot] if members is not None else slot
            body = self._pending_bodies.pop(slot, None)
            self._reset_slot(slot, seed, None if body is None else {"body": body})
            self._steps[slot] = 0
            self._active[slot] = True
        done = torch.from_numpy(~self._active).reshape(n, 1)
        return TensorDict(
            {
                "observation": torch.from_numpy(self._obs.copy()),
                "fell": torch.zeros(n, 1, dtype=torch.bool),
                "done": done,
                "terminated": done.clone(),
                "truncated": torch.zeros(n, 1, dtype=torch.bool),
                "episode_seed": torch.from_numpy(self._seeds.copy()),
                "member": torch.from_numpy(self._members.copy()),
            },
            batch_size=self.batch_size,
        )

    def _step_arrays(self, tensordict: TensorDictBase):
        """``(actions, reward, terminated, fell)`` a step fills in: the slots' actions, and
        zero rewards, ``terminated`` set for the idle slots, no falls."""
        n = self.batch_size[0]
        terminated = ~self._active
        return (
            tensordict.get("action").numpy(),
            np.zeros(n, dtype=np.float32),
            terminated,
            np.zeros(n, dtype=bool),
        )

    def _step_output(
        self, active: np.ndarray, reward: np.ndarray, terminated: np.ndarray, fell: np.ndarray
    ) -> TensorDictBase:
        """Count the step of the ``active`` slots, end the episodes that terminated or reached
        the time limit, and return the step's tensordict (``terminated`` is ``True`` for idle
        slots too)."""
        n = self.batch_size[0]
        truncated = np.zeros(n, dtype=bool)
        self._steps[active] += 1
        truncated[active] = (self._steps[active] >= self.max_episode_steps) & ~terminated[active]
        done = terminated | truncated
        self._active &= ~done
        # _new_unsafe: the entries are built here with the right shapes; skipping the
        # constructor's per-entry validation saves tens of microseconds per step
        return TensorDict._new_unsafe(
            {
                "observation": torch.from_numpy(self._obs.copy()),
                "reward": torch.from_numpy(reward).reshape(n, 1),
                "fell": torch.from_numpy(fell).reshape(n, 1),
                "done": torch.from_numpy(done).reshape(n, 1),
                "terminated": torch.from_numpy(terminated).reshape(n, 1),
                "truncated": torch.from_numpy(truncated).reshape(n, 1),
                "member": torch.from_numpy(self._members.copy()),
            },
            batch_size=self.batch_size,
        )

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    def render_slot(self, slot: int = 0) -> np.ndarray:
        """An ``rgb_array`` frame of one slot (its env must be built with that render mode)."""
        return self.slot_envs[slot].render()

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in self.slot_envs:
            env.close()
        super().close(raise_if_closed=raise_if_closed)
