"""The one reader and writer of results files: ``results.jsonl`` (one row per finished run,
appended and synced line by line) and ``suite.json`` beside it (the settings its rows were run
with).

Nothing is lost: a row is appended as one line and synced before the next is written, so an
interruption can leave at most a torn *last* line (no newline at its end). :func:`read_results`
drops such a line (and :func:`drop_torn_tail` cuts it off the file, keeping every byte before
it); any other unreadable line, a row of the wrong shape or a file that is not a results file is
an error naming the file and the line, and the file is left untouched. No code path rewrites a
results file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import NamedTuple

from flatloops.errors import InvalidParameter
from flatloops.util.io import write_json
from flatloops.util.provenance import provenance

RESULTS, MANIFEST = "results.jsonl", "suite.json"
MANIFEST_FORMAT = "flatloops-suite/1"
#: What every row has (see :mod:`flatloops.runner.evaluation`).
ROW_KEYS = ("system", "controller", "scenario", "trajectory", "seed", "status", "metrics", "failure",
            "wall_time")


class Results(NamedTuple):
    """The rows of a results file, and the byte length of its complete lines (less than the
    file's size when the last line is torn)."""

    rows: list[dict]
    complete_bytes: int
    torn: bool


def read_results(path: str | Path) -> Results:
    """The rows of ``path`` (none when it does not exist); see the module docstring."""
    path = Path(path)
    if not path.exists():
        return Results([], 0, False)
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1  # bytes of complete lines
    rows = []
    for number, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        where = f"{path} line {number}"
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InvalidParameter(f"{where} is not JSON; this is not a whole results file (fix or move "
                                   "it; nothing was changed)") from None
        missing = [k for k in ROW_KEYS if not isinstance(row, dict) or k not in row]
        if missing:
            raise InvalidParameter(f"{where} is not a results row (no {missing[0]!r}); fix or move the "
                                   "file (nothing was changed)")
        rows.append(row)
    return Results(rows, end, end < len(data))


def drop_torn_tail(path: str | Path, results: Results) -> None:
    """Cut a torn last line off ``path``: the file keeps its first ``complete_bytes`` bytes."""
    if results.torn:
        os.truncate(path, results.complete_bytes)


class RowWriter:
    """Appends rows to a results file, each as one line, flushed and synced."""

    def __init__(self, path: str | Path):
        self._file = open(path, "a")  # noqa: SIM115 (closed by close / the context manager)

    def write(self, row: dict) -> None:
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def check_manifest(folder: str | Path, settings: dict, has_rows: bool) -> None:
    """Refuse to add to ``folder`` when its rows were run with other ``settings``; write the
    manifest when the folder has none and no rows.

    Raises:
        InvalidParameter: naming the first setting that differs, or when rows exist without a
            manifest (their settings cannot be known).
    """
    path = Path(folder) / MANIFEST
    if not path.exists():
        if has_rows:
            raise InvalidParameter(f"{Path(folder) / RESULTS} has rows but no {MANIFEST}: the settings they "
                                   "were run with are unknown; choose another --out")
        write_json(path, {"format": MANIFEST_FORMAT, "settings": settings, "provenance": provenance()})
        return
    try:
        stored = json.loads(path.read_text())
        assert stored["format"] == MANIFEST_FORMAT
        before = stored["settings"]
    except (ValueError, KeyError, TypeError, AssertionError):
        raise InvalidParameter(f"{path} is not a flatloops suite manifest; choose another --out") from None
    for name, value in settings.items():
        if before.get(name, value) != value:
            raise InvalidParameter(f"{Path(folder)} was run with {name} = {_show(before.get(name))}, this "
                                   f"suite has {name} = {_show(value)}: resume with the same settings or "
                                   "choose another --out")


def _show(value) -> str:
    return "each system's default" if value is None else json.dumps(value)


def load(folder: str | Path):
    """The rows of the suite or sweep in ``folder`` (or of a ``results.jsonl`` file) as a pandas
    DataFrame, one row per run: the case columns, ``status``, ``failure``, ``wall_time``, one
    column per metric (``peak_u`` split into ``peak_u_1``, ``peak_u_2``, ...; a failed run's
    metrics are missing values), for a sweep one ``point_NAME`` column per swept name (its
    value, missing where a point does not set it), and one ``param_NAME`` column per controller
    parameter given with ``--param`` (missing for the controllers that do not declare it), and
    one ``made_with_NAME`` column per entry of the row's provenance (``made_with_mujoco``, ...),
    and the controller's compute time per step as ``compute_NAME`` columns (seconds:
    ``compute_wall_median``, ``compute_cpu_p99``, ..., ``compute_over_period``,
    ``compute_amortised``, ``compute_solver_iterations_median``, ...; missing for rows before them).
    Needs pandas (``pip install "flatloops[analysis]"``).

    Raises:
        InvalidParameter: no results there, pandas missing, or a file that is not a results file.
    """
    try:
        import pandas as pd
    except ImportError:
        raise InvalidParameter('flatloops.runner.results.load needs pandas: pip install "flatloops[analysis]"'
                               ) from None
    path = Path(folder)
    path = path / RESULTS if path.is_dir() else path
    if not path.exists():
        raise InvalidParameter(f"no results at {str(path)!r}")
    records = []
    for row in read_results(path).rows:
        record = {k: row[k] for k in ROW_KEYS if k != "metrics"}
        record.update({f"point_{name}": value for name, value in row.get("point", {}).items()})
        record.update({f"param_{name}": value for name, value in row.get("params", {}).items()})
        record.update({f"made_with_{name}": value for name, value in (row.get("provenance") or {}).items()})
        record.update(compute_columns(row.get("compute")))
        for name, value in (row["metrics"] or {}).items():
            if isinstance(value, list):
                record.update({f"{name}_{i + 1}": v for i, v in enumerate(value)})
            else:
                record[name] = value
        records.append(record)
    return pd.DataFrame.from_records(records)


def compute_columns(compute: dict | None) -> dict:
    """A row's ``compute`` (:func:`flatloops.util.compute_time.summary`) as flat ``compute_NAME``
    columns; the solver's status counts as ``compute_solver_status`` (a JSON text)."""
    out = {}
    for name, value in (compute or {}).items():
        if name == "solver":
            for key, v in value.items():
                out[f"compute_solver_{key}"] = json.dumps(v, sort_keys=True) if isinstance(v, dict) else v
        else:
            out[f"compute_{name}"] = value
    return out


def write_parquet(folder: str | Path, path: str | Path | None = None) -> Path:
    """Write :func:`load`'s DataFrame of ``folder`` as Parquet to ``path`` (default
    ``folder/results.parquet``), atomically (a temporary file beside it, renamed into place;
    stale ones from a killed writer are cleared as for every file flatloops writes). Needs pandas
    and pyarrow (``pip install "flatloops[analysis]"``)."""
    from flatloops.util.io import temporary_path

    frame = load(folder)
    target = Path(path) if path is not None else Path(folder) / "results.parquet"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InvalidParameter('Parquet needs pyarrow: pip install "flatloops[analysis]"') from None
    temporary = temporary_path(target)
    try:
        frame.to_parquet(temporary, index=False)
        temporary.replace(target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target
