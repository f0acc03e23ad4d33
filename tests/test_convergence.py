"""Every plant's physics step is a measured choice: halving each system's default moves
flatness's nominal error by less than 1 %, the undamped plants keep their energy to the
documented tolerance there, --physics-dt refines the step, and the documentation's table
(docs/metrics.md) is the command's output."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from bench.convergence import TOLERANCE, change, rms_at
from conftest import REPO, run_bench
from flatloops.errors import InvalidParameter
from flatloops.runner.case import run_case
from flatloops.systems import SYSTEMS


# the arm and the stiff elastic arm (whose step was the hard one) here, the others in .ci/run (-m ci)
@pytest.mark.parametrize("system", [s if s in ("arm", "flexarm-stiff") else
                                    pytest.param(s, marks=pytest.mark.ci) for s in SYSTEMS])
def test_halving_each_system_s_default_step_moves_its_error_by_less_than_1_percent(system):
    h = SYSTEMS.get(system).physics_dt
    assert change(rms_at(system, 3, h), rms_at(system, 3, h / 2)) < TOLERANCE


def test_the_stiff_arm_at_1_ms_was_not_converged():
    """Why flexarm-stiff steps at 0.5 ms: at 1 ms, halving the step moves its error by 3.5 %."""
    assert SYSTEMS.get("flexarm-stiff").physics_dt == 5e-4
    assert change(rms_at("flexarm-stiff", 3, 1e-3), rms_at("flexarm-stiff", 3, 5e-4)) > 3 * TOLERANCE


def _energy_drift(system: str, seconds: float = 5.0) -> float:
    """The largest |E(t) - E(0)| / E(0) of the plant left alone (no input) from a random state, the
    elastic arm's springs deflected by 0.01 rad, at the system's default physics step."""
    sys_ = SYSTEMS.get(system)
    with sys_.plant() as plant:
        m, d = plant.model, plant.data
        m.opt.timestep = plant.max_physics_dt
        m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        mujoco.mj_resetData(m, d)
        n = len(plant.qpos_index)
        rng = np.random.default_rng(1)
        d.qpos[plant.qpos_index] = rng.uniform(-0.5, 0.5, n)
        if n == 6:
            d.qpos[plant.qpos_index[3:]] = d.qpos[plant.qpos_index[:3]] + 0.01
        d.qvel[plant.dof_index] = rng.uniform(-1.0, 1.0, n)
        mujoco.mj_forward(m, d)
        start, worst = d.energy.sum(), 0.0
        for _ in range(int(round(seconds / m.opt.timestep))):
            mujoco.mj_step(m, d)
            worst = max(worst, abs(d.energy.sum() - start) / abs(start))
    return worst


#: measured over 5 s at the default step: arm 1.1e-10, flexarm 9.4e-5, flexarm-stiff 1.1e-2
#: (3.0e-2 at 1 ms); the bounds are twice these (docs/metrics.md, Physics step)
ENERGY_TOLERANCE = {"arm": 2.2e-10, "flexarm": 1.9e-4, "flexarm-stiff": 2.3e-2}


@pytest.mark.parametrize("system", sorted(ENERGY_TOLERANCE))
def test_the_undamped_plants_keep_their_energy_at_their_default_step(system):
    assert _energy_drift(system) < ENERGY_TOLERANCE[system]


def test_physics_dt_refines_the_step_to_a_divisor_of_the_period_and_bad_values_are_refused(tmp_path):
    fine = run_case("arm", 3, 0.5, physics_dt=3e-4)
    assert fine.run.physics_dt == 2.5e-4 and fine.run.substeps == 4  # the largest <= 0.3 ms dividing 1 ms
    assert fine.settings()["physics_dt"] == 2.5e-4
    default = run_case("flexarm-stiff", 3, 0.2)
    assert default.run.physics_dt == 5e-4 and default.run.substeps == 2
    with pytest.raises(InvalidParameter, match=r"physics step -1.0 s is not allowed: it must be a finite"):
        run_case("arm", 3, 0.1, physics_dt=-1.0)
    proc = run_bench("arm", "--traj", "3", "--physics-dt", "0", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("bench: error: argument --physics-dt: 0 is not allowed; the physics step "
                                   "must be > 0 [s]")
    proc = run_bench("arm", "--traj", "3", "--duration", "0.5", "--physics-dt", "0.00025", "--no-record",
                     cwd=tmp_path)
    assert proc.returncode == 0 and "physics RK4 dt 0.25 ms x4" in proc.stdout
    assert (tmp_path / "runs" / "arm-traj3-d0.5s-dt0.25ms.json").exists()


def _documented_rows() -> dict[tuple[str, int], list[str]]:
    text = (REPO / "docs" / "metrics.md").read_text()
    block = re.search(r"<!-- convergence -->\n(.*?)<!-- /convergence -->", text, re.S).group(1)
    rows = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[(cells[0], int(cells[2]))] = cells
    return rows


def test_the_documented_table_is_the_command_s_and_covers_every_trajectory_of_every_system():
    from bench.convergence import markdown

    rows = _documented_rows()
    assert set(rows) == {(name, n) for name in SYSTEMS.keys() for n in SYSTEMS.get(name).trajectories.keys()}
    fresh = {("arm", 3): [rms_at("arm", 3, h) for h in (1e-3, 5e-4, 2.5e-4)]}
    line = markdown(fresh).splitlines()[2]
    assert [c.strip() for c in line.strip("|").split("|")] == rows[("arm", 3)]
    for cells in rows.values():  # every default converged: the change h -> h/2 below 1 %
        assert float(cells[6].rstrip(" %")) < 100 * TOLERANCE
