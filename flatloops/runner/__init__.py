"""The runner: a case becomes episodes, episodes become rows, rows become a leaderboard.

- :mod:`~flatloops.runner.case`: one case (system, controller, scenario, trajectory, seed)
  prepared and run;
- :mod:`~flatloops.runner.sim`: the episode loop (plant step, zero-order hold, the controller
  timed at every step);
- :mod:`~flatloops.runner.batch`: many episodes of one system stepped together;
- :mod:`~flatloops.runner.rows`: the row a finished case leaves in a results file;
- :mod:`~flatloops.runner.batch_rows`: cases planned into batches and run into rows;
- :mod:`~flatloops.runner.evaluation`: the comparison matrix and :func:`evaluate`;
- :mod:`~flatloops.runner.sweeps`: rows over grids of gains and scenario magnitudes;
- :mod:`~flatloops.runner.metrics`: what a run is scored by;
- :mod:`~flatloops.runner.record`: the Rerun recording of a run;
- :mod:`~flatloops.runner.results`: reading results files back (``load``).
"""

from flatloops.runner.evaluation import evaluate, matrix
from flatloops.runner.metrics import Metrics, compute_metrics
from flatloops.runner.results import load
from flatloops.runner.sim import Run, simulate

__all__ = ["Metrics", "Run", "compute_metrics", "evaluate", "load", "matrix", "simulate"]
