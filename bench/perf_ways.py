"""``python -m bench perf --ways``: what each way into the benchmark costs per control step, for the
same law: in process (a Python class), an FMU (the example C FMU, FMI 2.0 and 3.0, through FMPy),
another process over ZeroMQ (the C and Python reference clients, ipc and loopback tcp), and
flatness in process against flatness exported as an FMU (pythonfmu, in a process of its own).

Each figure is the median wall time of the controller's step over a run (arm, trajectory 3, 1 kHz;
the round trip included), the best of ``repeat`` runs, all in one process, and its ratio to the
in-process law. Targets: an FMU step within 3x the in-process Python law, a ZeroMQ round trip
under 100 us. The examples are built here (a C compiler; FMPy, pythonfmu, pyzmq: the extras fmi
and remote); a way whose tools are missing is left out with the reason.
"""

from __future__ import annotations

import importlib.util
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

from flatloops.controllers import Controller, Parameter
from flatloops.runner.evaluation import evaluate

FMU_TARGET, ZMQ_TARGET = 3.0, 100e-6  #: [ratio], [s]


class InProcessPD(Controller):
    """The examples' law (examples/fmu-controller/law.h, examples/zmq-controller) as a Python
    class: u = kp (p - x13) + kd (v - x46) + ff a on the first n entries. The reference here, and
    the tests' independent twin of the FMU and the clients."""

    name = "in-process-pd"
    parameters = {"kp": Parameter("", "", 10.0), "kd": Parameter("", "", 2.0),
                  "ff": Parameter("", "", 1.0, check=lambda v, s: None if v in (0, 1) else "0 or 1")}

    def __init__(self, setup):
        super().__init__(setup)
        self.kp, self.kd, self.ff = self.param("kp"), self.param("kd"), self.param("ff")

    def step(self, t, x13, x46, ref):
        n = len(ref.p)
        u = self.kp * (ref.p - x13[:n]) + self.kd * (ref.v - x46[:n])
        return u + ref.a if self.ff else u


def _examples() -> Path | None:
    for root in (Path.cwd(), Path(__file__).resolve().parent.parent):
        if (root / "examples" / "fmu-controller" / "build.py").exists():
            return root / "examples"
    return None


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.parent.name.replace("-", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _step_time(controller, duration: float, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        row = evaluate(controller, "arm", trajectories=[3], duration=duration)[0]
        if row["status"] != "ok" or not row["compute"]:
            raise RuntimeError(f"{controller}: {row['status']} {row['failure']}")
        best = min(best, row["compute"]["wall_median"])
    return best


def free_port() -> int:
    """A loopback TCP port free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ways(folder: Path) -> tuple[dict[str, object], dict[str, str]]:
    """The controllers to time, by label, and the ways left out with why."""
    found, missing = {"in-process Python class (the reference)": InProcessPD}, {}
    examples = _examples()
    if examples is None:
        return found, {"FMU, ZeroMQ": "no examples/ folder (run from a checkout)"}
    try:
        build = _load(examples / "fmu-controller" / "build.py")
        for fmi in (2, 3):
            path = build.build(folder / f"pd{fmi}.fmu", fmi, "pd")
            found[f"FMU, FMI {fmi}.0, C (FMPy, in process)"] = f"fmu:{path}"
    except (ImportError, OSError, subprocess.CalledProcessError) as exc:
        missing["FMU"] = f"cannot build the example FMU ({type(exc).__name__}: {exc})"
    try:
        import zmq  # noqa: F401

        client = _load(examples / "zmq-controller" / "build.py").build(folder / "client")
        found["ZeroMQ ipc, C client"] = f"process:{client}"
        found["ZeroMQ tcp loopback, C client"] = f"tcp://127.0.0.1:{free_port()}"  # started by measure
        python_client = examples / "zmq-controller" / "client.py"
        found["ZeroMQ ipc, Python client"] = f"process:{sys.executable} {python_client}"
    except (ImportError, OSError, subprocess.CalledProcessError) as exc:
        missing["ZeroMQ"] = f"cannot build the C client or import pyzmq ({type(exc).__name__}: {exc})"
    found["flatness in process"] = "flatness"
    try:
        from bench.export_fmu import export

        found["flatness exported as an FMU (pythonfmu, own process)"] = \
            f"fmu:{export('flatness', 'arm', folder / 'flatness-arm.fmu')}"
    except Exception as exc:  # a missing pythonfmu or pyzmq: the way is left out, said why
        missing["exported flatness"] = f"{type(exc).__name__}: {exc}"
    return found, missing


def measure(duration: float, repeat: int) -> tuple[dict[str, float], dict[str, str]]:
    """Seconds per step of each way, and the ways left out."""
    with tempfile.TemporaryDirectory(prefix="flatloops-ways-") as tmp:
        found, missing = ways(Path(tmp))
        out = {}
        for label, controller in found.items():
            server = None
            if isinstance(controller, str) and controller.startswith("tcp://"):
                client = Path(tmp) / "client"
                server = subprocess.Popen([str(client), controller])
                controller = f"zmq:{controller}"
            try:
                out[label] = _step_time(controller, duration, repeat)
            finally:
                if server is not None:
                    server.kill()
                    server.wait()
    return out, missing


def print_ways(duration: float, repeat: int) -> None:
    figures, missing = measure(duration, repeat)
    reference = figures["in-process Python class (the reference)"]
    flatness = figures.get("flatness in process")
    print(f"ways in: the controller's step [us] (arm, trajectory 3, {duration:g} s, best of {repeat}; "
          f"the same PD law unless named)")
    for label, seconds in figures.items():
        base = flatness if label.startswith("flatness exported") else reference
        note = ""
        if label.startswith("FMU"):
            note = f"   (target <= {FMU_TARGET:g}x: {'within' if seconds / base <= FMU_TARGET else 'OVER'})"
        elif label.startswith("ZeroMQ"):
            note = (f"   (target < {ZMQ_TARGET * 1e6:g} us: "
                    f"{'within' if seconds < ZMQ_TARGET else 'OVER'})")
        print(f"  {label:<56} {seconds * 1e6:8.2f}  ({seconds / base:.2f}x){note}")
    for what, why in missing.items():
        print(f"  {what}: left out, {why}")
