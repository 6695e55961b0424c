"""Planetary stage (thesis Ch. 3) against an independent numeric solve of Eq. 3.9."""

import numpy as np
import pytest

import cstsim


def eq39_numeric(J, rs, rr, tau):
    """Eq. 3.9 assembled and solved with numpy, written independently of the C core."""
    K = np.array([-rs, rs + rr, -rr])
    kappa = np.diag([-1.0, 1.0, -1.0])
    A = np.zeros((4, 4))
    A[:3, :3] = np.diag(J)
    A[:3, 3] = K
    A[3, :3] = K
    b = np.concatenate([kappa @ np.asarray(tau, float), [0.0]])
    return np.linalg.solve(A, b)


def test_accelerations_match_numeric_solve_for_random_inputs():
    rng = np.random.default_rng(2015)
    for _ in range(500):
        J = rng.uniform(0.01, 1e5, 3)
        rs, rr = rng.uniform(0.01, 0.5), rng.uniform(0.05, 1.5)
        tau = rng.uniform(-1e5, 1e5, 3)
        ref = eq39_numeric(J, rs, rr, tau)
        got = np.array(cstsim.gearbox.accelerations(J, (rs, rr), tau))
        # both solve the same well-conditioned 4x4 system in double precision;
        # the scale of the largest component bounds the rounding
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_accelerations_obey_the_kinematic_constraint():
    J, rs, rr = (3.0, 50.0, 10.0), 0.1, 0.4
    aS, aC, aR, _ = cstsim.gearbox.accelerations(J, (rs, rr), (100.0, -40.0, 25.0))
    # Eq. 3.1 differentiated: (r_S + r_R) aC = r_S aS + r_R aR
    assert (rs + rr) * aC == pytest.approx(rs * aS + rr * aR, rel=1e-13, abs=1e-13)


def test_static_torque_ratios_eqs_318_319():
    # with the sun held at constant speed the Eq. 3.9 reactions give the ratios
    # of Eqs. 3.18 and 3.19; here: an equal-torque check via accelerations = 0
    rs, rr, tau_load = 0.12, 0.48, 400.0
    tau_sun = tau_load / (1 + rr / rs)
    tau_clutch = tau_load / (1 + rs / rr)
    a = cstsim.gearbox.accelerations((6.0, 80.0, 60.0), (rs, rr), (tau_sun, tau_load, tau_clutch))
    assert np.allclose(a[:3], 0.0, atol=1e-12)
    assert a[3] == pytest.approx(tau_load / (rs + rr), rel=1e-12)


def test_bad_inertia_is_refused():
    with pytest.raises(ValueError, match="> 0"):
        cstsim.gearbox.accelerations((0.0, 1.0, 1.0), (0.1, 0.4), (1.0, 1.0, 1.0))
