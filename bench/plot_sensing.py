"""``python -m bench plot --sensing``: the figures of docs/sensing.md, one per vehicle and one of
the Panda: the true state, the sensors' readings (at their times of validity) and the estimate
the controller received, from one run each (trajectory 3, flatness, seed 0):

- ``sensing-auv.png``: the AUV with the ``ekf`` (x, y with the acoustic fixes; psi with the IMU
  (its readings, in (-pi, pi], drawn by the unwrapped truth);
  u, v with the DVL's readings, 0.19 s late, dropouts missing; r with the gyro and its bias);
- ``sensing-rov.png``: the ROV with the ``ekf`` (x, z with the fix and the depth sensor; the
  attitude; u, w with the DVL);
- ``sensing-panda.png``: the Panda's joint 1 velocity as each manipulator estimator makes it
  from the quantized encoder, over the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.plot import _pyplot, _save, colour
from flatloops.parameters.sensors import SENSORS
from flatloops.runner.case import run_case

TRAJECTORY, SEED = 3, 0


def _vehicle(system: str, panels: list[tuple[str, int, str | None, int]], path: Path,
             duration: float) -> Path:
    """Panels of (title, state index, sensor, its entry) of one ekf run of ``system``."""
    plt = _pyplot()
    result = run_case(system, TRAJECTORY, duration=duration, scenarios=("sensing",), estimator="ekf",
                      seed=SEED)
    run = result.run
    truth = np.concatenate([run.x13, run.x46], axis=1)
    estimate = truth + np.concatenate([run.est_e13, run.est_e46], axis=1)
    labels = (*result.system.x13_labels, *result.system.x46_labels)
    rows_of = len(panels) // 2
    fig, axes = plt.subplots(rows_of, 2, figsize=(11, 2.4 * rows_of), constrained_layout=True, sharex=True)
    for ax, (title, index, sensor, entry) in zip(axes.flat, panels, strict=True):
        if sensor is not None:
            rows = run.readings[sensor]
            valid = rows[:, 2] > 0
            values = rows[valid, 3 + entry]
            if entry in SENSORS[system][[s.name for s in SENSORS[system]].index(sensor)].wrap:
                at = np.round(rows[valid, 1] * run.rate).astype(int)  # drawn beside the unwrapped truth
                values = values + 2 * np.pi * np.round((truth[at, index] - values) / (2 * np.pi))
            ax.plot(rows[valid, 1], values, ".", ms=2.5, color="0.55", label=f"{sensor} readings")
        ax.plot(run.t, truth[:, index], color=colour(0), lw=1.1, label="truth")
        ax.plot(run.t, estimate[:, index], color=colour(2), lw=0.9, ls="--", label="ekf estimate")
        ax.set(title=title, ylabel=labels[index])
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize="small", loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    rms = result.metrics
    fig.suptitle(f"{system}, trajectory {TRAJECTORY}, flatness with the ekf under sensing: tracking rms e13 "
                 f"{rms.rms_e13:.3g}, estimation rms {rms.est_rms_e13:.3g} (x13) / "
                 f"{rms.est_rms_e46:.3g} (x46)")
    return _save(fig, plt, path)


def auv_figure(path: Path) -> Path:
    return _vehicle("auv", [("x: truth, acoustic fixes (1 Hz), estimate", 0, "fix", 0),
                            ("y", 1, "fix", 1),
                            ("psi: the AHRS's heading (100 Hz)", 2, "imu", 0),
                            ("r: the gyro (its bias in the readings)", 5, "imu", 1),
                            ("u: the DVL (5 Hz, 0.19 s late, 5 % invalid)", 3, "dvl", 0),
                            ("v", 4, "dvl", 1)], path, 40.0)


def rov_figure(path: Path) -> Path:
    return _vehicle("rov", [("x: acoustic fixes (1 Hz)", 0, "fix", 0),
                            ("z: the depth sensor (10 Hz, 2 mm)", 2, "depth", 0),
                            ("phi: the AHRS", 3, "imu", 0),
                            ("psi: the AHRS's heading", 5, "imu", 2),
                            ("u: the DVL (5 Hz, 0.19 s late)", 6, "dvl", 0),
                            ("w: the DVL", 8, "dvl", 2)], path, 30.0)


def panda_figure(path: Path) -> Path:
    """Joint 1's velocity over 0.4 s of the steady part, each estimator's over the truth."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    window = None
    for i, name in enumerate(("filtered-difference", "joint-kf", "flat-kf")):
        run = run_case("panda", TRAJECTORY, duration=4.0, scenarios=("sensing",), estimator=name,
                       seed=SEED).run
        window = (run.t >= 3.0) & (run.t < 3.4)
        if i == 0:
            ax.plot(run.t[window], run.x46[window, 0], color="k", lw=1.6, label="truth")
        ax.plot(run.t[window], run.x46[window, 0] + run.est_e46[window, 0], color=colour(i + 1), lw=0.9,
                label=f"{name} (rms error {np.sqrt(np.mean(run.est_e46[window] ** 2)):.2g} rad/s)")
    ax.set(xlabel="t [s]", ylabel="dq1 [rad/s]",
           title="Panda joint 1: velocity estimated from the 1 kHz encoder (2 pi / 2^19 rad) under flatness")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return _save(fig, plt, path)


def figures(folder: Path) -> list[Path]:
    """Every figure of docs/sensing.md in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    return [auv_figure(folder / "sensing-auv.png"), rov_figure(folder / "sensing-rov.png"),
            panda_figure(folder / "sensing-panda.png")]
