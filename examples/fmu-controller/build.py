"""Build the example controller FMU: a co-simulation FMU of FMI 2.0 or 3.0 from the C sources
beside this file, against the FMI headers FMPy ships, following flatloops' variable convention.

    python examples/fmu-controller/build.py --fmi 2 --law pd --out pd-arm.fmu
    python -m bench arm --traj 3 --controller fmu:pd-arm.fmu --param kp=400 --param kd=40

Laws (law.h): ``pd`` (u = kp (p - x13) + kd (v - x46) + ff a; parameters kp, kd [Real] and ff
[Boolean]), ``passthrough`` (u = x13 of the same instant) and ``delay`` (u = x13 of the instant
before): those two pin flatloops' timing convention; ``crash``, the PD that aborts its process at
t = 0.05 s (a suite must lose only its rows). ``--entries``, ``--n``, ``--outputs``:
the system's state entries per half, reference dimension and inputs (3, 3, 3 for the arm and
the AUV). ``--omit-output`` and ``--extra-input NAME`` make FMUs flatloops must refuse.

Needs a C compiler (``cc``) and FMPy (``pip install "flatloops[fmi]"``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
#: value references of law.h
VR = {"x13": 1, "x46": 101, "p": 201, "v": 301, "a": 401, "u": 501}
LAW_INPUTS = {"pd": ("x13", "x46", "p", "v", "a"), "passthrough": ("x13",), "delay": ("x13",),
              "crash": ("x13", "x46", "p", "v")}
PARAMETERS = (("kp", 1001, "Real", "10.0", "N m/rad", "proportional gain"),
              ("kd", 1002, "Real", "2.0", "N m s/rad", "derivative gain"),
              ("ff", 1003, "Boolean", "true", "", "add the reference's acceleration"))


def variables(law: str, entries: int, n: int, outputs: int, omit_output: bool, extra_input: str | None):
    """(name, value reference, causality, type, start, unit, description) of every variable."""
    out = []
    for source in LAW_INPUTS[law]:
        size = entries if source in ("x13", "x46") else n
        out += [(f"{source}[{i + 1}]", VR[source] + i, "input", "Real", "0.0", "", "") for i in range(size)]
    if extra_input:
        out.append((extra_input, 901, "input", "Real", "0.0", "", "an input outside the convention"))
    count = outputs - 1 if omit_output else outputs
    out += [(f"u[{j + 1}]", VR["u"] + j, "output", "Real", None, "", "") for j in range(count)]
    if law in ("pd", "crash"):
        out += [(name, vr, "parameter", kind, start, unit, text)
                for name, vr, kind, start, unit, text in PARAMETERS]
    return out


def description_2(identifier: str, token: str, variables: list) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{token}" '
             'variableNamingConvention="structured" numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{identifier}" '
             'canHandleVariableCommunicationStepSize="true"/>',
             "  <ModelVariables>"]
    for name, vr, causality, kind, start, _unit, text in variables:
        variability = ("tunable" if causality == "parameter" else "discrete" if kind == "Boolean"
                       else "continuous")
        start_attr = f' start="{start}"' if start is not None else ""
        lines += [f"    <ScalarVariable name={quoteattr(name)} valueReference=\"{vr}\" "
                  f"causality=\"{causality}\" variability=\"{variability}\" description={quoteattr(text)}>",
                  f"      <{kind}{start_attr}/>", "    </ScalarVariable>"]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i + 1}"/>' for i, v in enumerate(variables) if v[2] == "output"]
    lines += ["    </Outputs>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def description_3(identifier: str, token: str, variables: list) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="3.0" modelName="{identifier}" instantiationToken="{token}" '
             'variableNamingConvention="structured">',
             f'  <CoSimulation modelIdentifier="{identifier}" '
             'canHandleVariableCommunicationStepSize="true"/>',
             "  <ModelVariables>",
             '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>']
    for name, vr, causality, kind, start, _unit, text in variables:
        kind3 = "Float64" if kind == "Real" else kind
        variability = ' variability="tunable"' if causality == "parameter" else (
            ' variability="discrete"' if kind == "Boolean" else "")
        start_attr = f' start="{start}"' if start is not None else ""
        lines.append(f"    <{kind3} name={quoteattr(name)} valueReference=\"{vr}\" causality=\"{causality}\""
                     f"{variability}{start_attr} description={quoteattr(text)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    lines += [f'    <Output valueReference="{v[1]}"/>' for v in variables if v[2] == "output"]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def build(out: str | Path, fmi: int = 2, law: str = "pd", entries: int = 3, n: int = 3, outputs: int = 3,
          omit_output: bool = False, extra_input: str | None = None, identifier: str | None = None) -> Path:
    """Compile and zip the FMU into ``out``; return its path."""
    import fmpy

    out = Path(out)
    identifier = identifier or f"flatloops_{law}"
    headers = Path(fmpy.__file__).parent / "c-code"
    platform = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"flatloops/{law}/{fmi}/{entries}/{n}/{outputs}")) + "}"
    chosen = variables(law, entries, n, outputs, omit_output, extra_input)
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{identifier}.so"
        flags = [f"-DENTRIES={entries}", f"-DN={n}", f"-DM={outputs}", f"-DLAW_{law.upper()}",
                 *(["-DFMI3"] if fmi == 3 else [])]
        sources = [HERE / f"fmi{fmi}.c", HERE / "stubs.c"]
        # -ffp-contract=off: no fused multiply-add, so that the law's arithmetic is NumPy's, bitwise
        command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O2", "-ffp-contract=off", "-std=c99",
                   f"-I{headers}", f"-I{HERE}", *flags, *map(str, sources), "-o", str(library)]
        subprocess.run(command, check=True)
        text = (description_2 if fmi == 2 else description_3)(identifier, token, chosen)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".part")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", text)
            z.write(library, f"binaries/{platform}/{identifier}.so")
        partial.replace(out)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    p.add_argument("--law", choices=sorted(LAW_INPUTS), default="pd")
    p.add_argument("--entries", type=int, default=3)
    p.add_argument("--n", type=int, default=3)
    p.add_argument("--outputs", type=int, default=3)
    p.add_argument("--omit-output", action="store_true")
    p.add_argument("--extra-input", default=None)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    print(build(a.out, a.fmi, a.law, a.entries, a.n, a.outputs, a.omit_output, a.extra_input))


if __name__ == "__main__":
    main()
