"""A run's limits while it runs: its wall-time limit, a stop asked for from outside, and how far
it has got.

The loops (:func:`~flatloops.runner.sim.simulate`, :func:`~flatloops.runner.batch.simulate_batch`)
read their thread's :class:`Ticket` (``WATCH.current``) at every control instant: past its
``deadline`` (a :func:`time.perf_counter` time, CLOCK_MONOTONIC on Linux, the same clock in every
process) a single run ends with status ``timeout`` and a batch raises :class:`OverTime` (its
cases are then run alone, each with its own limit: :func:`flatloops.runner.batch_rows.run_rows`);
with its ``stop`` set (by another thread: Ctrl-C, or the limit passed while the controller
is blocked) a run ends ``interrupted`` or ``timeout``. A ticket belongs to one run: a run left
behind keeps its own, and the next run gets a fresh one. They write the
simulated time reached and the wall time of that instant into ``WATCH.progress``, which a
worker of :mod:`flatloops.runner.pool` shares with its parent: the parent reads there where a
controller that never returns from ``step`` got to, and that the worker is still alive.

:func:`watched` runs a single run in a thread of its own while the calling thread waits: a
controller blocked in ``step`` (sleeping, or in a C call that releases the GIL) then costs at
most the limit plus :data:`LATE` seconds, and Ctrl-C ends the run within :data:`GRACE` seconds,
keeping the samples taken until then.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager

from flatloops.errors import FlatloopsError

#: [s] how long a run asked to stop by Ctrl-C may take to end by itself before it is left behind
GRACE = 0.5
#: [s] how long past its limit a run may take to end by itself (one that returns from its steps
#: ends at the first instant past it) before it is left behind
LATE = 0.5

INFINITY = math.inf


class OverTime(FlatloopsError):
    """A batch of runs passed its wall-time limit (its runs are then run alone)."""


class Ticket:
    """The limits of one run (or one batch of runs) while it steps."""

    __slots__ = ("deadline", "limit", "stop", "episode")

    def __init__(self, deadline: float = INFINITY, limit: float | None = None):
        self.deadline = deadline  #: perf_counter time past which the run is over time
        self.limit = limit  #: [s] the limit the deadline came from (None: none)
        self.stop: str | None = None  #: a reason to end the run now ("interrupted", "timeout")
        self.episode = None  #: the episode being stepped (what a run left behind had recorded)


class Watch:
    """This process's limits per run, its progress, and each thread's current :class:`Ticket`."""

    def __init__(self):
        self.per_run: float | None = None  #: [s] each run's limit in this process (None: none)
        #: [simulated time reached [s], wall time of that instant (perf_counter) [s]]; a list, or
        #: a shared array in a worker of :mod:`flatloops.runner.pool`
        self.progress = [0.0, 0.0]
        self._local = threading.local()

    @property
    def current(self) -> Ticket:
        """The ticket of the run this thread steps (one with no limit outside :meth:`running`)."""
        ticket = getattr(self._local, "ticket", None)
        if ticket is None:
            ticket = self._local.ticket = Ticket()
        return ticket

    def beat(self, t: float = 0.0) -> None:
        """Note that the process is alive at simulated time ``t`` [s] (between instants: a
        case starting, a row written)."""
        progress = self.progress
        progress[0], progress[1] = t, time.perf_counter()

    @contextmanager
    def running(self, copies: int = 1, limit: float | None = None):
        """A fresh ticket for this thread's run (``copies`` > 1: a batch of that many, which gets
        that many limits) from now: ``limit`` [s], default :attr:`per_run`; none when both are
        None. Yields the ticket (another thread may set its ``stop``)."""
        limit = self.per_run if limit is None else limit
        saved = getattr(self._local, "ticket", None)
        ticket = self._local.ticket = Ticket(
            INFINITY if limit is None else time.perf_counter() + copies * limit, limit)
        self.beat()
        try:
            yield ticket
        finally:
            self._local.ticket = saved


#: The process's watch (see the module docstring).
WATCH = Watch()


class LeftBehind(Exception):
    """:func:`watched`'s run did not end within its limit plus :data:`LATE` (``reason``
    "timeout") or within :data:`GRACE` of Ctrl-C ("interrupted"): it is still blocked in a call
    (the controller's step, as a rule). ``episode`` is what it was stepping (None: none yet),
    whose samples up to its current instant are whole."""

    def __init__(self, reason: str, episode):
        super().__init__(reason)
        self.reason, self.episode = reason, episode


def watched(work: Callable[[], object], limit: float | None = None):
    """``work()`` (a single run: it must step its episode through the loops that read
    :data:`WATCH`) in a thread of its own, with ``limit`` [s] of wall time (None: none); its
    result. Ctrl-C in the calling thread asks the run to stop (it ends ``interrupted``) and
    waits :data:`GRACE` seconds for it; a run that does not end then, or by ``limit`` plus
    :data:`LATE`, raises :class:`LeftBehind` (its thread is a daemon: the process can exit).
    What ``work`` raises is raised here."""
    outcome: dict = {}
    done = threading.Event()  # (not Thread.join: a join that Ctrl-C interrupts can leave the
    # thread looking ended while it runs on, CPython 3.11)
    begun = threading.Event()

    def target() -> None:
        try:
            with WATCH.running(limit=limit) as ticket:
                outcome["ticket"] = ticket
                begun.set()
                outcome["value"] = work()
        except BaseException as exc:  # handed to the caller
            outcome["error"] = exc
        finally:
            begun.set()
            done.set()

    threading.Thread(target=target, name="flatloops-run", daemon=True).start()
    begun.wait()
    ticket = outcome.get("ticket") or Ticket()
    end = INFINITY if limit is None else time.perf_counter() + limit + LATE
    try:
        while not done.is_set() and time.perf_counter() < end:
            done.wait(min(0.2, max(0.0, end - time.perf_counter())))
    except KeyboardInterrupt:
        ticket.stop = "interrupted"
        if not done.wait(GRACE):
            raise LeftBehind("interrupted", ticket.episode) from None
    if not done.is_set():
        ticket.stop = "timeout"
        raise LeftBehind("timeout", ticket.episode)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]
