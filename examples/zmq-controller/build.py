"""Build the C reference client (client.c) against libzmq: the system's when its header is
installed (pkg-config libzmq), else the library pyzmq's wheel ships (client.c then declares the
few functions it calls).

    python examples/zmq-controller/build.py --out client
    python -m bench arm --traj 3 --controller 'process:./client'
"""

from __future__ import annotations

import argparse
import glob
import os
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent


def libzmq() -> list[str]:
    """The compiler's flags to link libzmq."""
    try:
        flags = subprocess.run(["pkg-config", "--cflags", "--libs", "libzmq"], capture_output=True, text=True,
                               check=True).stdout.split()
        return ["-DHAVE_ZMQ_H", *flags]
    except (OSError, subprocess.CalledProcessError):
        pass
    import zmq

    site = Path(zmq.__file__).resolve().parent.parent
    found = sorted(glob.glob(str(site / "pyzmq.libs" / "libzmq*.so*"))) or sorted(
        glob.glob(str(Path(zmq.__file__).resolve().parent / "libzmq*.so*")))
    if not found:
        raise SystemExit("no libzmq: install libzmq's development files or pyzmq")
    return [found[0], f"-Wl,-rpath,{Path(found[0]).parent}"]


def build(out: str | Path) -> Path:
    out = Path(out)
    command = [os.environ.get("CC", "cc"), "-O2", "-std=c99", "-ffp-contract=off", str(HERE / "client.c"),
               "-o", str(out), *libzmq()]
    subprocess.run(command, check=True)
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="client")
    print(build(p.parse_args().out))
