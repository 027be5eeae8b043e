"""The committed Table 1 URDF: generated, and equal to the paper's Appendix A dynamics."""

import runpy
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from appendix_a import dynamics

ROOT = Path(__file__).resolve().parents[1]


def test_committed_urdf_equals_generator_output():
    generator = runpy.run_path(str(ROOT / "scripts" / "make_table1_urdf.py"))
    assert (ROOT / "robots" / "table1_arm.urdf").read_text() == generator["urdf_text"]()


@pytest.mark.parametrize("third_link_mass", [1.0, 3.0])
def test_pinocchio_matches_appendix_a(table1, third_link_mass):
    robot = table1.copy()
    robot.set_link_mass("link3", third_link_mass)
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(20261213)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        qd = rng.uniform(-3.0, 3.0, 3)
        m_ref, h_ref, g_ref = dynamics(q, qd, third_link_mass)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        coriolis = pin.nonLinearEffects(model, data, q, qd) - gravity
        np.testing.assert_allclose(mass, m_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(coriolis, h_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(gravity, g_ref, rtol=0, atol=1e-9)


def test_gravity_at_reference_matches_reading(table1):
    data = table1.model.createData()
    g = pin.computeGeneralizedGravity(table1.model, data, np.array([0, -np.pi / 2, np.pi / 4]))
    _, _, g_ref = dynamics(np.array([0, -np.pi / 2, np.pi / 4]), np.zeros(3))
    np.testing.assert_allclose(g, g_ref, atol=1e-12)
    assert abs(g[0]) < 1e-12  # a vertical first axis carries no gravity torque
    np.testing.assert_allclose(g[1:], [-2.298, -1.317], atol=1e-3)
