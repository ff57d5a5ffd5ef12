"""Evaluating a generation: λ × reps episodes, locally in one kernel call or in chunks over Dask (§7, §9).

`episode_fitness` is the unit of work on both paths: plain arguments in (the task's and the networks'
`to_dict` forms, genomes, the experiment seed and each episode's key path), fitness out. Per-episode
results do not depend on the batch they are in (§9), so any chunking gives the same numbers.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
import time
import uuid

import numpy as np

from hetswarm import interrupt
from hetswarm.errors import UserError
from hetswarm.evolve import measures as episode_measures
from hetswarm.evolve.dask_watch import CONNECT_S, DEFAULT_TIMEOUT, DaskLost, Watchdog
from hetswarm.evolve.keys import EPISODE_KEY
from hetswarm.model.controllers import Networks
from hetswarm.model.task import Task
from hetswarm.seeds import seed_sequence
from hetswarm.sim.batch import run_batch


def episode_keys(run: int, generation: int, popsize: int, reps: int) -> np.ndarray:
    """(λ·reps, 6) key paths (run, 3, generation, candidate, repetition), candidate-major (§7)."""
    cand, rep = np.divmod(np.arange(popsize * reps), reps)
    return np.column_stack(
        [
            np.full_like(cand, run),
            np.full_like(cand, EPISODE_KEY),
            np.full_like(cand, generation),
            cand,
            rep,
        ]
    ).astype(np.int64)


def batch_fitness(
    task: Task, networks: Networks, genomes: np.ndarray, seed: int, keys: np.ndarray, measures: tuple[str, ...] = ()
) -> np.ndarray:
    """Fitness (E,) of one episode per row of `genomes` (E, L), seeded by seed_sequence(seed, *keys[e]);
    with `measures` (hetswarm.evolve.measures), (E, 1 + M): fitness, then the named measures."""
    seeds = [seed_sequence(int(seed), *(int(k) for k in row)) for row in keys]
    result = run_batch(task, networks, genomes, seeds)
    if not measures:
        return result.fitness
    return np.column_stack([result.fitness, episode_measures.of(result, measures)])


def episode_fitness(
    task: dict, networks: dict, genomes: np.ndarray, seed: int, keys: np.ndarray, measures: tuple[str, ...] = ()
) -> np.ndarray:
    """`batch_fitness` from the task's and the networks' `to_dict` forms: what a Dask worker runs."""
    return batch_fitness(Task.from_dict(task), Networks.from_dict(networks), genomes, seed, keys, tuple(measures))


class LocalEvaluator:
    """The whole generation in one `run_batch` call; numba threads use the cores."""

    name = "local numba threads"

    def evaluate(
        self,
        task: Task,
        networks: Networks,
        genomes: np.ndarray,
        seed: int,
        keys: np.ndarray,
        label: str,
        measures: tuple[str, ...] = (),
    ) -> np.ndarray:
        return batch_fitness(task, networks, genomes, seed, keys, measures)

    def close(self) -> None:
        pass


WAIT_S = 0.2  # seconds between looks at the interrupt flag and the watchdog while Dask works
CLOSE_S = 5.0  # seconds closing the client may take (a lost scheduler is not waited for longer)


class DaskEvaluator:
    """Chunks of a generation mapped over a `distributed` cluster; a lost chunk is retried elsewhere.

    A cluster that fails for good (scheduler gone, no worker for `timeout` seconds, a chunk whose
    workers all died) raises `DaskLost` (hetswarm.evolve.dask_watch); `notify` gets the lines that
    say it is waiting for a worker.
    """

    name = "dask"

    def __init__(self, client, cluster=None, retries: int = 3, timeout: float = DEFAULT_TIMEOUT, notify=None):
        self.client, self.cluster, self.retries = client, cluster, retries
        address = getattr(client.scheduler, "address", "?")
        threads = client.nthreads()
        self.name = f"Dask scheduler {address} ({len(threads)} workers)"
        self.token = uuid.uuid4().hex[:12]  # keys unique to this evolve call, per run and generation
        self.notify = notify if notify is not None else _to_stderr
        self.watch = Watchdog(client, address, timeout, lambda line: self.notify(line), sum(threads.values()))

    def n_chunks(self, episodes: int) -> int:
        # two chunks per worker thread: balances load and bounds the work a dead worker loses; the
        # watchdog's count, so that no call here can hang on a scheduler that stopped answering
        return max(1, min(episodes, 2 * self.watch.threads))

    def evaluate(
        self,
        task: Task,
        networks: Networks,
        genomes: np.ndarray,
        seed: int,
        keys: np.ndarray,
        label: str,
        measures: tuple[str, ...] = (),
    ) -> np.ndarray:
        try:
            self.watch.check()  # a cluster lost between generations: no submission to a closed client
            return self._evaluate(task, networks, genomes, seed, keys, label, measures)
        except interrupt.Interrupted:
            raise
        except (Exception, asyncio.CancelledError) as exc:
            lost = self.watch.explain(exc)  # the cluster's failure is one line; anything else is ours
            if lost is None:
                raise
            raise lost from None

    def _evaluate(self, task, networks, genomes, seed, keys, label, measures) -> np.ndarray:
        from distributed import wait

        task, networks = task.to_dict(), networks.to_dict()  # plain values travel; files are read where they run
        parts = np.array_split(np.arange(len(genomes)), self.n_chunks(len(genomes)))
        futures = [
            self.client.submit(
                episode_fitness,
                task,
                networks,
                genomes[idx],
                int(seed),
                keys[idx],
                tuple(measures),
                key=f"hetswarm-{self.token}-{label}-chunk{i}",
                pure=False,
                retries=self.retries,
            )
            for i, idx in enumerate(parts)
        ]
        try:
            while not all(f.done() for f in futures):  # poll, so that Ctrl-C and a lost cluster are seen within WAIT_S
                interrupt.check()
                self.watch.check()
                try:
                    wait(futures, timeout=WAIT_S)
                except TimeoutError:
                    pass
            return np.concatenate(self.client.gather(futures))
        except interrupt.Interrupted:
            with contextlib.suppress(Exception):  # a cluster that is gone has nothing left to cancel
                self.client.cancel(futures)
            raise

    def close(self) -> None:
        self.watch.close()
        try:
            self.client.close(timeout=CLOSE_S)
            if self.cluster is not None:
                self.cluster.close()
        except (Exception, asyncio.CancelledError):
            if self.watch.lost is None:
                raise  # closing a healthy cluster should not fail
            # a lost scheduler cannot be told goodbye; the DaskLost line says what happened


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def parse_dask(spec: str) -> tuple[str, int | str]:
    """'local:N' → ('local', N); anything else → ('address', spec)."""
    spec = spec.strip()
    if spec == "local" or spec.startswith("local:"):
        count = spec.partition(":")[2] or str(os.cpu_count() or 1)
        if not count.isdigit() or int(count) < 1:
            raise UserError(f"--dask local:N needs a positive number of workers, got {spec!r}")
        return "local", int(count)
    if not spec:
        raise UserError("--dask needs a scheduler address (tcp://HOST:PORT) or local:N")
    return "address", spec


def make_evaluator(dask: str | None, timeout: float = DEFAULT_TIMEOUT):
    """LocalEvaluator, or a DaskEvaluator on a new LocalCluster ('local:N') or a running scheduler.

    `timeout` (--dask-timeout): the longest wait without a worker; the scheduler has CONNECT_S
    seconds (or `timeout`, if shorter) to answer at the start, so that a mistyped address fails fast.
    """
    if dask is None:
        return LocalEvaluator()
    kind, value = parse_dask(dask)
    import logging

    from distributed import Client, LocalCluster

    if kind == "local":
        # one numba thread per worker process unless the cores allow more (no oversubscription)
        threads = str(max(1, (os.cpu_count() or 1) // value))
        cluster = LocalCluster(  # loopback only: nothing outside this machine can reach it
            n_workers=value,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
            silence_logs=logging.ERROR,
            env={"NUMBA_NUM_THREADS": threads},
            preload=["hetswarm.evolve.dask_worker"],
        )
        return DaskEvaluator(Client(cluster), cluster, timeout=timeout)
    started = time.monotonic()
    connect = min(timeout, CONNECT_S)
    try:
        client = Client(value, timeout=f"{connect}s")
    except (OSError, TimeoutError, ValueError) as exc:
        waited = time.monotonic() - started
        raise UserError(
            f"cannot reach Dask scheduler at {value!r} (gave up after {waited:.0f} s: {type(exc).__name__})"
        ) from None
    try:
        return DaskEvaluator(client, timeout=timeout)
    except (OSError, TimeoutError, asyncio.CancelledError):  # gone between the handshake and the first question
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_S)
        raise DaskLost(f"lost the connection to the Dask scheduler at {value}") from None
