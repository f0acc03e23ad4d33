"""Rerun recordings of finished runs: headless, to an ``.rrd`` file with a prepared layout.

Everything is sent as columns on the ``sim_time`` timeline once the run is over (one
``send_columns`` call per entity, not one log call per step), so recording costs a few
milliseconds per run. Entity paths, for system ``S`` with ``n`` axes:

- ``S/state/x{i}``: measured state and its setpoint (two series), i = 1..2n; for the stage-1
  states the setpoint is the reference :math:`x_{13}^d`, for stage 2 the virtual control
  :math:`x_{46}^*` (paper Figs. 3-18 a);
- ``S/input/u{i}``: control inputs; ``S/lyapunov/V``: V of Eq. 45 (Figs. 3-10 b);
- ``S/error/e13``, ``S/error/e46``: the tracking errors, one series per axis;
- ``S/estimates/NAME/i``: entry i of each estimate the controller reports (``ControlOutput.
  estimates``: ``input_disturbance``, ``parameters``), beside the truth where there is one (the
  ``bias`` scenario's input disturbance, the plant's inertial parameters);
- ``S/sensing/x{i}`` (under ``sensing``): the true state beside the estimate the controller
  received, i = 1..2n; ``S/sensing/readings/NAME/j``: entry j of sensor NAME's valid readings at
  their times of validity (the ``sensing`` tab);
- ``S/scene`` (3D) and ``S/plane`` (seen from above, y up): the plant drawn over time (at most
  :data:`SCENE_HZ` frames per second) with the measured and desired paths of its tool (arm) or
  centre (AUV, ROV), as the paper's Figs. 11-18 b; the ROV's with an arrow per thruster
  (``S/scene/thrust``, 1 cm per newton) in its NED frame (z down);
- ``S/summary``: the run's settings and metrics as a Markdown table, and the versions that made
  it (``S/provenance`` holds them as JSON, :mod:`flatloops.util.provenance`).

The file is written under a temporary name and renamed when complete, with Ctrl-C held off
meanwhile, so the named file is always a whole recording.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from flatloops.runner.sim import Run
from flatloops.util.interrupts import deferred_interrupt
from flatloops.util.io import temporary_path
from flatloops.util.provenance import describe, provenance

APP_ID = "flatloops"
SCENE_HZ = 50.0  #: the rate of the 3D scene in a recording [Hz]
MEASURED = [31, 119, 180]  # blue, as the paper's figures
SETPOINT = [214, 39, 40]  # red
ESTIMATE = [44, 160, 44]  # green
READING = [127, 127, 127]  # grey


class Scene(NamedTuple):
    """The plant drawn over time, world frame [m]: ``outline[j]`` (k, 3) is a polyline of the
    plant at ``t[j]`` [s] (arm: base to tool; AUV: the hull with its bow); ``path[j]`` is the
    point whose path is drawn (arm: end effector; AUV: hull centre) and ``path_ref[j]`` where it
    should be."""

    t: np.ndarray
    outline: np.ndarray
    path: np.ndarray
    path_ref: np.ndarray
    #: thrust arrows (origins, vectors), each (len(t), thrusters, 3) [m], or None (the ROV's)
    arrows: tuple[np.ndarray, np.ndarray] | None = None
    down: bool = False  #: whether the world's z axis points down (NED: the ROV)


def blueprint(system: str, n: int, n_inputs: int | None = None, sensing: bool = False) -> rrb.Blueprint:
    """The layout of the paper's figures: states against setpoints; inputs and V; the plant
    (``sensing``: a tab of truth, readings and estimate)."""
    states = rrb.Grid(
        *[rrb.TimeSeriesView(origin=f"/{system}/state/x{i}", name=f"x{i}") for i in range(1, 2 * n + 1)],
        grid_columns=2,
        name="states vs setpoints",
    )
    inputs = rrb.Grid(
        *[rrb.TimeSeriesView(origin=f"/{system}/input/u{i}", name=f"u{i}")
          for i in range(1, (n if n_inputs is None else n_inputs) + 1)],
        rrb.TimeSeriesView(origin=f"/{system}/lyapunov", name="Lyapunov V"),
        grid_columns=2,
        name="inputs and V",
    )
    scene = rrb.Tabs(
        rrb.Spatial2DView(origin=f"/{system}/plane", name="xy plane"),
        rrb.Spatial3DView(origin=f"/{system}/scene", name=f"{system} 3D"),
        rrb.TimeSeriesView(origin=f"/{system}/error", name="errors"),
        rrb.TextDocumentView(origin=f"/{system}/summary", name="summary"),
        *([rrb.TimeSeriesView(origin=f"/{system}/sensing", name="truth, readings, estimate")]
          if sensing else []),
    )
    return rrb.Blueprint(
        rrb.Horizontal(states, rrb.Vertical(inputs, scene, row_shares=[1, 1]), column_shares=[3, 2]),
        collapse_panels=True,
    )


def _time_column(t: np.ndarray) -> rr.TimeColumn:
    """Times [s] on the ``sim_time`` timeline, rounded to whole nanoseconds (Rerun truncates a
    float second count, which would put 1.025 s at 1.024999999 s)."""
    return rr.TimeColumn("sim_time", duration=np.round(np.asarray(t) * 1e9).astype("timedelta64[ns]"))


def _series(rec: rr.RecordingStream, path: str, times: rr.TimeColumn, values: np.ndarray,
            names: list[str], colors: list[list[int]] | None = None) -> None:
    rec.log(path, rr.SeriesLines(names=names, colors=colors), static=True)
    rec.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=values))


def log_run(rec: rr.RecordingStream, system: str, run: Run, labels: dict[str, tuple[str, ...]],
            scene: Scene | None = None, summary: str = "", truth: dict | None = None) -> None:
    """Send every series of ``run`` to ``rec`` (see the module docstring for the paths).

    Args:
        labels: ``x13``, ``x46``, ``u`` axis labels with units.
        scene: the plant drawn over time, or None.
        summary: Markdown shown in the summary tab.
        truth: the true values of the controller's estimates by name (the injected input
            disturbance, the plant's inertial parameters), logged beside them.
    """
    times = _time_column(run.t)
    n, m = run.x13.shape[1], run.x13_ref.shape[1]  # state halves; the reference's axes
    colors = [MEASURED, SETPOINT]
    for i in range(n):  # the flat output's axes with their setpoints, the others (rotors) alone
        if i < m:
            _series(rec, f"{system}/state/x{i + 1}", times,
                    np.column_stack([run.x13[:, i], run.x13_ref[:, i]]),
                    [f"x{i + 1} = {labels['x13'][i]}", f"x{i + 1} reference"], colors)
            _series(rec, f"{system}/state/x{n + i + 1}", times,
                    np.column_stack([run.x46[:, i], run.x46_star[:, i]]),
                    [f"x{n + i + 1} = {labels['x46'][i]}", f"x{n + i + 1}* virtual control"], colors)
        else:
            _series(rec, f"{system}/state/x{i + 1}", times, run.x13[:, i : i + 1],
                    [f"x{i + 1} = {labels['x13'][i]}"], [MEASURED])
            _series(rec, f"{system}/state/x{n + i + 1}", times, run.x46[:, i : i + 1],
                    [f"x{n + i + 1} = {labels['x46'][i]}"], [MEASURED])
    for i in range(run.u.shape[1]):  # the inputs (the ROV has 8 thrusters for its 6 axes)
        _series(rec, f"{system}/input/u{i + 1}", times, run.u[:, i : i + 1],
                [f"u{i + 1} = {labels['u'][i]}"], [MEASURED])
    _series(rec, f"{system}/lyapunov/V", times, run.lyapunov[:, None], ["V"], [SETPOINT])
    _series(rec, f"{system}/error/e13", times, run.e13, [f"e13[{i + 1}]" for i in range(m)])
    _series(rec, f"{system}/error/e46", times, run.e46, [f"e46[{i + 1}]" for i in range(m)])
    for name, values in run.estimates.items():  # the controller's estimates, beside the truth
        values = values.reshape(len(values), -1)
        true = (truth or {}).get(name)
        if true is None and name == "input_disturbance":
            true = run.input_bias
        for i in range(values.shape[1]):
            if true is not None and i < len(true):
                _series(rec, f"{system}/estimates/{name}/{i + 1}", times,
                        np.column_stack([values[:, i], np.full(len(values), true[i])]),
                        [f"{name}[{i + 1}] estimate", f"{name}[{i + 1}] true"], colors)
            else:
                _series(rec, f"{system}/estimates/{name}/{i + 1}", times, values[:, i : i + 1],
                        [f"{name}[{i + 1}] estimate"], [MEASURED])
    if run.est_e13 is not None and len(run.x13) == len(run.est_e13):
        _log_sensing(rec, system, run, labels, times)
    if scene is not None:
        _log_scene(rec, system, scene)
    made = f"Made with {describe(provenance())}.\n"  # every recording says what made it
    summary = f"{summary.rstrip()}\n\n{made}" if summary else made
    rec.log(f"{system}/summary", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log(f"{system}/provenance", rr.TextDocument(json.dumps(provenance())), static=True)


def _log_sensing(rec: rr.RecordingStream, system: str, run: Run, labels: dict, times) -> None:
    """The true state beside the estimate, and every sensor's valid readings at their times of
    validity (``S/sensing``)."""
    n = run.x13.shape[1]
    halves = ((0, run.x13, run.est_e13, labels["x13"]), (n, run.x46, run.est_e46, labels["x46"]))
    for half, true, error, names in halves:
        for i in range(n):
            _series(rec, f"{system}/sensing/x{half + i + 1}", times,
                    np.column_stack([true[:, i], true[:, i] + error[:, i]]),
                    [f"{names[i]} true", f"{names[i]} estimate"], [MEASURED, ESTIMATE])
    reading_labels = run.info.get("reading_labels", {})
    for name, rows in (run.readings or {}).items():
        valid = rows[:, 2] > 0
        if not valid.any():
            continue
        at = _time_column(rows[valid, 1])
        names = reading_labels.get(name, ())
        for j in range(rows.shape[1] - 3):
            label = names[j] if j < len(names) else f"{j + 1}"
            _series(rec, f"{system}/sensing/readings/{name}/{j + 1}", at, rows[valid, 3 + j : 4 + j],
                    [f"{name}: {label}"], [READING])


def _log_scene(rec: rr.RecordingStream, system: str, scene: Scene) -> None:
    """The plant over time in 3D (``S/scene``) and seen from above (``S/plane``, y up)."""
    times = [_time_column(scene.t)]
    frames, k = scene.outline, scene.outline.shape[1]
    ones = [1] * len(frames)
    rec.send_columns(f"{system}/scene/body", indexes=times,
                     columns=rr.LineStrips3D.columns(strips=frames).partition(ones))
    rec.send_columns(f"{system}/scene/points", indexes=times,
                     columns=rr.Points3D.columns(positions=frames.reshape(-1, 3)).partition(
                         [k] * len(frames)))
    if scene.down:  # NED: the viewer shows depth downwards
        rec.log(f"{system}/scene", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
    if scene.arrows is not None:  # one arrow per thruster, its length the thrust
        origins, vectors = scene.arrows
        count = origins.shape[1]
        rec.send_columns(f"{system}/scene/thrust", indexes=times,
                         columns=rr.Arrows3D.columns(origins=origins.reshape(-1, 3),
                                                     vectors=vectors.reshape(-1, 3)).partition(
                             [count] * len(origins)))
    rec.log(f"{system}/scene/path", rr.LineStrips3D([scene.path], colors=[MEASURED]), static=True)
    rec.log(f"{system}/scene/reference", rr.LineStrips3D([scene.path_ref], colors=[SETPOINT]), static=True)
    # 2D views draw y down: flip it so that the plane reads as the paper's xy plots
    rec.log(f"{system}/plane/xy", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    rec.send_columns(f"{system}/plane/xy/body", indexes=times,
                     columns=rr.LineStrips2D.columns(strips=frames[:, :, :2]).partition(ones))
    rec.log(f"{system}/plane/xy/path", rr.LineStrips2D([scene.path[:, :2]], colors=[MEASURED]), static=True)
    rec.log(f"{system}/plane/xy/reference", rr.LineStrips2D([scene.path_ref[:, :2]], colors=[SETPOINT]),
            static=True)


def write_recording(path: str | Path, system: str, run: Run, labels: dict[str, tuple[str, ...]],
                    scene: Scene | None = None, summary: str = "", recording_id: str | None = None,
                    truth: dict | None = None) -> Path:
    """Write ``run`` to the Rerun file ``path`` (complete or not at all); return the path.

    ``recording_id`` (default: a fresh UUID) is the recording's id in Rerun; the command line
    gives the run's id, which its JSON also carries, so that the pair can be matched."""
    path = Path(path)
    tmp = temporary_path(path)
    with deferred_interrupt():
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id or str(uuid.uuid4()))
        try:
            rec.save(tmp, default_blueprint=blueprint(system, run.x13.shape[1], run.u.shape[1],
                                                      run.est_e13 is not None))
            log_run(rec, system, run, labels, scene, summary, truth)
            rec.disconnect()
            os.replace(tmp, path)
        except BaseException:
            rec.disconnect()
            tmp.unlink(missing_ok=True)
            raise
    return path
