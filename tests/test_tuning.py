"""The claims of rnc.tuning's module docstring, checked from the continuous loop by hand.

The continuous loop of one set-point, derived here independently of rnc: with phi = q - q_ref,
gravity absorbed into U_NC's steady value (C = U_NC - G),

    M phi_ddot = C + e,   e = -Lambda2 phi - Lambda1 phi_dot,   C_dot = psi e - Gamma phi

(beta = 0), i.e. x = (phi, phi_dot, C) and x_dot = A x below. With Lambda1 = a2 M0,
Lambda2 + psi Lambda1 = a1 M0 and Gamma + psi Lambda2 = a0 M0, one mode of inertia k M0 has
k s^3 + a2 s^2 + a1 s + a0.
"""

import numpy as np
import pytest

from rnc.tuning import (
    DesignOptions,
    design_gains,
    neural_config_for,
    sampled_loop_matrix,
    spectral_radius,
)

M0_1 = np.array([[0.7]])
M0_3 = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 0.5]])
RATIOS = (3.0, 5.0, 10.0, 20.0, 40.0)


def _matrix(gain, d):
    g = np.asarray(gain, dtype=float)
    return g * np.eye(d) if g.ndim == 0 else (np.diag(g) if g.ndim == 1 else g)


def continuous_loop(inertia, config):
    """A of x_dot = A x, x = (phi, phi_dot, C), from the equations of the module docstring."""
    d = inertia.shape[0]
    l1, l2 = _matrix(config.lambda1, d), _matrix(config.lambda2, d)
    gamma, psi = _matrix(config.phi_gain, d), config.psi
    inv = np.linalg.inv(inertia)
    zero, eye = np.zeros((d, d)), np.eye(d)
    return np.block([[zero, eye, zero],
                     [-inv @ l2, -inv @ l1, inv],
                     [-psi * l2 - gamma, -psi * l1, zero]])


def routh_bound(ratio):
    return (2 + 1 / ratio) * (1 + 2 / ratio) * ratio


@pytest.mark.parametrize("m0", [M0_1, M0_3], ids=["1x1", "3x3"])
@pytest.mark.parametrize(("p", "ratio"), [(10.0, 5.0), (25.0, 3.0), (3.0, 40.0)])
def test_beta_zero_gains_place_a_double_pole_at_p_and_one_at_p_over_ratio(m0, p, ratio):
    d = m0.shape[0]
    p_i = p / ratio
    config = neural_config_for(m0, p, ratio, 0.0, DesignOptions())
    assert config.u_dot_weight == 0.0
    a = continuous_loop(m0, config)
    eye = np.eye(3 * d)
    # Every mode's characteristic polynomial is (s + p)^2 (s + p_i), so it annihilates A.
    residual = (a + p * eye) @ (a + p * eye) @ (a + p_i * eye)
    scale = np.linalg.norm(a, 2) ** 3
    assert np.abs(residual).max() <= 1e-13 * scale
    # The poles: d at -p_i (simple, well conditioned), 2d at -p (a double root per mode:
    # single eigenvalues there are only sqrt(eps) accurate, their mean to rounding).
    poles = np.linalg.eigvals(a)
    near_pi = np.argsort(np.abs(poles + p_i))[:d]
    rest = np.delete(poles, near_pi)
    np.testing.assert_allclose(poles[near_pi], -p_i, rtol=1e-9)
    assert rest.size == 2 * d
    assert rest.mean() == pytest.approx(-p, rel=1e-9)
    np.testing.assert_allclose(rest, -p, rtol=1e-6)
    # And the polynomial itself, from the gains (a scalar mode: M0 = m0 x 1).
    if d == 1:
        m, l1, l2 = m0[0, 0], config.lambda1[0][0], config.lambda2[0][0]
        gamma, psi = config.phi_gain[0][0], config.psi
        coefficients = [1.0, l1 / m, (l2 + psi * l1) / m, (gamma + psi * l2) / m]
        np.testing.assert_allclose(coefficients, np.poly([-p, -p, -p_i]), rtol=1e-12)


@pytest.mark.parametrize("m0", [M0_1, M0_3], ids=["1x1", "3x3"])
@pytest.mark.parametrize("ratio", RATIOS)
def test_routh_bound_on_the_inertia_of_a_mode(m0, ratio):
    config = neural_config_for(m0, 10.0, ratio, 0.0, DesignOptions())
    bound = routh_bound(ratio)
    below = np.linalg.eigvals(continuous_loop((1 - 1e-3) * bound * m0, config)).real.max()
    above = np.linalg.eigvals(continuous_loop((1 + 1e-3) * bound * m0, config)).real.max()
    assert below < 0.0 < above
    # At k = 1 the slowest pole is the integrator's -p / ratio; at the bound a pair sits on
    # the imaginary axis.
    assert np.linalg.eigvals(continuous_loop(m0, config)).real.max() == pytest.approx(
        -10.0 / ratio, rel=1e-9)
    on_axis = np.linalg.eigvals(continuous_loop(bound * m0, config))
    assert np.abs(on_axis.real).min() < 1e-6 * np.abs(on_axis).max()


@pytest.mark.parametrize("m0", [M0_1, M0_3], ids=["1x1", "3x3"])
def test_sampled_loop_approaches_exp_s_dt(m0):
    d = m0.shape[0]
    p, ratio = 10.0, 5.0
    p_i = p / ratio
    config = neural_config_for(m0, p, ratio, 0.0, DesignOptions())
    tau = config.u_dot_time_constant
    integral, mean, split = [], [], []
    for dt in (1e-4, 1e-5):
        z = np.linalg.eigvals(sampled_loop_matrix(m0, config, dt))
        # With beta = 0 the U_dot filter and U_(k-1) feed nothing back: their poles are
        # exactly 1 - alpha = tau / (tau + dt) (d of them) and 0 (d of them).
        zeros = np.argsort(np.abs(z))[:d]
        assert np.abs(z[zeros]).max() < 1e-12
        z = np.delete(z, zeros)
        filt = np.argsort(np.abs(z - tau / (tau + dt)))[:d]
        np.testing.assert_allclose(z[filt], tau / (tau + dt), rtol=0, atol=1e-12)
        s = np.log(np.delete(z, filt).astype(complex)) / dt
        assert s.size == 3 * d
        slow = np.argsort(np.abs(s + p_i))[:d]
        fast = np.delete(s, slow)
        integral.append(np.abs(s[slow] + p_i).max())
        mean.append(abs(fast.mean() + p))
        split.append(np.abs(fast + p).max())
        # First-order integration: each simple pole and the mean of the double pole move
        # by O(dt p^2); the double pole itself splits by O(sqrt(dt p^3)).
        assert integral[-1] <= dt * p**2
        assert mean[-1] <= 2 * dt * p**2
        assert split[-1] <= 2 * np.sqrt(dt * p**3)
    # ... and they converge at those orders from dt = 1e-4 to 1e-5.
    assert 8.0 < integral[0] / integral[1] < 12.0
    assert 8.0 < mean[0] / mean[1] < 12.0
    assert 2.8 < split[0] / split[1] < 3.5


def test_loop_splits_along_the_generalised_eigenvectors():
    """With a true M, each mode sees M0 scaled by a generalised eigenvalue of (M, M0)."""
    rng = np.random.default_rng(7)
    b = rng.normal(size=(3, 3))
    m = b @ b.T + 0.5 * np.eye(3)
    scales = np.linalg.eigvals(np.linalg.solve(M0_3, m)).real
    dt = 1e-3
    for beta in (0.0, 1.0):
        config = neural_config_for(M0_3, 10.0, 5.0, beta, DesignOptions())
        scalar = neural_config_for(np.eye(1), 10.0, 5.0, beta, DesignOptions())
        whole = np.linalg.eigvals(sampled_loop_matrix(m, config, dt))
        modes = np.concatenate([np.linalg.eigvals(sampled_loop_matrix(np.array([[k]]), scalar,
                                                                      dt)) for k in scales])
        assert whole.size == modes.size == 15
        distance = np.abs(whole[:, None] - modes[None, :])
        assert distance.min(axis=1).max() < 1e-7
        assert distance.min(axis=0).max() < 1e-7
        assert spectral_radius(sampled_loop_matrix(m, config, dt)) == pytest.approx(
            max(spectral_radius(sampled_loop_matrix(np.array([[k]]), scalar, dt))
                for k in scales), rel=1e-9)


def _check_design(design, checks, dt, options):
    radius = max(spectral_radius(sampled_loop_matrix(m, design.neural, dt)) for m in checks)
    assert design.spectral_radius == pytest.approx(radius, rel=1e-12)
    assert design.required_radius == pytest.approx(np.exp(-options.min_decay_rate * dt),
                                                   rel=1e-15)
    assert design.stable == (radius <= np.exp(-options.min_decay_rate * dt))
    assert design.samples == len(checks)
    # The kept candidate is the best of its beta, and the first beta wins when it can.
    same_beta = [r for (_, _, b, r) in design.tried if b == design.beta]
    assert design.spectral_radius == min(same_beta)
    assert (design.bandwidth, design.ratio, design.beta, design.spectral_radius) in design.tried
    assert len(design.tried) == (len(options.bandwidths) * len(options.ratios)
                                 * len(options.betas))
    first = [r for (_, _, b, r) in design.tried if b == options.betas[0]]
    if min(first) <= design.required_radius:
        assert design.beta == options.betas[0]
    np.testing.assert_allclose(design.kp, np.asarray(design.neural.lambda2)
                               + design.neural.psi * np.asarray(design.neural.lambda1))


@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_design_radius_is_the_worst_over_the_inertia_scales(dt):
    options = DesignOptions()
    design = design_gains(M0_3, dt, options=options)
    _check_design(design, [k * M0_3 for k in options.inertia_scales], dt, options)
    assert design.stable  # the Table 1-like 3x3 inertia is within reach of the default grid
    np.testing.assert_allclose(design.neural.lambda1,
                               (2 * design.bandwidth + design.bandwidth / design.ratio) * M0_3,
                               rtol=1e-12)


def test_design_on_given_samples_and_an_unreachable_margin():
    dt = 1e-3
    rng = np.random.default_rng(3)
    samples = []
    for _ in range(3):
        b = rng.normal(size=(3, 3))
        samples.append(b @ b.T + np.eye(3))
    options = DesignOptions(bandwidths=(20.0, 10.0, 5.0), ratios=(5.0, 20.0))
    design = design_gains(M0_3, dt, samples=samples, options=options)
    _check_design(design, samples, dt, options)
    # A mode 200 x M0 is beyond the Routh bound of every ratio tried (at most 85 for 40):
    # no candidate meets the margin, and the design says so.
    assert max(routh_bound(r) for r in RATIOS) < 200.0
    heavy = DesignOptions(inertia_scales=(1.0, 200.0), bandwidths=(20.0, 10.0),
                          ratios=RATIOS, betas=(0.0,))
    design = design_gains(M0_3, dt, options=heavy)
    _check_design(design, [M0_3, 200.0 * M0_3], dt, heavy)
    assert not design.stable and design.spectral_radius > 1.0
