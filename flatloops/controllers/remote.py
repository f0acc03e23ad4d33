"""A controller in another process, in any language: ``--controller process:"CMD ARGS"`` starts the
command and talks to it; ``--controller zmq:tcp://127.0.0.1:PORT`` (or ``zmq:ipc://PATH``)
connects to one already running. Lock-step request and reply over ZeroMQ (pyzmq, the extra
``remote``), in the binary protocol of :mod:`flatloops.controllers.protocol`.

- The controller describes itself once (its name, parameters with their defaults, the systems it
  supports); ``--param NAME=V`` is checked against that, and every run starts with the system,
  its dimensions, the control period and the parameters (a reset of that run's session).
- The round trip of every step is the controller's measured compute time.
- ``process:``: the command gets the endpoint to bind in the environment variable
  ``FLATLOOPS_ENDPOINT`` (an ``ipc://`` path in a fresh temporary folder); one process per
  flatloops process (each suite worker starts its own), reused from run to run, stopped at exit,
  and killed when the flatloops process dies (Linux's parent-death signal, through ``setpriv``).
- Only loopback and local sockets are connected to: ``tcp://127.0.0.1``, ``tcp://localhost``,
  ``tcp://[::1]`` or ``ipc://``.
- A controller that does not answer within ``reply_timeout`` [s] (a parameter of the host, 10 s
  by default; the first answer of a starting process may take 60 s) ends its run as ``timeout``;
  one whose process exits ends it as ``crashed``; either way the connection is dropped and the
  next run starts afresh (a new process for ``process:``). An error the controller replies ends
  the run as ``failed`` with its message.
"""

from __future__ import annotations

import atexit
import itertools
import json
import os
import shlex
import shutil
import subprocess
import tempfile
import time
from functools import cache

from flatloops.controllers import protocol
from flatloops.controllers.base import Controller, Parameter
from flatloops.errors import ControllerLost, InvalidParameter
from flatloops.util.reuse import Reuse

EXTRA = 'pip install "flatloops[remote]"'
REPLY_TIMEOUT = 10.0  #: [s] the default wait for a reply to a step or a start
STARTUP_TIMEOUT = 60.0  #: [s] the wait for a starting process's first answer
_POLL = 0.05  #: [s] how often a wait looks whether the process is still there
LOCAL = ("tcp://127.0.0.1:", "tcp://localhost:", "tcp://[::1]:", "ipc://")


def _zmq():
    try:
        import zmq
    except ImportError:
        raise InvalidParameter(f"a controller in another process needs pyzmq: {EXTRA}") from None
    return zmq


class Connection:
    """One ``REQ`` socket of this process to one controller, and the process it started, if any."""

    def __init__(self, label: str, endpoint: str, process: subprocess.Popen | None = None,
                 folder: str | None = None):
        zmq = _zmq()
        self.label, self.endpoint, self.process, self.folder = label, endpoint, process, folder
        self.pid = os.getpid()
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.REQ)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(endpoint)
        self.broken = False
        self.answered = False  # a starting process gets STARTUP_TIMEOUT for its first answer
        self.sessions = Reuse(itertools.count(1).__next__)  # a run's session number (0: the connection's)

    def request(self, message: bytes, timeout: float) -> tuple[bytes, int, bytes]:
        """Send ``message`` and wait up to ``timeout`` [s] for the reply: ``(tag, session, body)``.
        A dead process or no reply in time drops the connection and raises
        :class:`~flatloops.errors.ControllerLost`."""
        zmq = _zmq()
        if self.broken:
            raise ControllerLost("crashed", f"the connection to {self.label} was lost")
        self.socket.send(message, copy=False)
        deadline = time.monotonic() + (timeout if self.answered else max(timeout, STARTUP_TIMEOUT))
        while not self.socket.poll(int(1000 * min(_POLL, max(0.0, deadline - time.monotonic())))):
            if self.process is not None and self.process.poll() is not None:
                self.drop()
                raise ControllerLost("crashed", f"its process exited with code {self.process.returncode}")
            if time.monotonic() >= deadline:
                self.drop()
                raise ControllerLost("timeout", f"no reply within {timeout:g} s")
        try:
            reply = protocol.split(self.socket.recv(zmq.NOBLOCK))
            self.answered = True
            return reply
        except (ValueError, zmq.ZMQError) as exc:
            self.drop()
            raise ControllerLost("crashed", f"a broken reply ({exc})") from None

    def drop(self) -> None:
        """Close the socket and stop the process (the next run starts afresh)."""
        self.broken = True
        self.socket.close(linger=0)
        self.context.term()
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        if self.folder:
            shutil.rmtree(self.folder, ignore_errors=True)

    def close(self) -> None:
        """At exit: tell the controller to stop (session 0), then drop the connection."""
        if self.broken or self.pid != os.getpid():
            return
        try:
            self.request(protocol.head(protocol.STOP, 0), 1.0)
            if self.process is not None:
                self.process.wait(timeout=2.0)
        except (ControllerLost, subprocess.TimeoutExpired):
            pass
        if not self.broken:
            self.drop()


#: per (process id, spec), the connection of this process
_CONNECTIONS: dict[tuple[int, str], Connection] = {}


def _close_all() -> None:
    for connection in list(_CONNECTIONS.values()):
        connection.close()


atexit.register(_close_all)


def _check_local(endpoint: str, spec: str) -> None:
    if not endpoint.startswith(LOCAL):
        raise InvalidParameter(f"controller {spec!r}: only local endpoints are connected to "
                               f"({', '.join(e + '...' for e in LOCAL)}), not {endpoint!r}")


def connection(spec: str) -> Connection:
    """This process's connection for ``spec`` (``process:CMD`` or ``zmq:ENDPOINT``), made (and
    its process started) when there is none or the last was lost."""
    key = (os.getpid(), spec)
    found = _CONNECTIONS.get(key)
    if found is not None and not found.broken:
        return found
    _zmq()  # before any process is started
    scheme, _, target = spec.partition(":")
    if scheme == "zmq":
        _check_local(target, spec)
        made = Connection(spec, target)
    else:
        made = _start_process(spec, target)
    _CONNECTIONS[key] = made
    return made


def _start_process(spec: str, command: str) -> Connection:
    argv = shlex.split(command)
    if not argv:
        raise InvalidParameter(f"controller {spec!r}: no command; give process:\"CMD ARGS\"")
    folder = tempfile.mkdtemp(prefix="flatloops-")
    endpoint = f"ipc://{folder}/controller"
    # the process dies with this one, however this one ends (a suite's worker ends with os._exit, or
    # is killed): util-linux's setpriv sets the kernel's parent-death signal, then runs the command
    guard = ["setpriv", "--pdeathsig", "KILL", "--"] if shutil.which("setpriv") else []
    if not shutil.which(argv[0]) and not os.path.exists(argv[0]):
        shutil.rmtree(folder, ignore_errors=True)
        raise InvalidParameter(f"controller {spec!r}: cannot start {argv[0]!r} (no such command)")
    try:
        process = subprocess.Popen([*guard, *argv], env=dict(os.environ, FLATLOOPS_ENDPOINT=endpoint),
                                   stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    except OSError as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise InvalidParameter(f"controller {spec!r}: cannot start {argv[0]!r} "
                               f"({exc.strerror or type(exc).__name__})") from None
    return Connection(spec, endpoint, process, folder)


def _describe(spec: str) -> dict:
    """What the controller of ``spec`` says of itself (the describe message), checked."""
    made = connection(spec)
    try:
        # a connection's first answer is waited for STARTUP_TIMEOUT (Connection.request)
        tag, _, body = made.request(protocol.head(protocol.DESCRIBE, 0), REPLY_TIMEOUT)
    except ControllerLost as exc:
        raise InvalidParameter(f"controller {spec!r} did not describe itself: {exc}") from None
    try:
        if tag == protocol.ERROR:
            raise ValueError(body.decode(errors="replace"))
        if tag != protocol.INFO:
            raise ValueError(f"it replied {tag!r} to describe, not {protocol.INFO!r}")
        info = json.loads(body.decode())
        parameters = info.get("parameters") or {}
        numbers = all(isinstance(v, int | float) for v in getattr(parameters, "values", list)())
        if not isinstance(parameters, dict) or not numbers:
            raise ValueError("its parameters must be {name: default number}")
        if "reply_timeout" in parameters:
            raise ValueError("it declares reply_timeout, which is flatloops' own")
        systems = info.get("systems")
        names = isinstance(systems, list) and all(isinstance(x, str) for x in systems)
        if systems is not None and not names:
            raise ValueError("its systems must be a list of names or null")
    except ValueError as exc:
        raise InvalidParameter(f"controller {spec!r} described itself wrongly: {exc}") from None
    return {"name": str(info.get("name") or ""), "description": str(info.get("description") or ""),
            "parameters": parameters, "systems": None if systems is None else tuple(systems)}


class RemoteController(Controller):
    """The base of every remote controller's class (:func:`process_controller`,
    :func:`zmq_controller` make one per spec)."""

    spec: str
    client_parameters: tuple[str, ...] = ()

    def __init__(self, setup):
        super().__init__(setup)
        info = setup.system
        self.n, self.entries, self.inputs = info.n, len(info.x13_labels), len(info.u_labels)
        derivatives = len(setup.reference_start) - 1
        self.timeout = self.param("reply_timeout")
        self.connection = link = connection(self.spec)
        self.session = link.sessions.take(self)
        params = {name: self.param(name) for name in self.client_parameters}
        try:
            tag, _, body = link.request(protocol.start(self.session, self.n, self.entries, self.inputs,
                                                       derivatives, info.control_period, info.name, params),
                                        self.timeout)
        except ControllerLost as exc:
            raise InvalidParameter(f"controller {self.spec!r} did not start the run: {exc}") from None
        if tag == protocol.ERROR:
            why = body.decode(errors="replace")
            raise InvalidParameter(f"controller {self.spec!r} refused the run: {why}")
        if tag != protocol.READY:
            raise InvalidParameter(f"controller {self.spec!r} replied {tag!r} to start, not "
                                   f"{protocol.READY!r}")

    def step(self, t, x13, x46, ref):
        tag, session, body = self.connection.request(
            protocol.step(self.session, t, x13, x46, ref), self.timeout)
        if tag == protocol.ERROR:
            raise RuntimeError(f"it replied an error: {body.decode(errors='replace')}")
        if tag != protocol.INPUT or session != self.session:
            raise RuntimeError(f"it replied {tag!r} for session {session} to a step of session "
                               f"{self.session}")
        return protocol.floats(body, self.inputs)


@cache
def remote_class(spec: str) -> type[RemoteController]:
    """The controller class of ``spec`` (``process:CMD`` or ``zmq:ENDPOINT``), from what the
    controller says of itself; one per spec in a process."""
    info = _describe(spec)
    parameters = {name: Parameter("", f"the controller's {name}", float(default), check=lambda v, s: None)
                  for name, default in info["parameters"].items()}
    parameters["reply_timeout"] = Parameter("s", "flatloops' wait for each reply", REPLY_TIMEOUT)  # > 0
    return type("RemoteController", (RemoteController,), {
        "name": spec, "description": info["description"] or f"{info['name'] or 'a controller'} over ZeroMQ",
        "systems": info["systems"], "spec": spec, "client_parameters": tuple(info["parameters"]),
        "parameters": parameters, "__module__": __name__, "__qualname__": f"RemoteController[{spec}]"})


def process_controller(command: str) -> type[RemoteController]:
    """``process:CMD``: the controller the command runs (see the module)."""
    return remote_class(f"process:{command}")


def zmq_controller(endpoint: str) -> type[RemoteController]:
    """``zmq:ENDPOINT``: the controller already running at ``endpoint`` (see the module)."""
    return remote_class(f"zmq:{endpoint}")
