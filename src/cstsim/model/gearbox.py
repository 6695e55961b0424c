"""Planetary stage of the CST (thesis Ch. 3) and the gear relations the replay of
plant logs uses (thesis Ch. 6-7), evaluated by the C core."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import core
from ..core import CoreModel

if TYPE_CHECKING:
    from .params import ParameterSet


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
    return core.gearbox_accelerations(inertias, radii, torques)


def lossy_accelerations(
    inertias: tuple[float, float, float],
    radii: tuple[float, float],
    torques: tuple[float, float, float],
    mesh_loss: float,
    sun_speed: float,
) -> tuple[float, float, float, float, float]:
    """:func:`accelerations` with the meshes' and bearings' losses (``gearbox.mesh_loss``,
    docs/model.md section 11, C39): while the sun drives the meshes (K_S F omega_S > 0
    at ``sun_speed`` omega_S [rad/s]) its lever in its own equation is K_S (1 + zeta).
    Returns (dw_S/dt, dw_C/dt, dw_R/dt, F, P_mesh), P_mesh = zeta K_S F omega_S the
    power the meshes dissipate (0 while the sun does not drive them). [W]"""
    return core.gearbox_lossy_accelerations(inertias, radii, torques, mesh_loss, sun_speed)


def gear_model(pset: ParameterSet | CoreModel) -> CoreModel:
    """A C model holding the set's values, for the gear relations (no need to initialise).

    A model is passed through, so that one replay builds it once."""
    if isinstance(pset, CoreModel):
        return pset
    model = CoreModel()
    pset.apply_to(model)
    return model


def kinematics(pset: ParameterSet | CoreModel, motor_speed, output_speed):
    """(omega_sun, omega_carrier, omega_ring) from the measured motor and output speeds,
    both positive forward (Eqs. 3.2, 6.1). [rad/s]"""
    return gear_model(pset).replay_kinematics(motor_speed, output_speed)


def static_torques(
    pset: ParameterSet | CoreModel, input_power, motor_speed, bias=None, ring_accel=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(tau_in, tau_clutch, tau_load, tau_clutch_dynamic) from the input power. [N m]

    Eqs. 7.1-7.5 for a steadily running gearbox; ``tau_clutch_dynamic`` adds the ring's
    acceleration term of Eq. 3.8 (None without ``ring_accel``)."""
    model = gear_model(pset)
    tau_in, tau_clutch, tau_load = model.replay_torques(input_power, motor_speed, bias)
    dynamic = None
    if ring_accel is not None:
        # the C call gives one clutch torque: here the one with the acceleration term
        dynamic = model.replay_torques(input_power, motor_speed, bias, ring_accel)[1]
    return tau_in, tau_clutch, tau_load, dynamic


def viscous_input_torque(pset: ParameterSet | CoreModel) -> float:
    """tau_visc,max at the motor (Eqs. 7.6, 7.7). [N m]"""
    return gear_model(pset).replay_viscous_input_torque()
