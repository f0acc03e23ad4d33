"""A controller in its own process, over flatloops' ZeroMQ protocol (version 1): the reference
client in Python. It needs pyzmq alone (no flatloops, no NumPy), so that it reads as the protocol
itself; examples/zmq-controller/client.c is the same in C.

    # flatloops starts it (the endpoint comes in FLATLOOPS_ENDPOINT):
    python -m bench arm --traj 3 --controller 'process:python examples/zmq-controller/client.py'
    # or it runs on its own and flatloops connects:
    python examples/zmq-controller/client.py tcp://127.0.0.1:5555 &
    python -m bench arm --traj 3 --controller zmq:tcp://127.0.0.1:5555

The law: u = kp (p - x13) + kd (v - x46) + ff a on the first n entries (parameters kp, kd, ff),
one state per session (run). ``--exit-at T`` and ``--hang-at T`` make it exit or stop answering
at the first step at or after T [s] (what flatloops must survive).
"""

from __future__ import annotations

import json
import os
import struct
import sys
import time

import zmq

VERSION = 1
PARAMETERS = {"kp": 10.0, "kd": 2.0, "ff": 1.0}


def reply(tag: bytes, session: int, body: bytes = b"") -> bytes:
    return struct.pack("<4sI", tag, session) + body


def text(body: bytes, offset: int) -> tuple[str, int]:
    (length,) = struct.unpack_from("<I", body, offset)
    return body[offset + 4:offset + 4 + length].decode(), offset + 4 + length


def serve(endpoint: str, exit_at: float | None = None, hang_at: float | None = None) -> None:
    socket = zmq.Context().socket(zmq.REP)
    socket.bind(endpoint)
    sessions: dict[int, dict] = {}  # session -> the run's dimensions and parameters
    while True:
        message = socket.recv()
        tag, session = struct.unpack_from("<4sI", message)
        body = message[8:]
        if tag == b"FLD1":  # describe
            info = {"name": "python-pd", "description": "a PD over ZeroMQ (the Python reference client)",
                    "parameters": PARAMETERS, "systems": None}
            socket.send(reply(b"FLI1", 0, json.dumps(info).encode()))
        elif tag == b"FLS1":  # start a run: its dimensions, period, system and parameters
            version, n, entries, inputs, derivatives, period = struct.unpack_from("<IIIIId", body)
            system, offset = text(body, 28)
            params, _ = text(body, offset)
            values = {**PARAMETERS, **json.loads(params)}
            if version != VERSION:
                why = f"protocol version {version}; this client speaks {VERSION}"
                socket.send(reply(b"FLE1", session, why.encode()))
            elif inputs != n:
                why = f"{system} has {inputs} inputs for n = {n}: not a PD's"
                socket.send(reply(b"FLE1", session, why.encode()))
            else:
                sessions[session] = {"n": n, "entries": entries, "d": derivatives, **values}
                socket.send(reply(b"FLR1", session))
        elif tag == b"FLT1":  # a step: t, x13, x46, p, v, a (jerk, snap) in; u out
            s = sessions[session]
            n, e = s["n"], s["entries"]
            values = struct.unpack(f"<{1 + 2 * e + (1 + s['d']) * n}d", body)
            t, x13, x46 = values[0], values[1:1 + e], values[1 + e:1 + 2 * e]
            p, v, a = (values[1 + 2 * e + i * n:1 + 2 * e + (i + 1) * n] for i in range(3))
            if exit_at is not None and t >= exit_at:
                os._exit(7)
            if hang_at is not None and t >= hang_at:
                time.sleep(3600)
            u = [s["kp"] * (p[i] - x13[i]) + s["kd"] * (v[i] - x46[i]) for i in range(n)]
            if s["ff"]:
                u = [u[i] + a[i] for i in range(n)]
            socket.send(reply(b"FLU1", session, struct.pack(f"<{n}d", *u)))
        elif tag == b"FLQ1":  # stop
            socket.send(reply(b"FLR1", session))
            if session == 0:
                return
            sessions.pop(session, None)
        else:
            socket.send(reply(b"FLE1", session, f"unknown message {tag!r}".encode()))


def main(argv: list[str]) -> None:
    args, options = [a for a in argv if not a.startswith("--")], {}
    for flag in ("--exit-at", "--hang-at"):
        if flag in argv:
            options[flag[2:].replace("-", "_")] = float(argv[argv.index(flag) + 1])
            args.remove(argv[argv.index(flag) + 1])
    endpoint = args[0] if args else os.environ["FLATLOOPS_ENDPOINT"]
    serve(endpoint, **options)


if __name__ == "__main__":
    main(sys.argv[1:])
