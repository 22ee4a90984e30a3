"""A TorchRL env that steps a population chunk of walkers in lockstep.

TorchRL's tensordict work costs a few hundred microseconds per ``env.step`` call whatever the
env, more than one Box2D step. One :class:`PopulationWalkerEnv` whose batch dimension is the
chunk of population members a worker evaluates shares that cost among all its walkers.

Each slot of the batch runs its own episode. A slot whose episode ended is *idle* (done, not
stepped, zero reward) until the caller resets it with a partial ``"_reset"`` mask, typically with
the next pending episode, so the batch stays full while episodes of very different lengths run
(see :func:`morph_rl.evaluation.rollout.rollout_episodes`).
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium.envs.box2d.bipedal_walker import MOTORS_TORQUE
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from morph_rl.envs.lidar import NUM_RAYS, BatchLidar
from morph_rl.envs.walker import EvolvableBipedalWalker
from morph_rl.morphology import LEGS, MorphologySpec
from morph_rl.task import ACTION_DIM, OBS_DIM, episode_limit

_STATE_DIM = OBS_DIM - NUM_RAYS  # the observation before the lidar fractions


class PopulationWalkerEnv(EnvBase):
    """``num_slots`` evolvable walkers as one batched TorchRL env.

    Args:
        num_slots: the batch size (walkers stepped together).
        terrain: ``"bipedal"`` or ``"hardcore"``.
        spec: the morphology spec of the bodies.
        max_episode_steps: time limit (``None``: the stock 1600 / 2000 steps).
        render_mode: passed to the walkers (``"rgb_array"`` for :meth:`render`).
        device: torch device of the tensordicts.

    Reset inputs (state spec): ``"episode_seed"`` (int64, per slot; without it the env draws
    seeds from the generator seeded by :meth:`set_seed`) and ``"member"`` (int64, the population
    member a slot is running, carried through for the policy). Bodies are handed over by
    :meth:`set_bodies` before a reset (the :class:`~morph_rl.envs.transforms.BodyParams`
    transform does this from a tensordict entry). Outputs: ``"observation"`` (24 floats, the
    stock walker's), ``"fell"`` (the step ended in the -100 fall penalty), reward, done flags.
    """

    _supports_set_state = True

    def __init__(
        self,
        num_slots: int,
        terrain: str = "bipedal",
        spec: MorphologySpec = LEGS,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if num_slots < 1:
            raise ValueError(f"num_slots={num_slots} must be >= 1")
        limit = episode_limit(terrain, max_episode_steps)
        super().__init__(device=device, batch_size=torch.Size([num_slots]))
        self.morphology = spec
        self.terrain = terrain
        self.max_episode_steps = int(limit)
        self.walkers = [
            EvolvableBipedalWalker(
                render_mode=render_mode, hardcore=terrain == "hardcore", spec=spec
            )
            for _ in range(num_slots)
        ]
        # all slots' lidar in one numpy computation (bit for bit Box2D's); a rendered walker
        # casts its own rays, which render() draws
        self._lidar = BatchLidar(num_slots) if render_mode is None else None
        self._obs = np.zeros((num_slots, OBS_DIM), dtype=np.float32)
        self._steps = np.zeros(num_slots, dtype=np.int64)
        self._active = np.zeros(num_slots, dtype=bool)
        self._seeds = np.zeros(num_slots, dtype=np.int64)
        self._members = np.zeros(num_slots, dtype=np.int64)
        self._pending_bodies: dict[int, np.ndarray] = {}
        self._rng = np.random.default_rng()
        self._make_specs(num_slots)

    def _make_specs(self, n: int) -> None:
        self.observation_spec = Composite(
            observation=Unbounded((n, OBS_DIM), dtype=torch.float32),
            fell=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (n, ACTION_DIM), dtype=torch.float32)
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
            options = None if body is None else {"body": body}
            self._obs[slot], _ = self.walkers[slot].reset(seed=seed, options=options)
            if self._lidar is not None:
                walker = self.walkers[slot]
                self._lidar.set_terrain(slot, walker.terrain_edges(), walker.terrain_polygons())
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

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.batch_size[0]
        actions = tensordict.get("action").numpy()
        reward = np.zeros(n, dtype=np.float32)
        terminated = ~self._active
        truncated = np.zeros(n, dtype=bool)
        fell = np.zeros(n, dtype=bool)
        # the action's motor commands for every slot at once (the walker's physics_step does
        # the same for one action)
        magnitude = np.clip(np.abs(actions), 0, 1)
        speeds = np.sign(actions).tolist()
        torques = (MOTORS_TORQUE * magnitude).tolist()
        costs = (0.00035 * MOTORS_TORQUE) * magnitude
        active = np.flatnonzero(self._active)
        own_lidar = (
            np.ones(n, dtype=bool) if self._lidar is None else ~self._lidar.covered
        ).tolist()
        batched, positions = [], []
        for slot in active.tolist():
            walker = self.walkers[slot]
            state, reward[slot], term = walker.step_prepared(
                speeds[slot], torques[slot], costs[slot], lidar=own_lidar[slot]
            )
            if own_lidar[slot]:
                self._obs[slot] = state
            else:
                self._obs[slot, :_STATE_DIM] = state
                batched.append(slot)
                positions.append(tuple(walker.hull.position))
            if term:
                terminated[slot] = True
                fell[slot] = walker.fell
        if batched:
            slots = np.array(batched)
            self._obs[slots, _STATE_DIM:] = self._lidar.fractions(slots, np.array(positions))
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
        """An ``rgb_array`` frame of one slot (walkers must be built with that render mode)."""
        return self.walkers[slot].render()

    def close(self, *, raise_if_closed: bool = True) -> None:
        for walker in self.walkers:
            walker.close()
        super().close(raise_if_closed=raise_if_closed)


def make_population_env(
    num_slots: int,
    *,
    terrain: str = "bipedal",
    spec: MorphologySpec = LEGS,
    augmentation=None,
    append_body_to_observation: bool = False,
    max_episode_steps: int | None = None,
    render_mode: str | None = None,
):
    """The population env with :class:`BodyParams` and :class:`AugmentReward` on top.

    Args:
        num_slots: walkers stepped together.
        terrain: ``"bipedal"`` or ``"hardcore"``.
        spec: the morphology spec; bodies come in as genes at ``"body_genes"``.
        augmentation: an :class:`~morph_rl.augmentations.Augmentation` (default: free).
        append_body_to_observation: extend the observation with the normalized body.
        max_episode_steps: time limit (``None``: stock).
        render_mode: walkers' render mode.
    """
    from torchrl.envs import Compose, TransformedEnv

    from morph_rl.augmentations import Augmentation
    from morph_rl.envs.transforms import AugmentReward, BodyParams

    base = PopulationWalkerEnv(
        num_slots, terrain, spec, max_episode_steps=max_episode_steps, render_mode=render_mode
    )
    transforms = Compose(
        BodyParams(spec, append_to_observation=append_body_to_observation),
        AugmentReward(augmentation or Augmentation(), spec),
    )
    return TransformedEnv(base, transforms)
