"""Where the suite's runs execute: the local process pool (the default) or a Ray cluster.

Both take the cases still to run as *tasks* (lists of cases: a batch of copies for the batched
path, :func:`flatloops.runner.batch_rows.plan`; one case a task for the local one-run path, a few for
Ray's), run ``work(cases, duration, record_dir)`` on each, which returns their rows, and hand
every finished row to ``on_row`` in the parent, which appends it to ``results.jsonl``: the file,
its manifest and ``--resume`` are the executors'
common ground, so a suite started on one resumes on the other. A row is a pure function of its
case (:func:`flatloops.runner.evaluation.run_row`), so both give the same rows.

Both give each run ``timeout`` seconds of wall time (:data:`DEFAULT_TIMEOUT` unless
``--timeout`` says otherwise), and a worker that dies or is stuck costs only the rows of the runs
that caused it, through :func:`flatloops.runner.pool.run_tasks`: ``local`` runs its tasks on such
a pool, and each Ray task runs its cases on one of its own on its node (so a run that hangs or
kills its process gets the same row, simulated time and exit code included, on either). Ray
itself retries nothing (``max_retries=0``: a deterministic crash is neither retried for ever nor
taken for a success); should a Ray worker still be lost (its node, the out-of-memory killer), its
task's cases run again one by one, each in a fresh Ray worker (``max_calls=1``), and a case that
loses that one too gets a ``crashed`` row (without a simulated time or exit code: Ray reports
neither).

``ray`` (``pip install "flatloops[ray]"``): ``ray.init(address=...)`` with ``--ray-address``
(else ``$RAY_ADDRESS``, else a local cluster of ``--jobs`` CPUs started for the suite). Cases go
out in batches, one task each (a few per worker: the task overhead, ~5 ms, is negligible against
a batch's seconds), and a row is written only once its batch is back. The nodes of a cluster
need flatloops installed, as the driver has it.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections import deque
from collections.abc import Callable

from flatloops.errors import InvalidParameter
from flatloops.registry import Registry
from flatloops.runner.evaluation import run_row
from flatloops.runner.pool import GRACE, POLL, is_culprit, run_tasks
from flatloops.runner.rows import lost_row

RECORDINGS_PER_WORKER = 20
#: for the tests: a file path; the first batch that finds no file there makes it and kills its worker
FAULT_ONCE = "FLATLOOPS_FAULT_KILL_ONCE"
#: [s] a suite's, sweep's and tune's wall-time limit per run unless --timeout says otherwise: about
#: forty times the slowest row of the committed suites (the AUV's MPC, 20 s simulated: 7.3 s on a
#: 2-core machine), so that only a run that is truly stuck meets it
DEFAULT_TIMEOUT = 300.0
#: [s] more for a Ray task: a fresh Ray worker imports flatloops before its first run
RAY_START = 30.0

OnRow = Callable[[dict, dict], None]


def each(cases: list[dict], duration, record_dir, work=run_row) -> list[dict]:
    """``work(case, duration, record_dir)`` for each case: a task of the one-run path."""
    return [work(c, duration, record_dir) for c in cases]


def run_local(tasks: list[list[dict]], duration, record_dir, jobs: int, on_row: OnRow, address=None,
              work=each, timeout: float | None = DEFAULT_TIMEOUT) -> None:
    """The tasks on ``jobs`` local worker processes (:func:`flatloops.runner.pool.run_tasks`:
    a run past ``timeout`` [s] of wall time, or one that kills its worker, costs only its own
    row). Ctrl-C keeps the rows delivered so far, ends the workers at once and re-raises."""
    options = {}
    if record_dir is not None:  # each Rerun stream leaks two threads and some memory: recycle workers
        options = {"context": multiprocessing.get_context("spawn"), "max_tasks": RECORDINGS_PER_WORKER}

    def on_rows(cases: list[dict], rows: list[dict]) -> None:
        for case, row in zip(cases, rows, strict=True):
            on_row(case, row)

    run_tasks(tasks, work, (duration, record_dir), jobs, on_rows, timeout, **options)


def run_ray_task(cases: list[dict], duration, record_dir, work=each,
                 timeout: float | None = None) -> list[dict]:
    """One Ray task: the rows of ``cases``, in order, from a worker process of
    :func:`flatloops.runner.pool.run_tasks` on this node (so that a run that hangs or kills its
    process is found, and worded with its simulated time and exit code, here as locally; the
    Ray worker itself lives on)."""
    from flatloops.runner.rows import case_key

    marker = os.environ.get(FAULT_ONCE)
    if marker and not os.path.exists(marker):  # fault injection for the tests: lose this Ray worker once
        open(marker, "w").close()
        os._exit(1)
    context = multiprocessing.get_context("forkserver")  # a Ray worker has threads: no fork of it
    context.set_forkserver_preload(["flatloops.runner.batch_rows", "flatloops.runner.evaluation"])
    rows: dict[str, dict] = {}

    def on_rows(done: list[dict], done_rows: list[dict]) -> None:
        rows.update((case_key(c), row) for c, row in zip(done, done_rows, strict=True))

    run_tasks([cases], work, (duration, record_dir), 1, on_rows, timeout, context)
    return [rows[case_key(c)] for c in cases]


def run_ray(tasks: list[list[dict]], duration, record_dir, jobs: int, on_row: OnRow, address=None,
            work=each, timeout: float | None = DEFAULT_TIMEOUT) -> None:
    """The tasks on Ray, one Ray task each, as many at once as the cluster has CPUs (module
    docstring): Ray retries nothing; a task whose worker dies, or that passes the limits of its
    runs, is cancelled and its cases run again one by one, each in a fresh worker of its own; a
    case that kills that worker too, or times out alone, gets a ``crashed`` or ``timeout`` row."""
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
        _ray_tasks(ray, tasks, (duration, record_dir, work, timeout), on_row, timeout,
                   max(1, int(ray.cluster_resources().get("CPU", jobs))))
    finally:
        if started:
            ray.shutdown()


def _ray_tasks(ray, tasks, args: tuple, on_row: OnRow, timeout: float | None, slots: int) -> None:
    together = ray.remote(max_retries=0)(run_ray_task)
    alone = ray.remote(max_retries=0, max_calls=1)(run_ray_task)  # a fresh worker, for this case only
    queue = deque((task, False) for task in tasks)
    pending: dict = {}  # ref -> (cases, alone, submitted)

    def lost(cases: list[dict], isolated: bool, how: str, begun: float) -> None:
        if is_culprit(cases, how, isolated):
            on_row(cases[0], lost_row(cases[0], how, None, time.perf_counter() - begun, timeout))
        else:
            queue.extendleft(([case], True) for case in reversed(cases))

    try:
        while queue or pending:
            while queue and len(pending) < slots:
                cases, isolated = queue.popleft()
                ref = (alone if isolated else together).remote(cases, *args)
                pending[ref] = (cases, isolated, time.perf_counter())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL)
            for ref in ready:
                cases, isolated, begun = pending.pop(ref)
                try:
                    rows = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:  # our own code raised: not a controller's row
                    cause = getattr(exc, "cause", None)
                    raise (cause if isinstance(cause, Exception) else exc) from None
                except ray.exceptions.RayError:  # the worker died (exit, signal, out of memory)
                    lost(cases, isolated, "crashed", begun)
                    continue
                for case, row in zip(cases, rows, strict=True):
                    on_row(case, row)
            now = time.perf_counter()
            for ref, (cases, isolated, begun) in list(pending.items()):
                # (a backstop: the task's own pool stops its runs; its retries go one by one)
                if timeout is not None and now - begun > (2 * len(cases) + 1) * (timeout + GRACE) + RAY_START:
                    ray.cancel(ref, force=True)  # ends its worker
                    del pending[ref]
                    lost(cases, isolated, "timeout", begun)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


EXECUTORS: Registry[str, Callable] = Registry("executor")
EXECUTORS.register("local", run_local)
EXECUTORS.register("ray", run_ray)
