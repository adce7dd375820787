"""Run jobs over worker processes, results in completion order: a local ``spawn`` pool or Ray.

:func:`run_unordered` maps a module-level function over jobs. Without a Ray address it uses a
``spawn`` multiprocessing pool (``workers == 1``: in this process); with one it starts
``workers`` long-lived Ray actors, one process each, on a fresh local Ray instance
(``"local"``) or a running cluster (``"auto"``, ``"HOST:6379"``, ``"ray://HOST:10001"``). Either
way a worker keeps its process state across jobs (a Drake diagram built once, reused), and a
job's result depends on the job only, so the callers' results do not depend on the backend.
Ray is an optional extra: ``pip install 'sdp-drake[ray]'``.
"""

from __future__ import annotations

import argparse
import importlib.util
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

J = TypeVar("J")
R = TypeVar("R")

LOCAL = "local"  # ray_address for a fresh local Ray instance with one CPU per worker
RAY_MISSING = "Ray is not installed: pip install 'sdp-drake[ray]'"


def check_workers(workers: int, ray_address: str | None = None) -> None:
    """ValueError, in one line, for what would otherwise fail only once the jobs start."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if ray_address is not None and not ray_address.strip():
        raise ValueError("the Ray address must not be empty ('local', 'auto', HOST:6379 or ray://HOST:10001)")
    if ray_address is not None and importlib.util.find_spec("ray") is None:
        raise ValueError(RAY_MISSING)


def add_ray_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--ray [ADDRESS]``, shared by ``collect`` and ``eval``."""
    p.add_argument("--ray", nargs="?", const=LOCAL, default=None, metavar="ADDRESS",
                   help="episodes on Ray actors: local, or a cluster's ADDRESS (docs/evaluation.md)")


def _import_ray() -> Any:
    try:
        import ray
    except ModuleNotFoundError:
        raise ModuleNotFoundError(RAY_MISSING) from None
    return ray


@contextmanager
def ray_session(ray_address: str | None, workers: int) -> Iterator[None]:
    """Ray initialised for the block; a no-op without an address or when Ray is already up.

    What it started (a local instance) it shuts down after; a cluster it connected to is only
    disconnected from, and keeps running.
    """
    if ray_address is None:
        yield
        return
    ray = _import_ray()
    if ray.is_initialized():  # a caller's session (a recipe's, a test's): reuse it, leave it up
        yield
        return
    if ray_address == LOCAL:  # address="local": never join a cluster that RAY_ADDRESS may name
        ray.init(address=LOCAL, num_cpus=workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=ray_address)
    try:
        yield
    finally:
        ray.shutdown()


class _Worker:
    """A Ray actor's state: one process that runs ``fn`` on every job it is given."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self._fn = fn

    def run(self, job: Any) -> Any:
        return self._fn(job)


def _ray_unordered(fn: Callable[[J], R], jobs: Sequence[J], workers: int, ray_address: str) -> Iterator[R]:
    ray = _import_ray()
    from ray.util import ActorPool

    with ray_session(ray_address, workers):
        actor = ray.remote(num_cpus=1)(_Worker)
        actors = [actor.remote(fn) for _ in range(min(workers, len(jobs)))]
        try:
            yield from ActorPool(actors).map_unordered(lambda a, job: a.run.remote(job), jobs)
        finally:
            for a in actors:  # closed early (Ctrl-C, an error): no job keeps running on the cluster
                ray.kill(a)


def _worker_init(parent_pid: int) -> None:
    # Ctrl-C reaches the whole process group: the parent handles it and terminates the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    # If the parent is killed (SIGKILL: no chance to terminate the pool), a worker would only
    # notice when it returns its result, which may be minutes away: exit once orphaned.
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="orphan-watch", daemon=True).start()


def run_unordered(fn: Callable[[J], R], jobs: Sequence[J], workers: int, *,
                  ray_address: str | None = None) -> Iterator[R]:
    """``fn(job)`` for every job, in completion order, on ``workers`` processes.

    ``fn`` and the jobs must pickle (``fn`` module-level). ``ray_address``: None for a ``spawn``
    pool (``workers == 1`` or a single job: in this process), else Ray (see the module's
    docstring). Close the iterator early (``contextlib.closing``) to stop the workers.
    """
    check_workers(workers, ray_address)
    if not jobs:
        return
    if ray_address is not None:
        yield from _ray_unordered(fn, jobs, workers, ray_address)
    elif workers == 1 or len(jobs) == 1:  # no process to spawn for nothing to share
        for job in jobs:
            yield fn(job)
    else:
        ctx = multiprocessing.get_context("spawn")  # Drake and torch are not fork-safe
        with ctx.Pool(min(workers, len(jobs)), initializer=_worker_init, initargs=(os.getpid(),)) as pool:
            # terminate() on exit: on Ctrl-C the workers are killed rather than waited for.
            yield from pool.imap_unordered(fn, jobs, chunksize=1)
