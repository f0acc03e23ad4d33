"""``python -m bench export-fmu``: a built-in law as an FMI 2.0 co-simulation FMU (pythonfmu), so
that a Simulink or Modelica user runs it on a plant of their own.

    python -m bench export-fmu --controller flatness --system arm --out flatness-arm.fmu
    python -m bench arm --traj 3 --controller fmu:flatness-arm.fmu     # the built-in's rows

The FMU follows flatloops' variable convention (inputs x13[i], x46[i], p[i], v[i], a[i], outputs
u[j], the law's numeric parameters tunable; :mod:`flatloops.controllers.exported`); the law's
gains and control rate are fixed at export (--k1, --k2, ... and --rate). Its Python code imports
flatloops, so it runs where Python has flatloops and pythonfmu installed (pythonfmu's binary
runs the FMU's Python in the host's interpreter, or starts one).
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

from flatloops.controllers import resolve
from flatloops.errors import InvalidParameter
from flatloops.systems import SYSTEMS
from flatloops.util.io import ensure_writable

#: laws an FMU cannot carry, and why
NOT_EXPORTABLE = {"mpc": "it plans on the whole reference, and an FMU is given one instant of it"}


def script(controller: str, system: str, rate: float, gains: dict, params: dict,
           match: bool) -> tuple[str, str]:
    """``(class name, source)`` of the pythonfmu script of the law."""
    name = "flatloops_" + re.sub(r"\W", "_", f"{controller}_{system}")
    config = {"controller": controller, "system": system, "rate": float(rate), "gains": gains,
              "params": params, "match": match}
    return name, (f'"""flatloops\' {controller} for the {system}, exported by python -m bench '
                  'export-fmu."""\n\n'
                  "from flatloops.controllers.exported import ExportedLaw\n\n\n"
                  f"class {name}(ExportedLaw):\n"
                  f"    config = {config!r}\n")


def export(controller: str, system: str, out: Path, rate: float = 1000.0, k1=None, k2=None, k_more=None,
           params: dict | None = None, match: bool = True) -> Path:
    """Write the FMU of ``controller`` on ``system`` to ``out``; return its path."""
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise InvalidParameter('python -m bench export-fmu needs pythonfmu: pip install "flatloops[fmi]"') \
            from None
    spec = resolve(controller)
    if spec.source is None or spec.source != controller:
        raise InvalidParameter(f"--controller {controller!r}: give a name that resolves in the FMU's Python")
    if spec.label in NOT_EXPORTABLE:
        raise InvalidParameter(f"--controller {spec.label} cannot be exported: {NOT_EXPORTABLE[spec.label]}")
    spec.check_system(system)
    sys_ = SYSTEMS.get(system)
    params = {**{name: p.default for name, p in spec.parameters.items()
                 if not p.choices and not callable(p.default)}, **(params or {})}
    gains = {"k1": list(k1 or sys_.k1), "k2": list(k2 or sys_.k2),
             "more": [list(k or d) for k, d in zip(k_more or [None] * len(sys_.more_gains), sys_.more_gains,
                                                   strict=True)]}
    name, source = script(controller, system, rate, gains, {k: float(v) for k, v in params.items()}, match)
    with tempfile.TemporaryDirectory(prefix="flatloops-fmu-") as folder:
        path = Path(folder) / f"{name}.py"
        path.write_text(source)
        # pythonfmu's binary cannot hold two instances in one process: say so, and flatloops runs
        # each instance in a process of its own (flatloops.controllers.fmu_server)
        made = FmuBuilder.build_FMU(path, dest=folder, needsExecutionTool="true",
                                    canBeInstantiatedOnlyOncePerProcess="true")
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".part")
        Path(made).replace(partial)
        partial.replace(out)
    return out


def main(args: argparse.Namespace) -> int:
    ensure_writable(args.out, "--out")
    path = export(args.controller, args.system, args.out, args.rate, args.k1, args.k2, None, args.param,
                  not args.no_match)
    print(f"fmu: {path}  (run it: python -m bench {args.system} --traj 3 --controller fmu:{path})")
    return 0
