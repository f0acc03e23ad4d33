r"""The wire protocol between flatloops and a controller in another process (version 1).

Lock-step request and reply over ZeroMQ: flatloops is the requester (a ``REQ`` socket that
connects), the controller the replier (a ``REP`` socket that binds the endpoint: ``tcp://127.0.0.1:
PORT`` or ``ipc://PATH``). Every message is one frame; every number little-endian; every message
opens with a 4-byte tag and a ``uint32`` session (the run it belongs to: flatloops may interleave
several runs on one connection, each its own session, and reuses a session number once its run
ended). ``f64[k]``: k IEEE float64 values.

=================  ========  =====================================================================
message            tag       body after (tag, session)
=================  ========  =====================================================================
describe           ``FLD1``  (nothing; session 0). Reply ``FLI1``: UTF-8 JSON ``{"name": str,
                             "description": str, "parameters": {name: default number},
                             "systems": [names] or null}``
start (reset)      ``FLS1``  ``uint32`` version (1), n, entries, inputs, derivatives d (2, or 4 on
                             the elastic arms); ``f64`` period T [s];
                             ``uint32`` length + UTF-8 system name; ``uint32`` length + UTF-8 JSON
                             of the parameters ``{name: number}`` (every declared one, defaults
                             filled in). Reply ``FLR1`` (ready). A new run of a session starts so:
                             the controller resets that session's state.
step               ``FLT1``  ``f64`` t [s], ``f64[entries]`` x13, ``f64[entries]`` x46, then
                             ``f64[n]`` for each of p, v, a (and jerk, snap when d = 4): the
                             measured state and the reference with its d derivatives.
                             Reply ``FLU1``: ``f64[inputs]`` u, the input held over [t, t + T)
stop               ``FLQ1``  (session 0: the controller process may exit). Reply ``FLR1``
error (a reply)    ``FLE1``  UTF-8 message: the request failed (a bad parameter at start, a
                             failure in a step); flatloops reports it in one line
=================  ========  =====================================================================

n is the reference's dimension, entries the state's per half (n, or 2n on the elastic arms) and
inputs the system's inputs (n; the ROV's 8). The reference clients, ``examples/zmq-controller``
(Python and C), implement it in a page each.
"""

from __future__ import annotations

import json
import struct

import numpy as np

VERSION = 1
DESCRIBE, INFO, START, READY = b"FLD1", b"FLI1", b"FLS1", b"FLR1"
STEP, INPUT, STOP, ERROR = b"FLT1", b"FLU1", b"FLQ1", b"FLE1"
_HEAD = struct.Struct("<4sI")


def head(tag: bytes, session: int) -> bytes:
    return _HEAD.pack(tag, session)


def split(message: bytes) -> tuple[bytes, int, bytes]:
    """``(tag, session, body)`` of ``message``."""
    if len(message) < _HEAD.size:
        raise ValueError(f"a message of {len(message)} bytes has no header")
    tag, session = _HEAD.unpack_from(message)
    return tag, session, message[_HEAD.size:]


def _text(value: str) -> bytes:
    data = value.encode()
    return struct.pack("<I", len(data)) + data


def start(session: int, n: int, entries: int, inputs: int, derivatives: int, period: float, system: str,
          params: dict) -> bytes:
    return (head(START, session) + struct.pack("<IIIIId", VERSION, n, entries, inputs, derivatives, period)
            + _text(system) + _text(json.dumps(params, sort_keys=True)))


def read_start(body: bytes) -> dict:
    """The fields of a start message's ``body`` (what :func:`start` wrote)."""
    version, n, entries, inputs, derivatives, period = struct.unpack_from("<IIIIId", body)
    system, offset = _read_text(body, 28)
    params, _ = _read_text(body, offset)
    return {"version": version, "n": n, "entries": entries, "inputs": inputs, "derivatives": derivatives,
            "period": period, "system": system, "params": json.loads(params)}


def _read_text(body: bytes, offset: int) -> tuple[str, int]:
    (length,) = struct.unpack_from("<I", body, offset)
    return body[offset + 4:offset + 4 + length].decode(), offset + 4 + length


def step(session: int, t: float, x13, x46, ref) -> bytes:
    """A step at ``t`` [s] of state ``(x13, x46)`` and reference ``ref`` (p, v, a[, jerk, snap])."""
    return head(STEP, session) + np.concatenate([[t], x13, x46, *ref]).astype("<f8").tobytes()


def read_step(body: bytes, n: int, entries: int,
              derivatives: int) -> tuple[float, np.ndarray, np.ndarray, list]:
    """``(t, x13, x46, [p, v, a, ...])`` of a step message's ``body`` (what :func:`step` wrote)."""
    values = floats(body, 1 + 2 * entries + (1 + derivatives) * n)
    first = 1 + 2 * entries
    reference = [values[first + i * n:first + (i + 1) * n] for i in range(1 + derivatives)]
    return float(values[0]), values[1:1 + entries], values[1 + entries:1 + 2 * entries], reference


def floats(body: bytes, count: int) -> np.ndarray:
    """``count`` float64 values of ``body`` (refused when it has another number)."""
    if len(body) != 8 * count:
        raise ValueError(f"expected {count} float64 values ({8 * count} bytes), got {len(body)} bytes")
    return np.frombuffer(body, "<f8").astype(float)
