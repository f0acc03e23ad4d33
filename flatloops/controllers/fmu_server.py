"""An FMU's own process: serves one FMU controller over flatloops' ZeroMQ protocol
(:mod:`flatloops.controllers.protocol`), for FMUs that can be instantiated only once per process
(``canBeInstantiatedOnlyOncePerProcess``, as pythonfmu's, and so ``python -m bench export-fmu``'s,
must be). :class:`~flatloops.controllers.fmu.FmuController` starts one per instance alive at
once::

    python -m flatloops.controllers.fmu_server PATH.fmu [--slot K]

(the endpoint in ``FLATLOOPS_ENDPOINT``). Each start of a run builds the FMU's controller afresh
(its one instance reset); each step is the controller's step.
"""

from __future__ import annotations

import gc
import json
import os
import sys

import numpy as np

from flatloops.controllers import fmu, protocol


def serve(path: str, endpoint: str) -> None:
    import zmq

    from flatloops.controllers.base import Setup
    from flatloops.trajectories.base import Reference, Reference4

    fmu.SERVING = True
    cls = fmu.fmu_controller(path)
    socket = zmq.Context().socket(zmq.REP)
    socket.bind(endpoint)
    law, shape, kind = None, None, None
    while True:
        tag, session, body = protocol.split(socket.recv())
        try:
            if tag == protocol.DESCRIBE:
                info = {"name": cls.name, "description": cls.description, "systems": None,
                        "parameters": {name: p.default for name, p in cls.parameters.items()}}
                socket.send(protocol.head(protocol.INFO, 0) + json.dumps(info).encode())
            elif tag == protocol.START:
                run = protocol.read_start(body)
                law = None
                gc.collect()  # the last run's instance back to the pool: its one instance is reused
                law = cls(Setup.of(run["system"], rate=1.0 / run["period"], params=run["params"]))
                shape = (run["n"], run["entries"], run["derivatives"])
                kind = Reference if run["derivatives"] == 2 else Reference4
                socket.send(protocol.head(protocol.READY, session))
            elif tag == protocol.STEP:
                t, x13, x46, reference = protocol.read_step(body, *shape)
                u = np.asarray(law.step(t, x13, x46, kind(*reference)), "<f8")
                socket.send(protocol.head(protocol.INPUT, session) + u.tobytes())
            elif tag == protocol.STOP:
                socket.send(protocol.head(protocol.READY, session))
                if session == 0:
                    return
            else:
                socket.send(protocol.head(protocol.ERROR, session) + f"unknown message {tag!r}".encode())
        except Exception as exc:  # the run's failure, told to flatloops in one line
            socket.send(protocol.head(protocol.ERROR, session) + f"{type(exc).__name__}: {exc}".encode())


if __name__ == "__main__":
    serve(sys.argv[1], os.environ["FLATLOOPS_ENDPOINT"])
