"""``python -m bench plot --real-loop``: the figures of docs/real-loop.md, each model of the
real loop drawn from the code the plant runs, against its source.

- ``real-friction.png``: the friction torque MuJoCo applies to the Panda (M times the change of
  qacc it causes, at a sweep of each joint's velocity) over Gaz et al.'s formula;
- ``real-t200.png``: the thrust the T200 model delivers for every ESC command at 12, 16 and
  20 V over Blue Robotics' published 16 V points, and what the vehicle gets for the thrust it
  asks for (the nominal inverse map, its 4-us rounding and the dead band);
- ``real-lag.png``: step responses of the actuators: the arms' motor lag, the T200's thrust lag
  and libfranka's filter with its rate limit, for a step of the command at t = 0.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from bench.plot import _pyplot, _save, colour
from flatloops.parameters import t200
from flatloops.parameters.friction import PANDA_GAZ
from flatloops.parameters.robots import ROBOTS
from flatloops.plants.actuators import curve, nominal_command

PANDA_HOME = ROBOTS["panda"].home  #: [rad]


def friction_figure(path: Path) -> Path:
    from flatloops.systems import SYSTEMS

    plt = _pyplot()
    panda = SYSTEMS.get("panda")
    plain, rough = panda.plant(), panda.plant(friction=PANDA_GAZ)
    speeds = np.linspace(-1.5, 1.5, 61)
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    try:
        mass = np.zeros((7, 7))
        for j in range(7):
            measured = []
            for v in speeds:
                qd = np.zeros(7)
                qd[j] = v
                plain.reset(np.array(PANDA_HOME), qd)
                rough.reset(np.array(PANDA_HOME), qd)
                mujoco.mj_fullM(plain.model, plain.data, mass)
                measured.append(-(mass @ (rough.data.qacc - plain.data.qacc))[j])
            p1, p2, p3 = PANDA_GAZ.phi1[j], PANDA_GAZ.phi2[j], PANDA_GAZ.phi3[j]
            fine = np.linspace(-1.5, 1.5, 400)
            ax.plot(fine, p1 / (1 + np.exp(-p2 * (fine + p3))) - p1 / (1 + np.exp(-p2 * p3)), color=colour(j),
                    lw=1.2, label=f"joint {j + 1}")
            ax.plot(speeds, measured, "o", color=colour(j), ms=3)
    finally:
        rough.close()
    ax.set(xlabel="joint velocity [rad/s]", ylabel="friction torque tau_f [N m]",
           title="Panda: friction MuJoCo applies (dots, M dqacc) over Gaz et al. 2019 (lines)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    return _save(fig, plt, path)


def t200_figure(path: Path) -> Path:
    plt = _pyplot()
    pwm = np.array(t200.PWM, float)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    for i, volts in enumerate((12.0, 16.0, 20.0)):
        left.plot(pwm, curve(volts), color=colour(i), lw=1.2, label=f"model, {volts:g} V")
    left.plot(pwm, np.array(t200.thrust_kgf(16.0)) * t200.KGF, "k.", ms=3, label="published, 16 V")
    left.set(xlabel="ESC command [us]", ylabel="thrust [N]", title="T200: thrust per command")
    asked = np.linspace(-45, 55, 2001)
    got = np.interp(nominal_command(asked), pwm, curve(16.0))
    right.plot(asked, got, color=colour(1), lw=1.2, label="delivered at 16 V")
    right.plot(asked, asked, "k:", lw=0.8, label="asked")
    inset = right.inset_axes((0.55, 0.1, 0.4, 0.35))
    near = np.abs(asked) < 2
    inset.plot(asked[near], got[near], color=colour(1), lw=1.0)
    inset.plot(asked[near], asked[near], "k:", lw=0.8)
    inset.set_title("near zero: band, 4-us steps", fontsize="small")
    right.set(xlabel="thrust asked [N]", ylabel="thrust delivered [N]",
              title="nominal inverse map (16 V), rounded to 4 us")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    return _save(fig, plt, path)


def lag_figure(path: Path) -> Path:
    from flatloops.scenarios import ACTUATORS
    from flatloops.systems import SYSTEMS

    plt = _pyplot()
    period, steps = 1e-3, 150
    t = np.arange(steps + 1) * period
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    shown = [("arm motor lag (1.6 ms), 10 N m step", "arm", 10.0),
             ("Panda, libfranka 100 Hz filter + 1000 N m/s, 40 N m step", "panda", 40.0),
             ("ROV T200 thrust lag (30 ms), 1700 us step", "rov", float(curve(16.0)[t200.PWM.index(1700)]))]
    for i, (label, system, size) in enumerate(shown):
        m = len(SYSTEMS.get(system).u_labels)  # the system's inputs; the step on the first
        stage = ACTUATORS[system].stage(1, m, period)
        out = []
        for k in range(steps + 1):
            u = np.zeros((1, m))
            if k:
                u[0, 0] = size
            out.append(stage(u, slice(None))[0, 0] / size)
        ax.plot(t * 1e3, out, ".-", color=colour(i), ms=2, lw=1.0, label=label)
    tau = ACTUATORS["rov"].tau
    ax.plot(t * 1e3, 1 - np.exp(-t / tau), "k:", lw=0.8, label="1 - exp(-t / 30 ms)")
    ax.set(xlabel="t [ms]", ylabel="delivered / commanded", title="Actuators: step responses at 1 kHz")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="lower right")
    return _save(fig, plt, path)


def figures(folder: Path) -> list[Path]:
    """Every figure of the real loop in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    return [friction_figure(folder / "real-friction.png"), t200_figure(folder / "real-t200.png"),
            lag_figure(folder / "real-lag.png")]
