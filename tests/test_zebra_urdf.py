"""The bundled Zebra-ZERO URDF follows the paper's Eq. (49) exactly."""

from importlib import resources
from pathlib import Path

import numpy as np
from conftest import eq49, eq49_jacobian
from numeric import assert_close, close


def test_fk_matches_eq49(zebra):
    rng = np.random.default_rng(1)
    for _ in range(500):
        q = rng.uniform(-np.pi, np.pi, 3)
        assert_close(zebra.fk(q), eq49(q), rtol=1e-9)


def test_jacobian_matches_analytic_derivative(zebra):
    rng = np.random.default_rng(2)
    for _ in range(500):
        q = rng.uniform(-np.pi, np.pi, 3)
        assert_close(zebra.jacobian(q), eq49_jacobian(q), rtol=1e-9)


def test_jacobian_matches_finite_differences(zebra):
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 3)
        fd = np.column_stack([(zebra.fk(q + h * e) - zebra.fk(q - h * e)) / (2 * h) for e in np.eye(3)])
        assert_close(zebra.jacobian(q), fd, rtol=1e-8)


def test_paper_start_and_singularity(zebra):
    # q(0) = [0, π/2, −π]: the tip is at (ℓ₂, 0, ℓ₁)
    q0 = np.array([0.0, np.pi / 2, -np.pi])
    assert_close(zebra.fk(q0), [0.3936, 0.0, 0.2794], rtol=1e-9)
    # shoulder singularity: tip on the base z axis makes w = 0
    q = np.array([0.3, 0.4, np.arcsin(0.2794 * np.cos(0.4) / 0.3936) - 0.4])
    # on the axis to rounding of the tip's distance; w = 0 to rounding of w at the start
    assert_close(zebra.fk(q)[:2], 0.0, rtol=1e-10, scale=np.linalg.norm(zebra.fk(q)))
    assert close(zebra.manipulability(q), 0.0, 1e-10, scale=zebra.manipulability(q0))
    assert zebra.manipulability(q0) > 1e-2


def test_urdf_is_package_data_and_top_level():
    packaged = Path(str(resources.files("filtered_ik.robot") / "urdf" / "zebra_zero.urdf"))
    assert packaged.is_file()
    top = Path(__file__).resolve().parents[1] / "robots" / "zebra_zero.urdf"
    assert top.read_bytes() == packaged.read_bytes()


def test_zebra_limits_and_visuals(zebra):
    import pinocchio as pin

    assert zebra.dof == 3 and zebra.tip == "tool"
    assert np.all(zebra.lower < zebra.upper)
    _, _, visual = pin.buildModelsFromUrdf(str(zebra.urdf_path))
    assert visual.ngeoms >= 5
    assert all(g.meshPath == "" or not g.meshPath.endswith((".stl", ".dae")) for g in visual.geometryObjects)
