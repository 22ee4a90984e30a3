"""The local back-end: persistent worker processes on this machine's cores.

Each worker is a process (``forkserver`` by default, so a replacement starts in milliseconds
from a server that has already imported torch and TorchRL) running :func:`_worker_main`: one
torch thread, its envs built once from the rollout config and kept between generations. The
population is cut into contiguous chunks handed to idle workers; each reply is placed back at
its chunk's rows.

Faults: a worker that dies (or overruns ``chunk_timeout_s`` and is killed) is replaced by a new
process and its chunk goes back to the front of the queue; results are the same as an
undisturbed run because an episode depends only on its genome and seed. A chunk that has lost
its worker more than ``max_retries`` times raises :class:`RuntimeError`. A Python exception in
a worker is a bug, not a fault: it is raised at once with the worker's traceback.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import signal
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any, Literal

import numpy as np

from morph_rl.evaluation.base import (
    Evaluator,
    RolloutWorker,
    assemble,
    chunk_queue,
    retry_chunk,
)
from morph_rl.evaluation.rollout import EpisodeResults, RewardShaping, RolloutConfig

log = logging.getLogger(__name__)

__all__ = ["LocalEvaluator", "StartMethod"]

StartMethod = Literal["forkserver", "spawn"]


def _worker_main(conn: Connection) -> None:
    """A worker process: score chunks sent over ``conn`` until told to stop or orphaned."""
    # Ctrl-C reaches the whole process group; the parent decides what to do with its workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import torch

    torch.set_num_threads(1)
    worker = RolloutWorker()
    conn.send(("ready", os.getpid()))
    try:
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                break
            if message[0] == "close":
                break
            _, task, blob, genomes, seeds, shaping = message
            try:
                reply = ("ok", task, worker.evaluate(blob, genomes, seeds, shaping))
            except Exception:
                reply = ("error", task, traceback.format_exc())
            conn.send(reply)
    finally:
        worker.close()


@dataclass
class _Worker:
    process: Any  # a multiprocessing Process of the evaluator's context
    conn: Connection
    ready: bool = False
    task: tuple[int, int] | None = None  # (generation, chunk) being evaluated
    dispatched_at: float = 0.0
    startup_failures: int = 0
    pid: int | None = field(default=None)


class LocalEvaluator(Evaluator):
    """Evaluates population chunks in persistent worker processes.

    Args:
        config: the rollout config.
        num_workers: worker processes (typically the number of usable cores).
        chunks_per_worker: the population is cut into ``num_workers * chunks_per_worker``
            contiguous chunks (at most ``P``); more chunks balance uneven episode lengths
            better, fewer keep each worker's env batch fuller.
        max_retries: times a chunk is re-run after losing its worker before giving up.
        chunk_timeout_s: a chunk running longer is treated as a hung worker (killed and
            re-run); ``None``: no limit.
        start_method: ``"forkserver"`` (fast replacements) or ``"spawn"``.
    """

    def __init__(
        self,
        config: RolloutConfig,
        num_workers: int,
        *,
        chunks_per_worker: int = 1,
        max_retries: int = 3,
        chunk_timeout_s: float | None = None,
        start_method: StartMethod = "forkserver",
    ) -> None:
        super().__init__(config)
        if start_method not in ("forkserver", "spawn"):
            raise ValueError(f"start_method={start_method!r}; expected 'forkserver' or 'spawn'")
        self._ctx = mp.get_context(start_method)
        if start_method == "forkserver":
            # imported once by the fork server, so every worker starts with torch and TorchRL
            self._ctx.set_forkserver_preload([__name__])
        self._num_workers = num_workers
        self._chunks_per_worker = chunks_per_worker
        self._max_retries = max_retries
        self._chunk_timeout_s = chunk_timeout_s
        self._generation = 0
        # test hook, called after a chunk is sent: (worker index, worker pid, chunk index)
        self._on_dispatch: Callable[[int, int, int], None] | None = None
        self._workers: list[_Worker] = [self._start_worker() for _ in range(num_workers)]

    @property
    def num_workers(self) -> int:
        return self._num_workers

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the current workers (waits for workers still starting)."""
        for i in range(self._num_workers):
            while not self._workers[i].ready:
                self._poll_startup(i)
        return [w.pid for w in self._workers]

    # -- worker management ------------------------------------------------------------------------
    def _start_worker(self, startup_failures: int = 0) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(
            target=_worker_main, args=(child,), daemon=True, name="morph_rl-eval"
        )
        process.start()
        child.close()
        return _Worker(process, parent, startup_failures=startup_failures)

    def _poll_startup(self, i: int) -> None:
        """Block until worker ``i`` is ready or has been replaced (used outside evaluate)."""
        w = self._workers[i]
        wait([w.conn, w.process.sentinel])
        self._receive(i, generation=-1, parts={}, pending=deque(), attempts=[], rows=[])

    def _replace(
        self, i: int, reason: str, gen: int, pending: deque, attempts: list[int], rows: list[slice]
    ) -> None:
        """Worker ``i`` is gone: start a new one and put its chunk back in the queue."""
        w = self._workers[i]
        w.process.join(timeout=1.0)
        exitcode = w.process.exitcode
        w.conn.close()
        failures = 0 if w.ready else w.startup_failures + 1
        self._workers[i] = self._start_worker(failures)
        if w.task is not None and w.task[0] == gen:
            lost = f"worker {i} (pid {w.pid}, {reason}, exit code {exitcode})"
            retry_chunk(w.task[1], rows, attempts, pending, self._max_retries, lost)
        elif not w.ready:
            if failures > self._max_retries:
                raise RuntimeError(
                    f"worker {i} failed to start {failures} times in a row (exit code "
                    f"{exitcode}); giving up after max_retries={self._max_retries}"
                )
            log.warning(
                "worker %d %s while starting (exit code %s); starting another", i, reason, exitcode
            )
        else:
            log.warning(
                "worker %d (pid %s) %s between chunks (exit code %s); replaced",
                i,
                w.pid,
                reason,
                exitcode,
            )

    def _receive(
        self,
        i: int,
        generation: int,
        parts: dict[int, EpisodeResults],
        pending: deque,
        attempts: list[int],
        rows: list[slice],
    ) -> None:
        """Read everything worker ``i`` has sent; replace it if it has died."""
        w = self._workers[i]
        try:
            while w.conn.poll():
                message = w.conn.recv()
                kind = message[0]
                if kind == "ready":
                    w.ready, w.pid, w.startup_failures = True, message[1], 0
                    continue
                task, payload = message[1], message[2]
                if task != w.task:
                    continue  # cannot happen: a worker runs one task at a time
                w.task = None
                if task[0] != generation:
                    continue  # a chunk of an interrupted generation
                if kind == "error":
                    chunk_rows = rows[task[1]]
                    raise RuntimeError(
                        f"worker {i} (pid {w.pid}) failed on chunk {task[1]} (members "
                        f"{chunk_rows.start}..{chunk_rows.stop - 1}):\n{payload}"
                    )
                parts[task[1]] = payload
        except (EOFError, OSError):
            self._replace(i, "died", generation, pending, attempts, rows)
            return
        if not w.process.is_alive():
            self._replace(i, "died", generation, pending, attempts, rows)

    # -- evaluation -------------------------------------------------------------------------------
    def _evaluate(
        self, genomes: np.ndarray, seeds: np.ndarray, shaping: RewardShaping | None
    ) -> EpisodeResults:
        self._generation += 1
        gen = self._generation
        rows, pending, attempts, parts = chunk_queue(
            len(genomes), self._num_workers * self._chunks_per_worker
        )
        while len(parts) < len(rows):
            for i in range(self._num_workers):
                w = self._workers[i]
                if not pending or not w.ready or w.task is not None:
                    continue
                chunk = pending.popleft()
                w.task, w.dispatched_at = (gen, chunk), time.monotonic()
                r = rows[chunk]
                try:
                    w.conn.send(("eval", w.task, self._config_blob, genomes[r], seeds[r], shaping))
                except OSError:
                    self._replace(i, "died", gen, pending, attempts, rows)
                    continue
                if self._on_dispatch is not None:
                    self._on_dispatch(i, w.pid, chunk)
            waitables = {}
            for i, w in enumerate(self._workers):
                waitables[w.conn] = waitables[w.process.sentinel] = i
            for obj in wait(list(waitables), timeout=self._wait_timeout()):
                i = waitables[obj]
                if self._workers[i].conn is obj or self._workers[i].process.sentinel is obj:
                    self._receive(i, gen, parts, pending, attempts, rows)
            self._kill_overdue()
        return assemble(len(genomes), seeds.shape[1], parts, rows)

    def _wait_timeout(self) -> float | None:
        if self._chunk_timeout_s is None:
            return None
        busy = [
            w.dispatched_at
            for w in self._workers
            if w.task is not None and np.isfinite(w.dispatched_at)
        ]
        if not busy:
            return None
        return max(0.0, min(busy) + self._chunk_timeout_s - time.monotonic()) + 0.01

    def _kill_overdue(self) -> None:
        """Kill workers whose chunk overran ``chunk_timeout_s``; the next wait sees them die."""
        if self._chunk_timeout_s is None:
            return
        now = time.monotonic()
        for i, w in enumerate(self._workers):
            if w.task is not None and now - w.dispatched_at > self._chunk_timeout_s:
                log.warning(
                    "worker %d (pid %s) exceeded chunk_timeout_s=%s; killing it",
                    i,
                    w.pid,
                    self._chunk_timeout_s,
                )
                w.process.kill()
                w.dispatched_at = float("inf")

    def close(self) -> None:
        if self._closed:
            return
        super().close()
        for w in self._workers:
            with contextlib.suppress(OSError):
                w.conn.send(("close",))
        deadline = time.monotonic() + 5.0
        for w in self._workers:
            w.process.join(timeout=max(0.0, deadline - time.monotonic()))
            if w.process.is_alive():
                w.process.kill()
                w.process.join(timeout=1.0)
            w.conn.close()
