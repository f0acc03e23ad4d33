"""Tasks of runs on worker processes that may hang or die: a misbehaving controller costs only
its own rows.

:func:`run_tasks` hands each task (a list of cases) to a worker process, which returns the
task's rows (``work(cases, *args)``). Each worker shares with the parent where its run has got
to (``flatloops.runner.watch.WATCH.progress``: the simulated time and the wall time of the last
control instant). A worker is lost when

- its process dies (``os._exit``, a segfault in a C extension, a signal): ``crashed``;
- it stops reporting for longer than a run's limit plus :data:`GRACE` (a controller blocked in
  ``step``), or its task runs past the limits of all its runs: killed, ``timeout``.

The cases of a lost task that held several are run again one by one, each in a fresh worker of
its own, so that the culprit is found and every other case gets its normal row (a row is a pure
function of its case, so the retried rows are those the task would have given). A case that
times out alone, or kills a fresh worker of its own, gets a row with status ``timeout`` or
``crashed`` and the simulated time it reached (``failure`` says how it ended: the exit code or
the signal). A run that passes its limit but returns from its steps ends by itself, inside
the worker, as a normal row with status ``timeout`` (:mod:`flatloops.runner.watch`).

Workers ignore Ctrl-C (the parent handles it: :func:`run_tasks` kills them and re-raises, the
rows delivered so far being the caller's) and end when the parent dies, even by ``kill -9``.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import wait

from flatloops.runner.rows import lost_row
from flatloops.runner.watch import WATCH

#: [s] beyond a run's limit before its worker is killed (a run that returns from its steps ends by
#: itself at its limit; this is for one that does not)
GRACE = 2.0
POLL = 0.2  #: [s] between two looks at the workers
PR_SET_PDEATHSIG = 1  # linux/prctl.h
M_MMAP_THRESHOLD = -3  # glibc's malloc.h
MMAP_FROM = 128 * 1024  #: [bytes] allocations from this size get their own mapping

OnRows = Callable[[list, list], None]


def return_freed_memory() -> None:
    """glibc: give every allocation of MMAP_FROM bytes or more its own mapping, so that a
    batch's samples go back to the system when freed. (By default the threshold grows after the
    first such free, later arrays come from the heap, and what they free stays in the process:
    a worker's memory grew batch after batch, and the robots' suite peaked at 2.2 GB.)"""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).mallopt(M_MMAP_THRESHOLD, MMAP_FROM)
        except (OSError, AttributeError):
            pass


def worker_start(parent: int | None) -> None:
    """In each worker: ignore Ctrl-C (the parent handles it), return freed memory, and end when
    the parent dies, even by ``kill -9`` (Linux: the kernel's parent-death signal; elsewhere a
    watchdog thread). ``parent``: the pool's process id, None where the worker's parent is
    another (a forkserver's child: that server ends with the pool's process)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return_freed_memory()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    mine = os.getppid()
    if parent is not None and mine != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == mine:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="flatloops-parent-watch").start()


def is_culprit(cases: list, how: str, isolated: bool) -> bool:
    """Whether a lost task's loss is its one case's own (its row is then ``how``: "timeout" or
    "crashed"), or its cases are to run again one by one: a case alone that timed out is the
    culprit anywhere, one that crashed only in a fresh worker of its own (an earlier task of the
    same worker may have left it broken)."""
    return len(cases) == 1 and (how == "timeout" or isolated)


class WorkerError(RuntimeError):
    """Our own code raised in a worker (not a controller: its errors are rows); the traceback is
    the message."""


def _serve(conn, progress, parent: int | None, limit: float | None, max_tasks: int | None) -> None:
    """A worker's life: tasks in, their rows out, until told to stop (None) or ``max_tasks``."""
    worker_start(parent)
    WATCH.progress, WATCH.per_run = progress, limit
    done = 0
    while max_tasks is None or done < max_tasks:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        work, cases, args = message
        WATCH.beat()
        try:
            reply = ("rows", work(cases, *args))
        except BaseException as exc:  # ours, not a controller's: the parent raises it
            reply = ("raised", exc, traceback.format_exc())
        try:
            conn.send(reply)
        except Exception:  # an exception that does not pickle
            conn.send(("raised", None, reply[2] if reply[0] == "raised" else traceback.format_exc()))
        done += 1


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: object
    progress: object  #: the shared [simulated time, wall time] of its last instant
    isolated: bool  #: a fresh worker for one retried case, which ends after it
    task: list | None = None
    started: float = 0.0
    tasks: int = 0
    closing: bool = False

    def busy_for(self, now: float) -> tuple[float, float]:
        """[s] since the task began, and since the worker last reported."""
        return now - self.started, now - max(self.started, self.progress[1])


@dataclass
class _Pool:
    work: Callable
    args: tuple
    jobs: int
    on_rows: OnRows
    limit: float | None
    context: object
    max_tasks: int | None
    queue: deque = field(default_factory=deque)  #: (cases, isolated)
    workers: list = field(default_factory=list)

    def spawn(self, isolated: bool) -> _Worker:
        ours, theirs = self.context.Pipe()
        progress = self.context.RawArray("d", 2)
        process = self.context.Process(
            target=_serve, name="flatloops-worker", daemon=True,
            args=(theirs, progress, None if self.context.get_start_method() == "forkserver" else os.getpid(),
                  self.limit, 1 if isolated else self.max_tasks))
        process.start()
        theirs.close()
        worker = _Worker(process, ours, progress, isolated)
        self.workers.append(worker)
        return worker

    def assign(self) -> None:
        """Hand out the queue's tasks: a retried case to a fresh worker of its own, the others to
        idle workers (new ones up to ``jobs``)."""
        while self.queue:
            cases, isolated = self.queue[0]
            idle = [w for w in self.workers if w.task is None and not w.isolated and not w.closing]
            if isolated or not idle:
                if len([w for w in self.workers if not w.closing]) >= self.jobs:
                    if not (isolated and idle):
                        return
                    self.retire(idle[0])  # its slot goes to the retried case's fresh worker
                worker = self.spawn(isolated)
            else:
                worker = idle[0]
            self.queue.popleft()
            worker.task, worker.started = cases, time.perf_counter()
            worker.progress[0], worker.progress[1] = 0.0, 0.0
            worker.conn.send((self.work, cases, self.args))

    def retire(self, worker: _Worker) -> None:
        worker.closing = True
        try:
            worker.conn.send(None)
        except OSError:
            pass

    def remove(self, worker: _Worker, kill: bool = False) -> None:
        """Forget ``worker`` once its process has ended: killed now (``kill``, after half a second
        for one that is dying by itself, so that its own exit code is kept), or after 5 s."""
        process = worker.process
        process.join(0.5 if kill else 5)
        if process.is_alive():
            process.kill()
            process.join(5)
        worker.conn.close()
        if worker in self.workers:
            self.workers.remove(worker)

    def finished(self, worker: _Worker) -> None:
        """A reply from ``worker``: its task's rows (or our own error, raised here)."""
        try:
            reply = worker.conn.recv()
        except (EOFError, OSError):  # it died while replying
            self.lost(worker, "crashed")
            return
        if reply[0] == "raised":
            exc, text = reply[1], reply[2]
            if exc is not None and not isinstance(exc, (SystemExit, KeyboardInterrupt)):
                raise exc
            raise WorkerError(f"a worker raised:\n{text}")
        task, worker.task = worker.task, None
        worker.tasks += 1
        if worker.isolated or (self.max_tasks is not None and worker.tasks >= self.max_tasks):
            worker.closing = True  # it ends by itself
        self.on_rows(task, reply[1])

    def lost(self, worker: _Worker, how: str) -> None:
        """``worker`` died (``how`` "crashed") or was killed for its time ("timeout")."""
        task, t = worker.task, float(worker.progress[0])
        if how == "timeout":
            worker.process.kill()
        self.remove(worker, kill=True)
        if task is None:
            return
        if is_culprit(task, how, worker.isolated):
            wall = time.perf_counter() - worker.started
            self.on_rows(task, [lost_row(task[0], how, t, wall, self.limit, worker.process.exitcode)])
            return
        self.queue.extendleft(([case], True) for case in reversed(task))

    def overdue(self, worker: _Worker, now: float) -> bool:
        if self.limit is None or worker.task is None:
            return False
        total, silent = worker.busy_for(now)
        return silent > self.limit + GRACE or total > len(worker.task) * (self.limit + GRACE) + GRACE

    def run(self, tasks: list[list]) -> None:
        self.queue.extend((list(task), False) for task in tasks)
        while self.queue or any(w.task is not None for w in self.workers):
            self.assign()
            busy = [w for w in self.workers if w.task is not None]
            ended = {w.process.sentinel: w for w in self.workers}
            replies = {w.conn: w for w in busy}
            ready = wait([*replies, *ended], timeout=POLL)
            for item in ready:  # replies first: a worker may reply, then end (its last task)
                if item in replies and replies[item].task is not None:
                    self.finished(replies[item])
            for item in ready:
                worker = ended.get(item)
                if worker is None or worker not in self.workers:
                    continue
                if worker.task is not None and worker.conn.poll():
                    self.finished(worker)  # its last reply, or its death while replying
                    if worker not in self.workers:
                        continue
                if worker.task is not None:
                    self.lost(worker, "crashed")
                else:
                    self.remove(worker)
            now = time.perf_counter()
            for worker in [w for w in self.workers if self.overdue(w, now)]:
                self.lost(worker, "timeout")

    def close(self, now: bool = False) -> None:
        for worker in list(self.workers):
            if now:
                worker.process.kill()
            elif not worker.closing:
                self.retire(worker)
        for worker in list(self.workers):
            self.remove(worker, kill=now)


def run_tasks(tasks: list[list], work: Callable, args: tuple = (), jobs: int = 1, on_rows: OnRows = None,
              limit: float | None = None, context=None, max_tasks: int | None = None) -> None:
    """Run ``work(cases, *args)`` (the rows of ``cases``, in order) for each task on up to
    ``jobs`` worker processes, handing each task's cases and rows to ``on_rows(cases, rows)``
    in the parent as they come (module docstring). ``limit``: wall seconds per run (None:
    none; crashes are still found); ``context``: the multiprocessing context (default: the
    platform's); ``max_tasks``: tasks a worker takes before it is replaced (None: no limit).
    Ctrl-C kills the workers and re-raises; our own error in a worker is raised here."""
    context = context or multiprocessing.get_context()
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be a whole number >= 1, got {jobs!r}")
    if limit is not None and not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
        raise ValueError(f"limit must be a finite number of seconds > 0, got {limit!r}")
    pool = _Pool(work, tuple(args), jobs, on_rows, limit, context, max_tasks)
    try:
        pool.run(tasks)
    except BaseException:
        pool.close(now=True)
        raise
    pool.close()
