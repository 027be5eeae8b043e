"""The neural controller: eq. 8 and its Jacobians, the pseudo-inverse, the law, blindness."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from rnc.controllers.neural import (
    NeuralConfig,
    NeuralController,
    SingularJacobianError,
    network_jacobians,
    network_output,
    pseudo_inverse,
)
from rnc.exceptions import ConfigError
from rnc.scenarios import run_scenario


def random_network(rng, d=3, m=1):
    n = 2 * d
    return rng.normal(0, 0.5, (n, m)), rng.normal(0, 0.5, (m, d)), rng.normal(0, 1.0, n)


def flat(w1, w2):
    return np.concatenate([w1.T.ravel(), w2.T.ravel()])


def unflat(w, n, m, d):
    return w[: n * m].reshape(m, n).T, w[n * m:].reshape(d, m).T


@pytest.mark.parametrize("d,m", [(3, 1), (3, 4), (6, 8)])
def test_jacobians_match_central_differences(d, m):
    rng = np.random.default_rng(1)
    w1, w2, x = random_network(rng, d, m)
    jac_w, jac_x = network_jacobians(w1, w2, x)
    assert jac_w.shape == (d, m * 2 * d + m * d) and jac_x.shape == (d, 2 * d)
    w = flat(w1, w2)
    eps = 1e-6
    fd_w = np.column_stack([
        (network_output(*unflat(w + eps * e, 2 * d, m, d), x)
         - network_output(*unflat(w - eps * e, 2 * d, m, d), x)) / (2 * eps)
        for e in np.eye(w.size)])
    fd_x = np.column_stack([
        (network_output(w1, w2, x + eps * e) - network_output(w1, w2, x - eps * e)) / (2 * eps)
        for e in np.eye(x.size)])
    np.testing.assert_allclose(jac_w, fd_w, atol=1e-9)
    np.testing.assert_allclose(jac_x, fd_x, atol=1e-9)


def test_paper_layout_is_3_by_9():
    w1, w2, x = random_network(np.random.default_rng(2))
    assert network_jacobians(w1, w2, x)[0].shape == (3, 9)


@pytest.mark.parametrize("seed", range(5))
def test_pseudo_inverse_satisfies_penrose_conditions(seed):
    w1, w2, x = random_network(np.random.default_rng(seed))
    a = network_jacobians(w1, w2, x)[0]
    b = pseudo_inverse(a)
    tol = 1e-10 * max(1.0, np.abs(b).max())
    np.testing.assert_allclose(b @ a @ b, b, atol=tol)  # eq. 29
    np.testing.assert_allclose(a @ b @ a, a, atol=1e-10)
    np.testing.assert_allclose((a @ b).T, a @ b, atol=1e-10)
    np.testing.assert_allclose((b @ a).T, b @ a, atol=1e-10)
    np.testing.assert_allclose(b, np.linalg.pinv(a), atol=tol)


def test_rank_loss_needs_damping():
    w1 = np.zeros((6, 1))  # hidden output tanh(0) = 0: dU_NC/dW2 vanishes
    w2 = np.array([[1.0, 0.5, -0.2]])
    jac = network_jacobians(w1, w2, np.ones(6))[0]
    assert np.linalg.matrix_rank(jac) == 1
    with pytest.raises(SingularJacobianError, match="damping"):
        pseudo_inverse(jac)
    assert np.all(np.isfinite(pseudo_inverse(jac, 1e-3)))


def test_one_step_follows_eq_18():
    """After one interval, dW equals dt * pinv(J) * (psi (U - U_NC) - Gamma phi) at step 0."""
    config = NeuralConfig(damping=0.0, seed=4)
    ctrl = NeuralController(3, config)
    w0 = ctrl.weights
    q, v = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.1, -0.1])
    q_ref, v_ref = np.zeros(3), np.zeros(3)
    u = ctrl.step(0.0, q, v, q_ref, v_ref)
    x = np.concatenate([q, v])
    u_nc = network_output(ctrl.w1, ctrl.w2, x)
    np.testing.assert_allclose(u, u_nc - 50 * q - 15 * v)  # eq. 5
    expected = pseudo_inverse(network_jacobians(ctrl.w1, ctrl.w2, x)[0]) @ (
        2.0 * (u - u_nc) - q)
    ctrl.step(1e-3, q, v, q_ref, v_ref)
    np.testing.assert_allclose(ctrl.weights - w0, 1e-3 * expected, atol=1e-14)
    e = u - u_nc
    assert ctrl.lyapunov == pytest.approx(0.5 * (e @ e) + 0.5 * 15 * (q @ q), rel=1e-2)


def test_same_seed_same_weights_and_reset():
    a, b = NeuralController(3, NeuralConfig(seed=5)), NeuralController(3, NeuralConfig(seed=5))
    np.testing.assert_array_equal(a.weights, b.weights)
    a.step(0.0, np.ones(3), np.zeros(3), np.zeros(3), np.zeros(3))
    a.step(1e-3, np.ones(3), np.zeros(3), np.zeros(3), np.zeros(3))
    assert not np.array_equal(a.weights, b.weights)
    a.reset()
    np.testing.assert_array_equal(a.weights, b.weights)


@pytest.mark.parametrize("kwargs,match", [
    (dict(psi=0.0), "psi must be > 0"),
    (dict(hidden=0), "hidden must be a whole number"),
    (dict(damping=-1.0), "damping must be >= 0"),
    (dict(u_dot_time_constant=float("nan")), "u_dot_time_constant"),
])
def test_bad_config(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        NeuralConfig(**kwargs)


def test_bad_gains():
    with pytest.raises(ConfigError, match="lambda2 must be positive definite"):
        NeuralController(3, NeuralConfig(lambda2=(50.0, -1.0, 50.0)))
    with pytest.raises(ConfigError, match="lambda1 must be a scalar, 3 values"):
        NeuralController(3, NeuralConfig(lambda1=(1.0, 2.0)))


def test_time_must_increase():
    ctrl = NeuralController(3)
    ctrl.step(0.0, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))
    with pytest.raises(ConfigError, match="time must increase"):
        ctrl.step(0.0, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))


BLIND_CHECK = textwrap.dedent("""
    import importlib.abc, json, sys
    FORBIDDEN = {"pinocchio", "example_robot_data", "yourdfpy", "meshcat", "matplotlib",
                 "tqdm", "scipy", "coal", "hppfcl", "eigenpy", "trimesh", "lxml"}
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in FORBIDDEN or name in ("rnc.robot", "rnc.plant"):
                raise ImportError(f"blocked: {name}")
    sys.meta_path.insert(0, Block())
    import numpy as np
    import numpy.random
    before = set(sys.modules)
    from rnc.controllers.neural import NeuralController
    u = NeuralController(3).step(0.0, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))
    new = set(sys.modules) - before
    top = sorted({m.split(".")[0] for m in new} - set(sys.stdlib_module_names))
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in FORBIDDEN)
    print(json.dumps({"top": top, "rnc": sorted(m for m in new if m.startswith("rnc")),
                      "forbidden": loaded, "u": u.tolist()}))
""")


def test_controller_is_blind_to_the_model():
    """Importing and running it loads numpy, the stdlib and rnc's numpy-only modules only."""
    out = subprocess.run([sys.executable, "-c", BLIND_CHECK], capture_output=True, text=True,
                         check=True)
    result = json.loads(out.stdout)
    assert result["forbidden"] == []
    assert set(result["top"]) <= {"numpy", "rnc"}, result["top"]
    assert set(result["rnc"]) <= {"rnc", "rnc.exceptions", "rnc.controllers",
                                  "rnc.controllers.controller", "rnc.controllers.neural",
                                  "rnc.controllers._gains", "rnc.controllers._neural_kernel"},\
        result["rnc"]
    assert len(result["u"]) == 3


def test_step_inputs_are_checked():
    ctrl = NeuralController(3)
    with pytest.raises(ConfigError, match="q must have 3 values"):
        ctrl.step(0.0, np.zeros(2), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="v must be finite"):
        ctrl.step(0.0, np.zeros(3), np.array([0.0, np.nan, 0.0]), np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("scenario", ["small_noise", "load_change", "hard_noise"])
def test_fast_path_matches_straightforward_over_a_scenario(scenario, monkeypatch):
    """The kernel and the Jacobian/pseudo-inverse route agree over a full 10 s case (m = 8).

    With the paper's m = 1 they agree per step (next test) but drift apart by up to 3e-10
    (relative) over 10 s: J J^T is near-singular whenever the single hidden output crosses
    0, which amplifies the round-off of the two operation orders (measured; README).
    """
    import functools

    import rnc.scenarios as scenarios

    config = NeuralConfig(hidden=8)
    runs = {}
    for fast in (True, False):
        monkeypatch.setattr(scenarios, "NeuralController",
                            functools.partial(NeuralController, fast=fast))
        runs[fast] = run_scenario(scenario, neural=config, duration=10.0)[0]
    assert len(runs[True].t) == len(runs[False].t) == 10_001
    for name in ("q", "v", "u", "u_nc", "lyapunov"):
        fast, slow = getattr(runs[True], name), getattr(runs[False], name)
        scale = max(1.0, float(np.abs(slow).max()))
        assert np.abs(fast - slow).max() <= 1e-12 * scale, name


@pytest.mark.parametrize("hidden", [1, 2, 3, 8])
def test_fast_law_matches_straightforward_per_step(hidden):
    """W_dot from the kernel equals pinv(J) (rhs) of eqs. 18-19 at random states."""
    rng = np.random.default_rng(hidden)
    for trial in range(50):
        config = NeuralConfig(hidden=hidden, seed=trial, weight_scale=0.5,
                              damping=float(rng.choice([0.0, 1e-3])))
        fast, slow = (NeuralController(3, config, fast=f) for f in (True, False))
        for k in range(3):
            q, v = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
            q_ref = rng.normal(0, 1, 3)
            for ctrl in (fast, slow):
                u = ctrl.step(k * 1e-3, q, v, q_ref, np.zeros(3))
        scale = max(1.0, float(np.abs(slow.weights).max()))
        np.testing.assert_allclose(fast.weights, slow.weights, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(fast.u_nc, slow.u_nc, rtol=0, atol=1e-12 * max(1, abs(u).max()))


def test_public_api_resolves_lazily():
    import rnc

    assert rnc.__all__ == sorted(rnc.__all__)
    for name in rnc.__all__:
        assert getattr(rnc, name) is not None
    with pytest.raises(AttributeError):
        rnc.not_a_name  # noqa: B018
