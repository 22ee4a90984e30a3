"""Choosing a population-evaluation back-end: :func:`make_evaluator`.

* ``"serial"``: in this process, one persistent env (:class:`SerialEvaluator`);
* ``"local"``: persistent worker processes on this machine's cores (:class:`LocalEvaluator`),
  the default;
* ``"ray"``: Ray actors on a cluster or on a Ray started here (:class:`RayEvaluator`).

All give the same results bit for bit for the same genomes and seeds, whatever the number of
workers (see :mod:`morph_rl.evaluation.base`).
"""

from __future__ import annotations

import os
from typing import Any, Literal

from morph_rl.evaluation.base import Evaluator
from morph_rl.evaluation.local import LocalEvaluator, StartMethod
from morph_rl.evaluation.ray_backend import RayEvaluator
from morph_rl.evaluation.rollout import RolloutSpec
from morph_rl.evaluation.serial import SerialEvaluator

__all__ = [
    "BACKENDS",
    "Backend",
    "Evaluator",
    "LocalEvaluator",
    "RayEvaluator",
    "SerialEvaluator",
    "check_options",
    "local_cores",
    "make_evaluator",
]

Backend = Literal["serial", "local", "ray"]
BACKENDS: tuple[Backend, ...] = ("serial", "local", "ray")


def local_cores() -> int:
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0))


def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}={value!r} must be an integer >= {minimum}")


def check_options(
    backend: Backend, num_workers: int | None = None, ray_address: str | None = None
) -> None:
    """Check the back-end and where it runs (the arguments a run's config sets) without
    starting it; :func:`make_evaluator` checks them here too.

    Raises:
        ValueError: an unknown back-end or an argument out of range, named in the message.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}; expected one of {list(BACKENDS)}")
    if num_workers is not None:
        _check_int("num_workers", num_workers, 1)
    if backend == "serial" and num_workers not in (None, 1):
        raise ValueError(f"num_workers={num_workers} with backend 'serial'; it has one worker")
    if ray_address is not None and backend != "ray":
        raise ValueError(
            f"ray_address={ray_address!r} is only used by backend 'ray', not {backend!r}"
        )


def make_evaluator(
    backend: Backend,
    config: RolloutSpec,
    *,
    num_workers: int | None = None,
    ray_address: str | None = None,
    chunks_per_worker: int = 1,
    max_retries: int = 3,
    chunk_timeout_s: float | None = None,
    start_method: StartMethod = "forkserver",
    ray_init_kwargs: dict[str, Any] | None = None,
    ray_connect_timeout_s: float = 30.0,
) -> Evaluator:
    """Build the evaluator of ``backend`` for ``config``.

    Args:
        backend: ``"serial"``, ``"local"`` or ``"ray"``.
        config: the rollout spec every worker builds its env and policy from.
        num_workers: parallel workers (processes or actors). ``None``: every core this process
            may use (``len(os.sched_getaffinity(0))``); for ``"ray"`` with ``ray_address`` or an
            already initialized Ray, every CPU of the cluster. Must be 1 (or ``None``) for
            ``"serial"``.
        ray_address: an existing Ray cluster (``ray.init(address=...)``); only for ``"ray"``.
        chunks_per_worker: ``"ray"`` only: chunks per actor per generation (the population is
            cut into ``num_workers * chunks_per_worker`` contiguous chunks, at most one per
            member). The ``"local"`` workers share the episodes out as they go instead.
        max_retries: ``"local"``: workers a generation may lose (their episodes are re-run);
            ``"ray"``: re-runs of a chunk whose actor died; then ``RuntimeError``.
        chunk_timeout_s: a worker busy with one generation (``"local"``) or one chunk
            (``"ray"``) longer than this is treated as hung: killed and its episodes re-run
            (``None``: no limit).
        start_method: multiprocessing start method of the ``"local"`` workers.
        ray_init_kwargs: extra ``ray.init`` keyword arguments (``"ray"``, when it calls it).
        ray_connect_timeout_s: ``"ray"`` with ``ray_address``: give up (``ConnectionError``
            naming the address) when no cluster answers within this many seconds.

    Returns:
        The evaluator; close it (or use it as a context manager) when done.

    Raises:
        ValueError: an unknown back-end or an argument out of range, named in the message.
        ConnectionError: ``"ray"``: no cluster answered at ``ray_address`` in time.
    """
    check_options(backend, num_workers, ray_address)
    _check_int("chunks_per_worker", chunks_per_worker, 1)
    if chunks_per_worker != 1 and backend != "ray":
        raise ValueError(
            f"chunks_per_worker={chunks_per_worker} is only used by backend 'ray', not {backend!r}"
        )
    _check_int("max_retries", max_retries, 0)
    if chunk_timeout_s is not None and not chunk_timeout_s > 0:
        raise ValueError(f"chunk_timeout_s={chunk_timeout_s!r} must be > 0 or None")
    if not ray_connect_timeout_s > 0:
        raise ValueError(f"ray_connect_timeout_s={ray_connect_timeout_s!r} must be > 0")
    if ray_init_kwargs is not None and backend != "ray":
        raise ValueError(f"ray_init_kwargs is only used by backend 'ray', not {backend!r}")
    if start_method not in ("forkserver", "spawn"):
        raise ValueError(f"start_method={start_method!r}; expected 'forkserver' or 'spawn'")
    if not isinstance(config, RolloutSpec):
        raise ValueError(f"config must be a RolloutSpec, got {type(config).__name__}")
    if backend == "serial":
        return SerialEvaluator(config)
    if backend == "local":
        return LocalEvaluator(
            config,
            num_workers if num_workers is not None else local_cores(),
            max_retries=max_retries,
            chunk_timeout_s=chunk_timeout_s,
            start_method=start_method,
        )
    return RayEvaluator(
        config,
        num_workers,
        address=ray_address,
        chunks_per_worker=chunks_per_worker,
        max_retries=max_retries,
        chunk_timeout_s=chunk_timeout_s,
        init_kwargs=ray_init_kwargs,
        connect_timeout_s=ray_connect_timeout_s,
    )
