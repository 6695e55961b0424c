"""Planetary stage of the CST (thesis Ch. 3), evaluated by the C core."""

from __future__ import annotations

from ._core import ffi, lib


def accelerations(
    inertias: tuple[float, float, float],
    radii: tuple[float, float],
    torques: tuple[float, float, float],
) -> tuple[float, float, float, float]:
    """Accelerations of sun, carrier and ring, and the mesh force (thesis Eq. 3.9).

    Parameters
    ----------
    inertias : (J_S, J_C, J_R), each > 0. [kg m^2]
    radii : (r_S, r_R), sun and ring pitch radii, each > 0. [m]
    torques : (tau_sun, tau_load, tau_clutch) in the thesis's signs: tau_sun
        drives, tau_load and tau_clutch brake. [N m]

    Returns
    -------
    (dw_S/dt, dw_C/dt, dw_R/dt, F) in [rad/s^2, rad/s^2, rad/s^2, N].

    Notes
    -----
    Solves J_i dw_i/dt + K_i F = kappa_i tau_i (Eqs. 3.6-3.8) with
    K = [-r_S, r_S + r_R, -r_R], kappa = diag(-1, 1, -1) and the differentiated
    kinematic constraint K^T dw/dt = 0 (from Eq. 3.1).
    """
    J = ffi.new("double[3]", [float(x) for x in inertias])
    tau = ffi.new("double[3]", [float(x) for x in torques])
    out = ffi.new("double[4]")
    r_sun, r_ring = (float(x) for x in radii)
    if lib.cst_gearbox_accelerations(J, r_sun, r_ring, tau, out) != 0:
        raise ValueError("inertias and radii must all be > 0")
    return out[0], out[1], out[2], out[3]
