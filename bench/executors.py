"""Where the suite's runs execute: the local process pool (the default) or a Ray cluster.

Both take the cases still to run as *tasks* (lists of cases: a batch of copies for the batched
path, :func:`flatloops.runner.batch_rows.plan`; one case a task for the local one-run path, a few for
Ray's), run ``work(cases, duration, record_dir)`` on each, which returns their rows, and hand
every finished row to ``on_row`` in the parent, which appends it to ``results.jsonl``: the file,
its manifest and ``--resume`` are the executors'
common ground, so a suite started on one resumes on the other. A row is a pure function of its
case (:func:`flatloops.runner.evaluation.run_row`), so both give the same rows.

``ray`` (``pip install "flatloops[ray]"``): ``ray.init(address=...)`` with ``--ray-address``
(else ``$RAY_ADDRESS``, else a local cluster of ``--jobs`` CPUs started for the suite). Cases go
out in batches, one task each (a few per worker: the task overhead, ~5 ms, is negligible against
a batch's seconds); a task whose worker is lost is retried by Ray (``max_retries``), so a lost
worker costs only its batch, and a row is written only once its batch is back. The nodes of a
cluster need flatloops installed, as the driver has it.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from flatloops.errors import InvalidParameter
from flatloops.registry import Registry
from flatloops.runner.evaluation import run_row

PR_SET_PDEATHSIG = 1  # linux/prctl.h
RECORDINGS_PER_WORKER = 20
RAY_RETRIES = 3  #: attempts Ray makes again for a batch whose worker was lost
#: for the tests: a file path; the first batch that finds no file there makes it and kills its worker
FAULT_ONCE = "FLATLOOPS_FAULT_KILL_ONCE"

OnRow = Callable[[dict, dict], None]


M_MMAP_THRESHOLD = -3  # glibc's malloc.h
MMAP_FROM = 128 * 1024  #: [bytes] allocations from this size get their own mapping


def _return_freed_memory() -> None:
    """glibc: give every allocation of MMAP_FROM bytes or more its own mapping, so that a
    batch's samples go back to the system when freed. (By default the threshold grows after the
    first such free, later arrays come from the heap, and what they free stays in the process:
    a worker's memory grew batch after batch, and the robots' suite peaked at 2.2 GB.)"""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).mallopt(M_MMAP_THRESHOLD, MMAP_FROM)
        except (OSError, AttributeError):
            pass


def _worker_start(parent: int) -> None:
    """In each worker: ignore Ctrl-C (the parent handles it), return freed memory, and end when
    the parent dies, even by ``kill -9`` (Linux: the kernel's parent-death signal; elsewhere a
    watchdog thread)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _return_freed_memory()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="flatloops-parent-watch").start()


def each(cases: list[dict], duration, record_dir, work=run_row) -> list[dict]:
    """``work(case, duration, record_dir)`` for each case: a task of the one-run path."""
    return [work(c, duration, record_dir) for c in cases]


def run_local(tasks: list[list[dict]], duration, record_dir, jobs: int, on_row: OnRow, address=None,
              work=each) -> None:
    """The tasks on a pool of ``jobs`` local processes (``work(cases, duration, record_dir)``
    gives their rows). Ctrl-C cancels what has not started and re-raises."""
    pool_options = {}
    if record_dir is not None:  # each Rerun stream leaks two threads and some memory: recycle workers
        pool_options = {"mp_context": multiprocessing.get_context("spawn"),
                        "max_tasks_per_child": RECORDINGS_PER_WORKER}
    pool = ProcessPoolExecutor(jobs, initializer=_worker_start, initargs=(os.getpid(),), **pool_options)
    pending = {}
    try:
        pending = {pool.submit(work, task, duration, record_dir): task for task in tasks}
        while pending:
            ready, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in ready:
                task = pending.pop(future)
                for case, row in zip(task, future.result(), strict=True):
                    on_row(case, row)
    except KeyboardInterrupt:
        _stop_now(pool, pending, on_row)
        raise
    pool.shutdown(wait=True)


def _stop_now(pool: ProcessPoolExecutor, pending: dict, on_row: OnRow) -> None:
    """Ctrl-C: keep the rows of every task already finished, then end the workers at once
    (a batch that is still running has no finished run to keep; waiting for it took up to a
    minute under load)."""
    for future, task in list(pending.items()):
        if future.done() and not future.cancelled() and future.exception() is None:
            for case, row in zip(task, future.result(), strict=True):
                on_row(case, row)
    workers = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in workers:
        if process.is_alive():
            process.kill()
    for process in workers:
        process.join(timeout=5)
    if manager is not None:  # let the pool's thread close its wake-up pipe now: at exit, CPython 3.11's
        manager.join(timeout=5)  # hook could write to it while it closes (EBADF, a traceback at Ctrl-C)


def run_task(cases: list[dict], duration, record_dir, work=each) -> list[dict]:
    """The rows of ``cases``, in order (one Ray task)."""
    marker = os.environ.get(FAULT_ONCE)
    if marker and not os.path.exists(marker):  # fault injection for the tests: lose this worker once
        open(marker, "w").close()
        os._exit(1)
    _return_freed_memory()
    return work(cases, duration, record_dir)


def run_ray(tasks: list[list[dict]], duration, record_dir, jobs: int, on_row: OnRow, address=None,
            work=each) -> None:
    """The tasks on Ray, one Ray task each (module docstring)."""
    try:
        import ray
    except ImportError:
        raise InvalidParameter('--executor ray needs Ray: pip install "flatloops[ray]"') from None
    address = address or os.environ.get("RAY_ADDRESS")
    started = not ray.is_initialized()
    if started:
        options = {"address": address} if address else {"num_cpus": jobs}
        try:
            ray.init(**options, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR,
                     runtime_env={"env_vars": {k: os.environ[k] for k in (FAULT_ONCE,) if k in os.environ}})
        except ConnectionError as exc:
            raise InvalidParameter(f"--ray-address {address!r}: cannot connect to a Ray cluster "
                                   f"({exc})") from None
    try:
        remote = ray.remote(max_retries=RAY_RETRIES)(run_task)
        pending = {remote.remote(task, duration, record_dir, work): task for task in tasks}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                batch = pending.pop(ready[0])
                for case, row in zip(batch, ray.get(ready[0]), strict=True):
                    on_row(case, row)
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()


EXECUTORS: Registry[str, Callable] = Registry("executor")
EXECUTORS.register("local", run_local)
EXECUTORS.register("ray", run_ray)
