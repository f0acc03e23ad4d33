"""The controller's model (Pinocchio) against MuJoCo and against the paper's closed form."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from flatloops.models import PinocchioArm
from flatloops.models.base import TriangularModel

RNG = np.random.default_rng(20261213)
STATES = [(RNG.uniform(-np.pi, np.pi, 3), RNG.uniform(-4, 4, 3)) for _ in range(25)]


def mujoco_dynamics(model: mujoco.MjModel, q, dq):
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, dq
    mujoco.mj_forward(model, data)
    m = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, m)
    return m, data.qfrc_bias.copy()


def closed_form_parameters(model: mujoco.MjModel):
    """a1..a6 of the paper's Section 3 (typos corrected, DESIGN.md section 2), from the
    compiled MJCF: masses, centre-of-mass offsets, z inertias and link lengths."""
    m = model.body_mass[1:4]
    lc = model.body_ipos[1:4, 0]
    inertia = model.body_inertia[1:4, 2]
    length = [model.body_pos[2, 0], model.body_pos[3, 0]]
    l1, l2 = length
    a1 = inertia[0] + m[0] * lc[0] ** 2 + (m[1] + m[2]) * l1**2
    a2 = inertia[1] + m[1] * lc[1] ** 2 + m[2] * l2**2
    a3 = (m[1] * lc[1] + m[2] * l2) * l1
    a4 = inertia[2] + m[2] * lc[2] ** 2
    a5 = m[2] * lc[2] * l1
    a6 = m[2] * l2 * lc[2]
    return a1, a2, a3, a4, a5, a6


def closed_form_mass(a, q):
    a1, a2, a3, a4, a5, a6 = a
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    m11 = a1 + a2 + a4 + 2 * a3 * c2 + 2 * a5 * c23 + 2 * a6 * c3
    m12 = a2 + a4 + a3 * c2 + a5 * c23 + 2 * a6 * c3
    m13 = a4 + a5 * c23 + a6 * c3
    m22 = a2 + a4 + 2 * a6 * c3
    m23 = a4 + a6 * c3
    return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, a4]])


def closed_form_mass_derivatives(a, q):
    """dM/dq_i for i = 1, 2, 3 (M does not depend on q1)."""
    _, _, a3, _, a5, a6 = a
    s2, s3, s23 = np.sin(q[1]), np.sin(q[2]), np.sin(q[1] + q[2])
    d2 = np.array([
        [-2 * a3 * s2 - 2 * a5 * s23, -a3 * s2 - a5 * s23, -a5 * s23],
        [-a3 * s2 - a5 * s23, 0.0, 0.0],
        [-a5 * s23, 0.0, 0.0],
    ])
    d3 = np.array([
        [-2 * a5 * s23 - 2 * a6 * s3, -a5 * s23 - 2 * a6 * s3, -a5 * s23 - a6 * s3],
        [-a5 * s23 - 2 * a6 * s3, -2 * a6 * s3, -a6 * s3],
        [-a5 * s23 - a6 * s3, -a6 * s3, 0.0],
    ])
    return [np.zeros((3, 3)), d2, d3]


def closed_form_coriolis(a, q, dq):
    """c_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) dq_i dq_j (Christoffel symbols)."""
    dm = closed_form_mass_derivatives(a, q)
    return np.array([
        sum((dm[i][k, j] - 0.5 * dm[k][i, j]) * dq[i] * dq[j] for i in range(3) for j in range(3))
        for k in range(3)
    ])


@pytest.fixture(scope="module")
def model(arm_xml):
    return PinocchioArm(arm_xml)


@pytest.fixture(scope="module")
def mj_model(arm_xml):
    return mujoco.MjModel.from_xml_path(str(arm_xml))


@pytest.mark.parametrize("q, dq", STATES[:10])
def test_pinocchio_matches_mujoco(model, mj_model, q, dq):
    m, bias = mujoco_dynamics(mj_model, q, dq)
    np.testing.assert_allclose(model.mass_matrix(q), m, atol=1e-9, rtol=0)
    np.testing.assert_allclose(model.bias(q, dq), bias, atol=1e-9, rtol=0)
    np.testing.assert_allclose(model.mass_matrix_inverse(q) @ m, np.eye(3), atol=1e-9)


@pytest.mark.parametrize("q, dq", STATES[10:20])
def test_pinocchio_matches_closed_form(model, mj_model, q, dq):
    a = closed_form_parameters(mj_model)
    np.testing.assert_allclose(model.mass_matrix(q), closed_form_mass(a, q), atol=1e-9, rtol=0)
    np.testing.assert_allclose(model.bias(q, dq), closed_form_coriolis(a, q, dq), atol=1e-9, rtol=0)


def test_closed_form_derivatives_match_finite_differences(mj_model):
    a = closed_form_parameters(mj_model)
    q, h = STATES[0][0], 1e-6
    for i, dm in enumerate(closed_form_mass_derivatives(a, q)):
        e = np.eye(3)[i] * h
        fd = (closed_form_mass(a, q + e) - closed_form_mass(a, q - e)) / (2 * h)
        np.testing.assert_allclose(dm, fd, atol=1e-8)


def test_comparison_detects_a_changed_link_mass(model, arm_xml):
    """The MuJoCo-vs-Pinocchio comparison above can fail: 10 % more mass on link 3 shows."""
    heavier = mujoco.MjModel.from_xml_path(str(arm_xml))
    heavier.body_mass[3] *= 1.1
    q, dq = STATES[0]
    m, bias = mujoco_dynamics(heavier, q, dq)
    assert np.abs(model.mass_matrix(q) - m).max() > 1e-3
    assert np.abs(model.bias(q, dq) - bias).max() > 1e-3


@pytest.mark.parametrize("q, dq", STATES[20:])
def test_model_is_the_papers_f_and_g(model, mj_model, q, dq):
    """f = -M^-1 C, g = M^-1 (Eq. 37) and u = g^-1 (a - f) by RNEA equals the literal form."""
    m, bias = mujoco_dynamics(mj_model, q, dq)
    np.testing.assert_allclose(model.input_gain(q, dq), np.linalg.inv(m), rtol=1e-9)
    np.testing.assert_allclose(model.drift(q, dq), -np.linalg.solve(m, bias), atol=1e-9)
    a = RNG.normal(size=3) * 10
    literal = TriangularModel.input_for(model, q, dq, a)  # solve(g, a - f)
    np.testing.assert_allclose(model.input_for(q, dq, a), literal, atol=1e-10)
    np.testing.assert_allclose(model.input_for(q, dq, a), m @ a + bias, atol=1e-10)


@pytest.mark.parametrize("system", ["arm", "ur5", "panda"])
def test_columns_input_for_is_each_copys_rnea_bitwise(system):
    """The columns path (``rneaInParallel``, one C++ call for every copy) gives each copy the
    very bits of that copy's own ``pinocchio.rnea`` call, on a model with gravity too."""
    from flatloops.systems import SYSTEMS

    model = SYSTEMS.get(system).make_model()
    rng = np.random.default_rng(7)
    q, dq, a = (rng.uniform(-2, 2, (model.n, 9)) for _ in range(3))
    columns = model.input_for(q, dq, a)
    one_by_one = np.stack([model.input_for(q[:, i].copy(), dq[:, i].copy(), a[:, i].copy())
                           for i in range(9)], axis=1)
    assert columns.shape == (model.n, 9)
    assert np.array_equal(columns, one_by_one)
    assert not np.array_equal(columns[:, 0], columns[:, 1])  # each copy its own state


def test_models_parsed_once_are_fresh_copies_equal_to_a_parse(tmp_path):
    """``PinocchioArm`` parses its file once and copies the result: each model equals a fresh
    ``buildModelFromMJCF`` of the file (and a URDF model its ``buildModelFromXML``), a change to
    one model reaches no other, and an edited file is parsed again."""
    import os
    import shutil

    import pinocchio as pin

    from flatloops.parameters.mjcf import asset_path
    from flatloops.parameters.robots import robot_urdf

    path = tmp_path / "arm.xml"
    shutil.copy(asset_path("planar_arm.xml"), path)
    first, second = PinocchioArm(path), PinocchioArm(path)
    assert first.pin_model == pin.buildModelFromMJCF(str(path)) == second.pin_model
    assert first.pin_model is not second.pin_model
    first.pin_model.inertias[1].mass = 99.0
    first.pin_model.gravity.linear[:] = 1.0
    assert PinocchioArm(path).pin_model == second.pin_model == pin.buildModelFromMJCF(str(path))
    text = path.read_text()
    assert 'mass="' in text
    path.write_text(text.replace('mass="', 'mass="1', 1))  # a heavier first body
    os.utime(path, ns=(0, 0))  # whatever the clock: a new modification time
    edited = PinocchioArm(path).pin_model
    assert edited == pin.buildModelFromMJCF(str(path)) and edited != second.pin_model
    urdf = robot_urdf("ur5")
    assert PinocchioArm(urdf=urdf).pin_model == pin.buildModelFromXML(urdf)


@pytest.mark.parametrize("system", ["arm", "flexarm", "ur5", "panda"])
def test_plants_built_from_a_parsed_spec_are_the_models_of_a_fresh_parse(system, monkeypatch):
    """A serial arm's plant compiles a copy of the ``MjSpec`` parsed on first use: byte for byte
    the model a fresh parse gives, with and without a payload and scaled inertias, and no edit
    of one plant's spec (a payload body) reaches the next (the last build, after two payloads)."""
    from flatloops.plants import serial
    from flatloops.systems import SYSTEMS

    def saved(model):
        blob = np.empty(mujoco.mj_sizeModel(model), np.uint8)
        mujoco.mj_saveModel(model, None, blob)
        return blob.tobytes()

    with SYSTEMS.get(system).plant() as plant:
        spec = plant.spec
    n = len(spec.joints)
    scaled = {"payload_mass": 0.1, "inertia_scale": np.linspace(0.8, 1.2, n)}
    options = [{}, {"payload_mass": 0.3}, scaled, {}]
    cached = [saved(serial.build_model(spec, **o)) for o in options]
    monkeypatch.setattr(serial.SerialArmSpec, "fresh", lambda self: self.load())  # parse every time
    fresh = [saved(serial.build_model(spec, **o)) for o in options]
    assert cached == fresh
    assert cached[0] == cached[3] != cached[1] != cached[2]


@pytest.mark.parametrize("system", ["arm", "flexarm", "ur5", "panda"])
def test_a_model_with_a_payload_is_the_compiled_model_byte_for_byte(system):
    """build_model's payload models (a copy of a template, its payload set, MuJoCo's constants
    and mass statistics recomputed) are the compiler's bytes at random masses over five decades,
    with and without scaled inertias; the planar arms take the copy, the UR5 and the Panda
    (whose URDF compiler fuses the payload into the last link) compile every time."""
    from flatloops.plants import serial
    from flatloops.systems import SYSTEMS

    with SYSTEMS.get(system).plant() as plant:
        spec = plant.spec
    from flatloops.plants.base import saved_bytes

    copies = serial._payload_template(spec, None) is not None
    assert copies == (system in ("arm", "flexarm"))
    rng = np.random.default_rng(11)
    for trial in range(12):
        mass = float(10 ** rng.uniform(-4, 1))
        scale = None if trial % 2 else rng.uniform(0.5, 1.5, len(spec.joints))
        got, want = serial.build_model(spec, mass, scale), serial.compile_model(spec, mass, scale)
        assert saved_bytes(got) == saved_bytes(want), (system, mass, scale)
    bare, first, second = (serial.build_model(spec, mass) for mass in (0.0, 0.2, 0.4))
    total = [mujoco.mj_getTotalmass(m) - mujoco.mj_getTotalmass(bare) for m in (first, second)]
    assert total == pytest.approx([0.2, 0.4], rel=1e-12)  # copies, not one model edited twice
