"""Independent reference for the clutch cooling model of ``docs/cooling.md``.

Written from that specification alone, in plain Python with numpy and scipy: the thermal
side of cstsim (separator discs, friction-disc cores, pack oil, sump, cooler and the
damage indices) driven by a *prescribed* clutch power, slip speed and applied force, so
that it can be compared with the C core on a run whose mechanical outputs are known, and
closed forms for the tests. Equation labels in brackets, such as (C7), are those of
``docs/cooling.md``; thesis equation numbers (4.9-4.14) are Martinsson (2015),
LiTH-ISY-EX--15/4895--SE.

Organisation
------------
* oil properties against temperature (C10-C14) and the oil enthalpy;
* the groove-flow heat transfer coefficient as pure functions (C15-C24);
* the cooler by effectiveness-NTU (C33-C35);
* :class:`Cooling`, every parameter of the thermal side in SI units (temperatures in degC),
  whose defaults are the thesis model, and :func:`cooling_from_dotted` for the dotted
  parameter names of the specification;
* :class:`Drive` (a prescribed start) and :class:`PeriodicDrive` (a duty);
* :func:`simulate`, the method-of-steps driver around ``scipy.integrate.solve_ivp``;
* closed forms (thesis step response, sump and cooler steady state, effectiveness cap);
* the duty: per-start reports, the periodic steady state and the allowed starts per hour;
* :func:`fit_htc_map`, the calibration of the free coefficients to an HTC map.
"""

from __future__ import annotations

import bisect
import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares

DATA = Path(__file__).resolve().parents[1] / "src" / "cstsim" / "data"
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
KELVIN = 273.15

# ---------------------------------------------------------------------------------------
# Oil properties (docs/cooling.md section 2.6)
# ---------------------------------------------------------------------------------------


def walther_coefficients(nu_1, temp_1, nu_2, temp_2):
    """Coefficients (A, B) of Walther's relation through two points (C13).

    log10(log10(nu + 0.7)) = A - B log10(T), nu in mm^2/s (cSt), T in K (ASTM D341).

    Parameters
    ----------
    nu_1, nu_2 : kinematic viscosities. [m^2/s]
    temp_1, temp_2 : temperatures of the two points. [degC]
    """
    z1 = math.log10(math.log10(nu_1 * 1e6 + 0.7))
    z2 = math.log10(math.log10(nu_2 * 1e6 + 0.7))
    x1 = math.log10(temp_1 + KELVIN)
    x2 = math.log10(temp_2 + KELVIN)
    b = (z1 - z2) / (x2 - x1)
    return z1 + b * x1, b


def walther_viscosity(temp, a, b):
    """Kinematic viscosity from Walther's relation (C13). [m^2/s]; ``temp`` in degC."""
    return (10.0 ** (10.0 ** (a - b * np.log10(np.asarray(temp) + KELVIN))) - 0.7) * 1e-6


@dataclass(frozen=True)
class Oil:
    """Lube oil whose properties follow docs/cooling.md (C10-C14).

    ``viscosity`` and ``density`` are the values at ``reference_temperature``
    (``clutch.oil_viscosity``, ``clutch.oil_density``); the viscosity is constant unless
    ``viscosity_100`` is given, the density is constant unless ``expansion`` is non-zero.
    """

    viscosity: float = 68e-6  # [m^2/s] at the reference temperature
    density: float = 870.0  # [kg/m^3] at the reference temperature
    reference_temperature: float = 40.0  # [degC]
    viscosity_100: float | None = None  # [m^2/s] at 100 degC; None: constant viscosity
    expansion: float = 0.0  # [1/K]
    heat_capacity: float = 1940.0  # [J/(kg K)] at the reference temperature
    heat_capacity_slope: float = 3.6  # [J/(kg K^2)]
    conductivity: float = 0.130  # [W/(m K)] at the reference temperature
    conductivity_slope: float = -7.1e-5  # [W/(m K^2)]

    @cached_property
    def walther(self):
        if self.viscosity_100 is None:
            return None
        return walther_coefficients(
            self.viscosity, self.reference_temperature, self.viscosity_100, 100.0
        )

    def kinematic_viscosity(self, temp):
        """nu(T) (C13), or the constant ``viscosity``. [m^2/s]; ``temp`` a number."""
        if self.walther is None:
            return self.viscosity
        a, b = self.walther
        return (10.0 ** (10.0 ** (a - b * math.log10(temp + KELVIN))) - 0.7) * 1e-6

    def rho(self, temp):
        """rho(T) = rho_ref (1 - beta (T - T_ref)) (C10). [kg/m^3]"""
        return self.density * (1.0 - self.expansion * (temp - self.reference_temperature))

    def cp(self, temp):
        """c_p(T) = c_ref + c' (T - T_ref) (C11). [J/(kg K)]"""
        return self.heat_capacity + self.heat_capacity_slope * (temp - self.reference_temperature)

    def k(self, temp):
        """k(T) = k_ref + k' (T - T_ref) (C12). [W/(m K)]"""
        return self.conductivity + self.conductivity_slope * (temp - self.reference_temperature)

    def dynamic_viscosity(self, temp):
        """mu = nu rho (thesis Eq. 4.8). [Pa s]"""
        return self.kinematic_viscosity(temp) * self.rho(temp)

    def prandtl(self, temp):
        """Pr = mu c_p / k. [-]"""
        return self.dynamic_viscosity(temp) * self.cp(temp) / self.k(temp)

    def enthalpy(self, temp):
        """Specific enthalpy H(T) = int_{T_ref}^T c_p dT (C14). [J/kg]"""
        x = temp - self.reference_temperature
        return self.heat_capacity * x + 0.5 * self.heat_capacity_slope * x * x

    def temperature_rise(self, temp, dh):
        """The rise dT with H(temp + dT) - H(temp) = dh (C14), stable as c' -> 0. [K]"""
        c = self.cp(temp)
        return 2.0 * dh / (c + math.sqrt(c * c + 2.0 * self.heat_capacity_slope * dh))


# ---------------------------------------------------------------------------------------
# Groove-flow heat transfer coefficient (docs/cooling.md sections 2.1-2.5)
# ---------------------------------------------------------------------------------------

RE_LAMINAR, RE_TURBULENT = 2300.0, 4000.0  # blend window (C20)


def hydraulic_diameter(width, depth):
    """D_h = 4 (w d) / (2 (w + d)) = 2 w d / (w + d) of a rectangular groove (C16). [m]"""
    return 2.0 * width * depth / (width + depth)


def nusselt_hausen(graetz):
    """Mean Nusselt number of thermally developing laminar flow, constant wall
    temperature (Hausen 1943): Nu = 3.66 + 0.0668 Gz / (1 + 0.04 Gz^(2/3)) (C18)."""
    return 3.66 + 0.0668 * graetz / (1.0 + 0.04 * graetz ** (2.0 / 3.0))


def nusselt_gnielinski(reynolds, prandtl, dh_over_length):
    """Gnielinski (1976) with Petukhov's friction factor and the entry factor (C19)."""
    f = (0.790 * math.log(reynolds) - 1.64) ** -2
    nu = (f / 8.0) * (reynolds - 1000.0) * prandtl
    nu /= 1.0 + 12.7 * math.sqrt(f / 8.0) * (prandtl ** (2.0 / 3.0) - 1.0)
    return nu * (1.0 + dh_over_length ** (2.0 / 3.0))


def turbulent_weight(reynolds):
    """Cubic smoothstep s(x) = x^2 (3 - 2x), x = (Re - 2300)/(4000 - 2300) clipped to
    [0, 1] (C20): 0 in laminar flow, 1 in turbulent flow, C1 at both joins."""
    x = (reynolds - RE_LAMINAR) / (RE_TURBULENT - RE_LAMINAR)
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class GrooveFlow:
    """Everything (C15)-(C21) computes for one operating point, for tests and outputs."""

    velocity: float  # [m/s]
    hydraulic_diameter: float  # [m]
    reynolds: float
    prandtl: float
    graetz: float
    nusselt_laminar: float  # including the viscosity-ratio factor
    nusselt_turbulent: float  # including the Prandtl-ratio factor (NaN below 2300)
    weight: float  # turbulent weight s
    nusselt: float
    htc: float  # h_g without the coefficient C_g [W/(m^2 K)]


def groove_flow(flow_per_face, n_grooves, width, depth, length, oil, bulk_temp, wall_temp):
    """Groove-flow heat transfer at one operating point (C15-C21).

    Parameters
    ----------
    flow_per_face : oil mass flow through the grooves of one friction face. [kg/s]
    n_grooves : grooves per face N_g. [-]
    width, depth, length : groove width w, depth d, length L. [m]
    oil : :class:`Oil`.
    bulk_temp : bulk oil temperature, the channel inlet T_in. [degC]
    wall_temp : wall (separator) temperature for the property-ratio factors. [degC]
    """
    dh = hydraulic_diameter(width, depth)
    rho = float(oil.rho(bulk_temp))
    velocity = flow_per_face / (rho * n_grooves * width * depth)
    nu_b = float(oil.kinematic_viscosity(bulk_temp))
    re = velocity * dh / nu_b
    pr = float(oil.prandtl(bulk_temp))
    gz = re * pr * dh / length
    visc_ratio = float(oil.dynamic_viscosity(bulk_temp) / oil.dynamic_viscosity(wall_temp))
    nu_lam = nusselt_hausen(gz) * visc_ratio**0.14
    s = turbulent_weight(re)
    if s > 0.0:
        pr_ratio = pr / float(oil.prandtl(wall_temp))
        nu_turb = nusselt_gnielinski(re, pr, dh / length) * pr_ratio**0.11
    else:
        nu_turb = math.nan
    nu = nu_lam if s == 0.0 else (1.0 - s) * nu_lam + s * nu_turb
    return GrooveFlow(
        velocity, dh, re, pr, gz, nu_lam, nu_turb, s, nu, nu * float(oil.k(bulk_temp)) / dh
    )


def slip_htc(slip_speed, oil, film_temp, coefficient=0.62):
    """Rotating-disc term h_r = C_r k (|omega_slip| / nu)^0.5 Pr^(1/3) (C22). [W/(m^2 K)]

    With C_r = 0.62 it is the high-Prandtl limit of the laminar rotating disc (Sparrow and
    Gregg 1959); properties at the film temperature."""
    nu = float(oil.kinematic_viscosity(film_temp))
    return (
        coefficient
        * float(oil.k(film_temp))
        * math.sqrt(abs(slip_speed) / nu)
        * float(oil.prandtl(film_temp)) ** (1.0 / 3.0)
    )


def combine_htc(h_groove, h_slip, exponent=2.0):
    """h = (h_g^n + h_r^n)^(1/n) (C23). [W/(m^2 K)]"""
    return (h_groove**exponent + h_slip**exponent) ** (1.0 / exponent)


def effectiveness(ntu):
    """Channel effectiveness eps = 1 - exp(-NTU) (C25), exact for small NTU."""
    return -math.expm1(-ntu)


def effectiveness_over_ntu(ntu):
    """eps / NTU, with its limit 1 at NTU = 0."""
    return 1.0 if ntu < 1e-300 else -math.expm1(-ntu) / ntu


# ---------------------------------------------------------------------------------------
# Cooler (docs/cooling.md section 3.3)
# ---------------------------------------------------------------------------------------


def counterflow_effectiveness(ntu, cr):
    """Counterflow eps(NTU, C_r) (C33), with the limit NTU/(1 + NTU) at C_r = 1."""
    if ntu <= 0.0:
        return 0.0
    a = ntu * (1.0 - cr)
    if abs(a) < 1e-8:  # removable singularity at C_r = 1: expand to first order in a
        e0 = ntu / (1.0 + ntu)
        return e0 + a * (1.0 - e0) * e0 / (2.0 * ntu) if ntu > 0 else 0.0
    ex = math.exp(-a)
    return (1.0 - ex) / (1.0 - cr * ex)


def crossflow_effectiveness(ntu, cr):
    """Cross flow, both fluids unmixed (C34): 1 - exp[(NTU^0.22/C_r)(exp(-C_r NTU^0.78) - 1)];
    1 - exp(-NTU) at C_r = 0."""
    if ntu <= 0.0:
        return 0.0
    if cr < 1e-12:
        return -math.expm1(-ntu)
    return -math.expm1((ntu**0.22 / cr) * math.expm1(-cr * ntu**0.78))


COOLANT_HEAT_CAPACITY = {"water": 4180.0, "air": 1007.0}


# ---------------------------------------------------------------------------------------
# HTC table (the thesis model's look-up, Eq. 4.11)
# ---------------------------------------------------------------------------------------


class HtcTable:
    """HTC(F, n) from a cstsim CSV map: bilinear, clamped; SI look-up arguments."""

    def __init__(self, path):
        lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("#")]
        head = [c.strip() for c in lines[0].split(",")]
        if "[kN]" not in head[0] or "[rpm]" not in head[0]:
            raise ValueError(f"expected 'F [kN] / n [rpm]', got {head[0]!r}")
        rows = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])
        self.force = [1e3 * f for f in rows[:, 0]]
        self.speed = [RPM * float(n) for n in head[1:]]
        self.values = rows[:, 1:]

    @staticmethod
    def _cell(axis, x):
        x = min(max(x, axis[0]), axis[-1])
        i = min(max(bisect.bisect_right(axis, x) - 1, 0), len(axis) - 2)
        return i, (x - axis[i]) / (axis[i + 1] - axis[i])

    def __call__(self, force, speed):
        i, u = self._cell(self.force, force)
        j, v = self._cell(self.speed, speed)
        z = self.values
        return float(
            (1 - u) * (1 - v) * z[i, j]
            + u * (1 - v) * z[i + 1, j]
            + (1 - u) * v * z[i, j + 1]
            + u * v * z[i + 1, j + 1]
        )


# ---------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cooling:
    """The thermal side of cstsim in SI units (temperatures in degC).

    Every default is the thesis model (Eqs. 4.9-4.14): one lumped separator, all heat into
    the separators, one cooled face for N_f = N_sep, no oil stream, oil at T_amb."""

    # clutch geometry and separator (existing parameters)
    outer_radius: float
    inner_radius: float
    friction_surfaces: int
    separator_discs: int
    separator_thickness: float
    separator_density: float = 7850.0
    separator_heat_capacity: float = 460.0
    ambient_temperature: float = 40.0
    initial_temperature: float | None = None
    # HTC (existing): "constant" (htc_value), "table" or "groove-flow"
    htc_model: str = "constant"
    htc_value: float = 375.0
    htc_table: HtcTable | None = None
    htc_map_scaling: str = "raw"
    reference_area: float = math.pi * (0.0628**2 - 0.0318**2)
    reference_radius: float = 0.049
    htc_scale: float = 1.0
    htc_delay: float | str = 0.0  # or "from-flow"
    htc_rise_time: float = 0.0
    htc_fall_time: float = 0.0
    # 1. faces and heat split
    cooled_faces: float | None = None  # None: N_f / N_sep
    separator_heat_fraction: float | str = 1.0  # or "effusivity"
    separator_conductivity: float = 50.0
    lining_conductivity: float = 0.2
    lining_density: float = 1100.0
    lining_heat_capacity: float = 1500.0
    # 2. groove flow
    groove_count: int | None = None
    groove_width: float | None = None
    groove_depth: float | None = None
    groove_length: float | None = None  # None: R_o - R_i
    groove_coefficient: float = 1.0
    slip_coefficient: float = 0.62
    htc_blend_exponent: float = 2.0
    htc_pressure_reference: float | None = None  # None: no pressure factor
    effectiveness_limit: bool | str = "auto"
    oil: Oil = field(default_factory=Oil)
    lube_flow: float | None = None  # [m^3/s] per pack; None: no oil stream
    feed_volume: float | None = None  # [m^3]
    # 3. oil path
    sump_oil_mass: float | None = None  # None: no sump node (inlet at T_amb)
    sump_initial_temperature: float | None = None
    air_temperature: float | None = None
    case_ua: float = 0.0
    mesh_loss_fraction: float = 0.0
    coolant: str = "none"  # "none", "water", "air"
    cooler_ua: float = 0.0
    coolant_flow: float = 0.0  # [kg/s]
    coolant_temperature: float | None = None
    coolant_heat_capacity: float | None = None
    cooler_arrangement: str = "counterflow"
    # 4. pack model
    pack_model: str = "lumped"  # or "three-node"
    friction_discs: int | None = None  # None: N_sep + 1
    disc_core_thickness: float | None = None
    disc_core_density: float = 7850.0
    disc_core_heat_capacity: float = 460.0
    lining_thickness: float = 0.8e-3
    pack_oil_volume: float = 0.0
    # 6. damage
    oxidation_reference_temperature: float = 60.0
    oxidation_doubling_interval: float = 10.0
    separator_limit: float = 150.0

    # -- derived quantities ------------------------------------------------------------
    @property
    def area(self):
        """A_clutch = pi (R_o^2 - R_i^2) (thesis 4.18). [m^2]"""
        return math.pi * (self.outer_radius**2 - self.inner_radius**2)

    @property
    def effective_radius(self):
        ro, ri = self.outer_radius, self.inner_radius
        return 2.0 / 3.0 * (ro**3 - ri**3) / (ro**2 - ri**2)

    @property
    def separator_mass_heat(self):
        """M_SD C_p,SD of one separator (thesis 4.14). [J/K]"""
        return (
            self.separator_density
            * self.area
            * self.separator_thickness
            * (self.separator_heat_capacity)
        )

    @property
    def faces(self):
        """n_c, cooled faces per separator (C1)."""
        if self.cooled_faces is None:
            return self.friction_surfaces / self.separator_discs
        return float(self.cooled_faces)

    @property
    def heat_fraction(self):
        """phi, the share of the friction heat into the separators (C3, C4)."""
        if self.separator_heat_fraction == "effusivity":
            e_s = math.sqrt(
                self.separator_conductivity * self.separator_density * self.separator_heat_capacity
            )
            e_f = math.sqrt(
                self.lining_conductivity * self.lining_density * self.lining_heat_capacity
            )
            return e_s / (e_s + e_f)
        return float(self.separator_heat_fraction)

    @property
    def uses_stream_limit(self):
        if self.effectiveness_limit == "auto":
            return self.htc_model == "groove-flow"
        return bool(self.effectiveness_limit)

    @property
    def length(self):
        return (
            self.outer_radius - self.inner_radius
            if self.groove_length is None
            else self.groove_length
        )

    @property
    def groove_area(self):
        """A_g = N_g w L, the separator area one face's grooves wet (C17); 0 without
        grooves. [m^2]"""
        if self.groove_count is None:
            return 0.0
        return self.groove_count * self.groove_width * self.length

    @property
    def delay(self):
        if self.htc_delay == "from-flow":
            return self.feed_volume / self.lube_flow
        return float(self.htc_delay)

    @property
    def has_sump(self):
        return self.sump_oil_mass is not None

    @property
    def has_cooler(self):
        return self.coolant != "none"

    @property
    def three_node(self):
        return self.pack_model == "three-node"

    @property
    def n_friction_discs(self):
        return self.separator_discs + 1 if self.friction_discs is None else self.friction_discs

    @property
    def disc_heat_capacity(self):
        """C_d of all friction discs: steel cores plus two linings each (C40). [J/K]"""
        core = (
            self.disc_core_density
            * self.area
            * self.disc_core_thickness
            * (self.disc_core_heat_capacity)
        )
        lining = (
            2.0
            * self.lining_density
            * self.area
            * self.lining_thickness
            * (self.lining_heat_capacity)
        )
        return self.n_friction_discs * (core + lining)

    @property
    def air(self):
        return self.ambient_temperature if self.air_temperature is None else self.air_temperature

    @property
    def coolant_inlet(self):
        return self.air if self.coolant_temperature is None else self.coolant_temperature

    @property
    def coolant_cp(self):
        if self.coolant_heat_capacity is not None:
            return self.coolant_heat_capacity
        return COOLANT_HEAT_CAPACITY[self.coolant]

    def check(self):  # noqa: C901 (one rule after another, as section 7 lists them)
        """The consistency rules of docs/cooling.md section 7; raises ValueError."""
        problems = []
        if not 0.0 < self.faces <= 2.0:
            problems.append(f"cooled_faces = {self.faces} must lie in (0, 2]")
        if not 0.0 <= self.heat_fraction <= 1.0:
            problems.append("separator_heat_fraction must lie in [0, 1]")
        if self.htc_model == "groove-flow":
            if None in (self.groove_count, self.groove_width, self.groove_depth):
                problems.append("groove-flow needs groove_count, groove_width, groove_depth")
            if self.lube_flow is None:
                problems.append("groove-flow needs oil.lube_flow")
            if self.htc_blend_exponent < 2.0:
                problems.append("htc_blend_exponent must be >= 2 (C1 at zero slip)")
        if self.uses_stream_limit and self.lube_flow is None:
            problems.append("the effectiveness limit needs oil.lube_flow")
        if self.has_sump and self.lube_flow is None:
            problems.append("a sump node needs oil.lube_flow")
        if self.has_cooler and not self.has_sump:
            problems.append("a cooler needs a sump node")
        if self.three_node:
            if self.disc_core_thickness is None:
                problems.append("three-node needs thermal.disc_core_thickness")
            if abs(self.faces - self.friction_surfaces / self.separator_discs) > 1e-12:
                problems.append("three-node needs cooled_faces = N_f / N_sep")
            if self.htc_model == "groove-flow" and self.lining_thickness <= self.groove_depth:
                problems.append("lining_thickness must exceed groove_depth")
        if self.pack_oil_volume > 0.0 and self.lube_flow is None:
            problems.append("a pack oil volume needs oil.lube_flow")
        if self.htc_delay == "from-flow" and (self.feed_volume is None or self.lube_flow is None):
            problems.append("htc_delay = 'from-flow' needs oil.feed_volume and oil.lube_flow")
        if problems:
            raise ValueError("; ".join(problems))
        return self


# dotted parameter names of the specification -> Cooling fields (oil.* go to Oil)
DOTTED = {
    "clutch.outer_radius": "outer_radius",
    "clutch.inner_radius": "inner_radius",
    "clutch.friction_surfaces": "friction_surfaces",
    "clutch.separator_discs": "separator_discs",
    "clutch.friction_discs": "friction_discs",
    "clutch.groove_count": "groove_count",
    "clutch.groove_width": "groove_width",
    "clutch.groove_depth": "groove_depth",
    "clutch.groove_length": "groove_length",
    "thermal.separator_thickness": "separator_thickness",
    "thermal.separator_density": "separator_density",
    "thermal.separator_heat_capacity": "separator_heat_capacity",
    "thermal.ambient_temperature": "ambient_temperature",
    "thermal.initial_temperature": "initial_temperature",
    "thermal.htc_map_scaling": "htc_map_scaling",
    "thermal.reference_area": "reference_area",
    "thermal.reference_radius": "reference_radius",
    "thermal.htc_scale": "htc_scale",
    "thermal.htc_delay": "htc_delay",
    "thermal.htc_rise_time": "htc_rise_time",
    "thermal.htc_fall_time": "htc_fall_time",
    "thermal.cooled_faces": "cooled_faces",
    "thermal.separator_heat_fraction": "separator_heat_fraction",
    "thermal.separator_conductivity": "separator_conductivity",
    "thermal.lining_conductivity": "lining_conductivity",
    "thermal.lining_density": "lining_density",
    "thermal.lining_heat_capacity": "lining_heat_capacity",
    "thermal.lining_thickness": "lining_thickness",
    "thermal.groove_coefficient": "groove_coefficient",
    "thermal.slip_coefficient": "slip_coefficient",
    "thermal.htc_blend_exponent": "htc_blend_exponent",
    "thermal.htc_pressure_reference": "htc_pressure_reference",
    "thermal.effectiveness_limit": "effectiveness_limit",
    "thermal.pack_model": "pack_model",
    "thermal.disc_core_thickness": "disc_core_thickness",
    "thermal.disc_core_density": "disc_core_density",
    "thermal.disc_core_heat_capacity": "disc_core_heat_capacity",
    "thermal.pack_oil_volume": "pack_oil_volume",
    "thermal.separator_limit": "separator_limit",
    "oil.lube_flow": "lube_flow",
    "oil.feed_volume": "feed_volume",
    "oil.oxidation_reference_temperature": "oxidation_reference_temperature",
    "oil.oxidation_doubling_interval": "oxidation_doubling_interval",
    "sump.oil_mass": "sump_oil_mass",
    "sump.initial_temperature": "sump_initial_temperature",
    "sump.air_temperature": "air_temperature",
    "sump.case_ua": "case_ua",
    "sump.mesh_loss_fraction": "mesh_loss_fraction",
    "cooler.coolant": "coolant",
    "cooler.ua": "cooler_ua",
    "cooler.coolant_flow": "coolant_flow",
    "cooler.coolant_temperature": "coolant_temperature",
    "cooler.coolant_heat_capacity": "coolant_heat_capacity",
    "cooler.arrangement": "cooler_arrangement",
}
OIL_DOTTED = {
    "clutch.oil_viscosity": "viscosity",
    "clutch.oil_density": "density",
    "oil.reference_temperature": "reference_temperature",
    "oil.viscosity_100": "viscosity_100",
    "oil.expansion_coefficient": "expansion",
    "oil.heat_capacity": "heat_capacity",
    "oil.heat_capacity_slope": "heat_capacity_slope",
    "oil.conductivity": "conductivity",
    "oil.conductivity_slope": "conductivity_slope",
}

# Factor to SI of the units written in the parameter files and in this module.
UNITS = {
    "": 1.0,
    "m": 1.0,
    "mm": 1e-3,
    "m^2": 1.0,
    "m^3": 1.0,
    "L": 1e-3,
    "kg": 1.0,
    "kg/m^3": 1.0,
    "m^2/s": 1.0,
    "cSt": 1e-6,
    "1/K": 1.0,
    "J/kg/K": 1.0,
    "J/kg/K^2": 1.0,
    "W/m/K": 1.0,
    "W/m/K^2": 1.0,
    "W/K": 1.0,
    "kW/K": 1e3,
    "W/m^2/K": 1.0,
    "degC": 1.0,
    "K": 1.0,
    "s": 1.0,
    "kg/s": 1.0,
    "L/min": 1e-3 / 60.0,
    "N": 1.0,
    "kN": 1e3,
    "Pa": 1.0,
    "MPa": 1e6,
    "rad/s": 1.0,
    "rpm": RPM,
}


def to_si(value):
    """``"0.42 m"`` -> 0.42, ``"250 L/min"`` -> 4.17e-3; numbers pass; words stay words."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return value
    if isinstance(value, (int, float)):
        return value
    number, _, unit = value.strip().partition(" ")
    try:
        x = float(number)
    except ValueError:
        return value
    return x * UNITS[unit.strip()]


def _flatten(table, prefix=""):
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def read_set(name):
    """A built-in parameter set as a flat {dotted name: value as written} dict."""
    raw = tomllib.loads((DATA / "params" / f"{name}.toml").read_text())
    return {k: v for k, v in _flatten(raw).items() if not k.startswith("set.")}


def cooling_from_dotted(values):
    """A :class:`Cooling` from dotted names (unknown names of other components are
    ignored). ``thermal.htc`` is a number, a table name or ``"groove-flow"``."""
    kw, oil_kw = {}, {}
    for key, value in values.items():
        if key in DOTTED:
            kw[DOTTED[key]] = to_si(value)
        elif key in OIL_DOTTED:
            oil_kw[OIL_DOTTED[key]] = to_si(value)
    htc = values.get("thermal.htc", 375.0)
    if isinstance(htc, str) and htc == "groove-flow":
        kw["htc_model"] = "groove-flow"
    elif isinstance(htc, str):
        kw["htc_model"] = "table"
        kw["htc_table"] = HtcTable(DATA / "htc" / f"{htc}.csv")
    else:
        kw["htc_model"], kw["htc_value"] = "constant", float(htc)
    for count in ("friction_surfaces", "separator_discs", "friction_discs", "groove_count"):
        if count in kw and kw[count] is not None:
            kw[count] = int(kw[count])
    return Cooling(oil=Oil(**oil_kw), **kw).check()


def cooling_for_set(name, extra=None):
    """The set's existing thermal parameters plus ``extra`` (dotted names)."""
    values = read_set(name)
    values.update(extra or {})
    return cooling_from_dotted(values)


# ---------------------------------------------------------------------------------------
# Prescribed drives
# ---------------------------------------------------------------------------------------


class Drive:
    """A prescribed start: clutch power (or torque), slip speed, applied force and
    optionally the mesh-loss power, piecewise linear in time, zero after ``duration``.

    Parameters
    ----------
    time : sample times, increasing. [s]
    slip_speed : omega_slip. [rad/s]
    applied_force : F_app (for the table look-up and the pressure factor). [N]
    power : clutch power omega_slip tau_clutch. [W]
    torque : tau_clutch; if given, P = tau omega of the two interpolants. [N m]
    mesh_power : mesh-loss heat into the sump (C31). [W]
    """

    def __init__(self, time, slip_speed, applied_force, power=None, torque=None, mesh_power=None):
        self.t = np.asarray(time, dtype=float)
        self.w = np.asarray(slip_speed, dtype=float) * np.ones_like(self.t)
        self.f = np.asarray(applied_force, dtype=float) * np.ones_like(self.t)
        self.tau = (
            None if torque is None else np.asarray(torque, dtype=float) * np.ones_like(self.t)
        )
        self.p = None if power is None else np.asarray(power, dtype=float) * np.ones_like(self.t)
        self.pm = np.zeros_like(self.t) if mesh_power is None else np.asarray(mesh_power, float)
        if (self.tau is None) == (self.p is None):
            raise ValueError("give exactly one of power and torque")
        self.duration = float(self.t[-1])
        self.knots = [float(x) for x in np.unique(self.t)]
        self._tl = self.t.tolist()
        last = self.p if self.p is not None else self.tau
        self._cols = [self.w.tolist(), self.f.tolist(), self.pm.tolist(), last.tolist()]

    @classmethod
    def constant(cls, duration, slip_speed, applied_force, power=None, torque=None):
        return cls([0.0, duration], slip_speed, applied_force, power=power, torque=torque)

    @classmethod
    def from_timeseries(cls, df, mesh_loss_fraction=0.0, trim=True):
        """From a cstsim ``Result.timeseries`` (clutch_power, omega_ring, applied_force).

        ``trim`` cuts the series after the last sample with non-zero clutch power (plus one
        sample), the active part of a start; the mesh power is zeta times the motor power."""
        t = df["time"].to_numpy()
        p = df["clutch_power"].to_numpy()
        mesh = mesh_loss_fraction * np.maximum(
            -df["tau_sun"].to_numpy() * df["omega_sun"].to_numpy(), 0.0
        )
        n = len(t)
        if trim and mesh_loss_fraction == 0.0:
            nz = np.nonzero(np.abs(p) > 0.0)[0]
            n = min(len(t), int(nz[-1]) + 2) if len(nz) else 2
        return cls(
            t[:n],
            df["omega_ring"].to_numpy()[:n],
            df["applied_force"].to_numpy()[:n],
            power=p[:n],
            mesh_power=mesh[:n],
        )

    def __call__(self, t):
        """(P, omega_slip, F_app, P_mesh) at time t: the first sample's values before
        t = 0, all zero (idle) after ``duration``."""
        if t > self.duration:
            return 0.0, 0.0, 0.0, 0.0
        t = max(t, 0.0)
        tl = self._tl
        i = min(max(bisect.bisect_right(tl, t) - 1, 0), len(tl) - 2)
        dt = tl[i + 1] - tl[i]
        u = (t - tl[i]) / dt if dt > 0.0 else 1.0
        vals = [a[i] + u * (a[i + 1] - a[i]) for a in self._cols]
        w, f, pm, x = vals
        p = x if self.p is not None else x * w
        return p, w, f, pm

    def energy(self):
        """Exact integral of the clutch power over the drive (piecewise linear or, with a
        torque, piecewise quadratic). [J]"""
        if self.p is not None:
            return float(np.sum(0.5 * (self.p[1:] + self.p[:-1]) * np.diff(self.t)))
        dt = np.diff(self.t)
        a0, a1, b0, b1 = self.tau[:-1], self.tau[1:], self.w[:-1], self.w[1:]
        return float(np.sum(dt * (a0 * b0 / 3 + a1 * b1 / 3 + (a0 * b1 + a1 * b0) / 6)))


class PeriodicDrive:
    """Starts at t = k * interval (k = 0 .. n - 1), each a copy of ``start``; idle between
    (no slip, no clutch heat, zero force: docs/cooling.md section 5). ``idle`` = (P,
    omega_slip, F_app) replaces the idle drive, e.g. the drag of an open clutch while the
    motor keeps running (question 3 of section 12)."""

    def __init__(self, start, interval, n_starts, idle=(0.0, 0.0, 0.0)):
        if interval < start.duration:
            raise ValueError(
                f"interval {interval} s is shorter than the start ({start.duration} s)"
            )
        self.start, self.interval, self.n = start, float(interval), int(n_starts)
        self.idle = (float(idle[0]), float(idle[1]), float(idle[2]), 0.0)
        self.duration = self.n * self.interval
        self.knots = sorted(
            {k * self.interval + x for k in range(self.n) for x in start.knots}
            | {k * self.interval for k in range(self.n + 1)}
        )

    def __call__(self, t):
        k = min(int(t // self.interval), self.n - 1)
        s = t - k * self.interval
        if k < 0 or s > self.start.duration:
            return self.idle
        return self.start(s)


# ---------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------

# state vector layout (unused states keep a zero derivative; the lining index is evaluated
# from the dense solution, see lining_index)
(
    I_TS,
    I_H,
    I_TD,
    I_TPO,
    I_TSUMP,
    I_WCL,
    I_WMESH,
    I_ERES,
    I_ECOOL,
    I_ECASE,
    I_OX,
) = range(11)
N_STATES = 11
STATE_NAMES = (
    "separator_temperature",
    "htc",
    "disc_core_temperature",
    "pack_oil_temperature",
    "sump_temperature",
    "clutch_heat",
    "mesh_heat",
    "reservoir_heat",
    "cooler_heat",
    "case_heat",
    "oxidation_index",
)
SCALE = np.array([100, 1000, 100, 100, 100, 1e7, 1e7, 1e7, 1e7, 1e7, 1], float)


class Model:
    """The thermal equations of docs/cooling.md for one :class:`Cooling`."""

    def __init__(self, cfg: Cooling):
        self.c = cfg.check()
        c = cfg
        self.delay = c.delay
        self.has_lag = c.htc_rise_time > 0.0
        self.phi = c.heat_fraction
        self.n_c = c.faces
        self.a_g = c.groove_area
        self.m_cp = c.separator_mass_heat
        self.c_sep = c.separator_discs * self.m_cp  # all separators
        self.c_disc = c.disc_heat_capacity if c.three_node else 0.0
        self.m_po = c.oil.density * c.pack_oil_volume
        if c.three_node:
            a_land = c.area - self.a_g
            self.g_land = c.lining_conductivity * a_land / c.lining_thickness  # (C41)
            depth = c.groove_depth if self.a_g > 0.0 else 0.0
            self.r_bottom = (c.lining_thickness - depth) / c.lining_conductivity  # (C42)

    # -- the parts ---------------------------------------------------------------------
    def mass_flow(self, y):
        """mdot = rho(T_pump) Q, T_pump = T_sump (or T_amb without a sump) (C9). [kg/s]"""
        c = self.c
        if c.lube_flow is None:
            return 0.0
        t_pump = y[I_TSUMP] if c.has_sump else c.ambient_temperature
        return float(c.oil.rho(t_pump)) * c.lube_flow

    def inlet(self, y, mdot):
        """Pack inlet temperature and cooler duty (C32-C36)."""
        c = self.c
        if not c.has_sump:
            return c.ambient_temperature, 0.0
        ts = y[I_TSUMP]
        if not c.has_cooler:
            return ts, 0.0
        c_oil = mdot * float(c.oil.cp(ts))
        c_cool = c.coolant_flow * c.coolant_cp
        c_min, c_max = min(c_oil, c_cool), max(c_oil, c_cool)
        if c_min <= 0.0:
            return ts, 0.0
        ntu, cr = c.cooler_ua / c_min, c_min / c_max
        eff = (
            counterflow_effectiveness(ntu, cr)
            if c.cooler_arrangement == "counterflow"
            else crossflow_effectiveness(ntu, cr)
        )
        q = eff * c_min * (ts - c.coolant_inlet)
        # the oil leaves the cooler with H(T_in) = H(T_sump) - Q_cooler / mdot (C36)
        return ts + c.oil.temperature_rise(ts, -q / mdot), q

    def htc_input(self, t, y, drive):
        """The lag's input h_in(t) (C8): the HTC before the lag with its slip speed and
        force read tau_delay earlier and its temperatures now. Before t = 0 a single start
        holds its initial drive (the thesis's HTC_table(0)); a duty's period is preceded
        by idle."""
        return self.htc_now(t - self.delay, y, drive)

    def htc_now(self, t, y, drive):
        """The HTC before delay and lag, with the drive read at ``t`` and the temperatures
        of ``y``: constant, table (Eq. 4.11) or groove flow (C23)."""
        c = self.c
        p, w, f, _ = drive(t)
        if c.htc_model == "constant":
            return c.htc_value * c.htc_scale
        if c.htc_model == "table":
            if c.htc_map_scaling == "equivalent":
                f_lk = f * c.reference_area / c.area
                w_lk = abs(w) * c.effective_radius / c.reference_radius
            else:
                f_lk, w_lk = f, abs(w)
            return c.htc_table(f_lk, w_lk) * c.htc_scale
        t_in, _ = self.inlet(y, self.mass_flow(y))
        t_s = y[I_TS]
        h_g = self.groove_part(y, f)
        h_r = slip_htc(w, c.oil, 0.5 * (t_s + t_in), c.slip_coefficient)
        h = combine_htc(h_g * self.a_g / c.area, h_r, c.htc_blend_exponent)  # (C23)
        return h * self.pressure_factor(f) * c.htc_scale

    def pressure_factor(self, force):
        """1 / (1 + p_c / p_ref), p_c = F_app / A_clutch (C24); 1 without p_ref."""
        c = self.c
        if c.htc_pressure_reference is None:
            return 1.0
        return 1.0 / (1.0 + (force / c.area) / c.htc_pressure_reference)

    def groove_part(self, y, force=None):
        """C_g h_g on the groove area (C21), unlagged; times the pressure factor when the
        force is given (the disc-side coupling of the three-node pack)."""
        c = self.c
        mdot = self.mass_flow(y)
        t_in, _ = self.inlet(y, mdot)
        g = groove_flow(
            mdot / c.friction_surfaces,
            c.groove_count,
            c.groove_width,
            c.groove_depth,
            c.length,
            c.oil,
            t_in,
            y[I_TS],
        )
        return c.groove_coefficient * g.htc

    def evaluate(self, t, y, h_in, drive):
        """Every algebraic quantity and the derivatives at (t, y) for the input h_in."""
        c = self.c
        p, w, f, p_mesh = drive(t)
        h = y[I_H] if self.has_lag else h_in
        mdot = self.mass_flow(y)
        t_in, q_cool = self.inlet(y, mdot)
        t_s = y[I_TS]
        d = np.zeros(N_STATES)
        out = {"t_in": t_in, "q_cooler": q_cool, "h": h, "mdot": mdot}
        if not c.three_node:
            if c.uses_stream_limit:
                # capacity rate at the mean of inlet and wall: for a linear c_p it is the
                # mean c_p over the rise, so eps = 1 gives H(T_out) = H(T_SD) (C26)
                c_ch = mdot * float(c.oil.cp(0.5 * (t_in + t_s))) / c.friction_surfaces
                ntu = h * c.area / c_ch
                q_face = c_ch * effectiveness(ntu) * (t_s - t_in)  # (C27)
                out["effectiveness"] = effectiveness(ntu)
            else:
                q_face = h * c.area * (t_s - t_in)  # (C2), thesis Eq. 4.10
            p_sep = self.phi * p / c.separator_discs  # (C3), thesis Eq. 4.9
            d[I_TS] = (p_sep - self.n_c * q_face) / self.m_cp  # (C5), thesis Eq. 4.13
            q_pack = c.separator_discs * self.n_c * q_face + (1.0 - self.phi) * p  # (C29)
            # the table-equivalent HTC on A_clutch (C29b)
            out["htc_effective"] = c_ch * effectiveness(ntu) / c.area if c.uses_stream_limit else h
        else:
            t_d = y[I_TD]
            ua_s = h * c.area
            if self.a_g > 0.0:
                h_gd = self.groove_part(y) * self.pressure_factor(f) * c.htc_scale
                ua_d = self.a_g / (1.0 / h_gd + self.r_bottom) if h_gd > 0.0 else 0.0  # (C42)
            else:
                ua_d = 0.0
            if c.uses_stream_limit:
                ua = ua_s + ua_d
                if ua > 0.0:
                    t_eq = (ua_s * t_s + ua_d * t_d) / ua  # (C43)
                    c_ch = mdot * float(c.oil.cp(0.5 * (t_in + t_eq))) / c.friction_surfaces
                    t_mean = t_eq - (t_eq - t_in) * effectiveness_over_ntu(ua / c_ch)
                else:
                    t_mean = t_in
                q_s, q_d = ua_s * (t_s - t_mean), ua_d * (t_d - t_mean)  # (C44)
            else:
                q_s, q_d = ua_s * (t_s - t_in), ua_d * (t_d - t_in)
            q_land = self.g_land * (t_s - t_d)  # (C41)
            n_f = c.friction_surfaces
            d[I_TS] = (self.phi * p - n_f * (q_land + q_s)) / self.c_sep  # (C45)
            d[I_TD] = ((1.0 - self.phi) * p + n_f * (q_land - q_d)) / self.c_disc  # (C46)
            q_pack = n_f * (q_s + q_d)
            out["htc_effective"] = q_s / (c.area * (t_s - t_in)) if t_s != t_in else h
            out["t_disc"] = t_d
        # pack outlet and pack oil (C28, C30)
        if mdot > 0.0:
            t_ch_out = t_in + c.oil.temperature_rise(t_in, q_pack / mdot)
        else:
            t_ch_out = t_in
        if self.m_po > 0.0:
            t_po = y[I_TPO]
            q_out = mdot * float(c.oil.enthalpy(t_po) - c.oil.enthalpy(t_in))
            d[I_TPO] = (q_pack - q_out) / (self.m_po * float(c.oil.cp(t_po)))
            t_out = t_po
        else:
            q_out, t_out = q_pack, t_ch_out
        # sump (C31) or the constant-temperature reservoir of the thesis
        if c.has_sump:
            ts = y[I_TSUMP]
            q_case = c.case_ua * (ts - c.air)
            d[I_TSUMP] = (q_out - q_cool + p_mesh - q_case) / (
                c.sump_oil_mass * float(c.oil.cp(ts))
            )
            d[I_ECASE] = q_case
            d[I_ECOOL] = q_cool
        else:
            q_case = 0.0
            d[I_ERES] = q_out + p_mesh
        d[I_WCL] = p
        d[I_WMESH] = p_mesh
        # lag of the HTC (thesis Eq. 4.12)
        if self.has_lag:
            tau = c.htc_rise_time if h_in > h else c.htc_fall_time
            d[I_H] = (h_in - h) / tau
        # damage (C51; the lining index C52 is evaluated by lining_index)
        masses, rates = [], []

        def r(temp):
            """Oxidation rate relative to the reference temperature (C51)."""
            return 2.0 ** (
                (temp - c.oxidation_reference_temperature) / c.oxidation_doubling_interval
            )

        if c.has_sump:
            masses.append(c.sump_oil_mass)
            rates.append(r(y[I_TSUMP]))
        if self.m_po > 0.0:
            masses.append(self.m_po)
            rates.append(r(y[I_TPO]))
        if not masses:
            masses, rates = [1.0], [r(t_in)]
        d[I_OX] = float(np.dot(masses, rates) / np.sum(masses)) / 3600.0
        # the lining index (C52) is evaluated from the dense solution: lining_index()
        out.update(
            t_out=t_out,
            q_pack=q_pack,
            q_case=q_case,
            power=p,
            slip=w,
            force=f,
            p_mesh=p_mesh,
            derivative=d,
        )
        return out


# ---------------------------------------------------------------------------------------
# Integration (the delay of docs/cooling.md section 2.7 acts on prescribed drivers)
# ---------------------------------------------------------------------------------------


@dataclass
class Segment:
    t0: float
    t1: float
    sol: object

    def __call__(self, t):
        return self.sol(t)


@dataclass
class Run:
    """A reference run: the dense solution, the model and the drive."""

    model: Model
    drive: object
    segments: list
    y0: np.ndarray
    n_rhs: int = 0
    _starts: list = field(default_factory=list)

    @property
    def t_end(self):
        return self.segments[-1].t1

    @property
    def y_end(self):
        return self.segments[-1].sol(self.segments[-1].t1)

    def state(self, t):
        starts = self._starts if len(self._starts) == len(self.segments) else self._index()
        k = max(bisect.bisect_right(starts, t) - 1, 0)
        return self.segments[k](min(max(t, self.segments[k].t0), self.segments[k].t1))

    def _index(self):
        self._starts = [s.t0 for s in self.segments]
        return self._starts

    def outputs(self, times):
        """Algebraic outputs at ``times``: a dict of arrays."""
        rows = []
        for t in times:
            y = self.state(t)
            o = self.model.evaluate(t, y, self.model.htc_input(t, y, self.drive), self.drive)
            rows.append(
                dict(
                    time=t,
                    separator=y[I_TS],
                    disc=y[I_TD],
                    pack_oil=y[I_TPO],
                    sump=y[I_TSUMP],
                    inlet=o["t_in"],
                    outlet=o["t_out"],
                    htc=o["h"],
                    htc_effective=o["htc_effective"],
                    cooler=o["q_cooler"],
                    power=o["power"],
                    q_pack=o["q_pack"],
                )
            )
        return {k: np.array([r[k] for r in rows]) for k in rows[0]}

    def peak(self, index=I_TS, t0=None, t1=None, n=4001):
        """Maximum of a state over [t0, t1]: a grid on the dense output refined by a
        bounded scalar search around the best grid point; (value, time)."""
        from scipy.optimize import minimize_scalar

        t0 = self.segments[0].t0 if t0 is None else t0
        t1 = self.t_end if t1 is None else t1
        ts = np.linspace(t0, t1, n)
        vals = np.array([self.state(t)[index] for t in ts])
        k = int(np.argmax(vals))
        lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, n - 1)]
        if hi > lo:
            res = minimize_scalar(
                lambda t: -self.state(t)[index],
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-9 * max(1.0, hi)},
            )
            if -res.fun > vals[k]:
                return float(-res.fun), float(res.x)
        return float(vals[k]), float(ts[k])

    def peak_output(self, key, t0=None, t1=None, n=2001):
        t0 = self.segments[0].t0 if t0 is None else t0
        t1 = self.t_end if t1 is None else t1
        ts = np.linspace(t0, t1, n)
        vals = self.outputs(ts)[key]
        k = int(np.argmax(vals))
        return float(vals[k]), float(ts[k])


def initial_state(cfg: Cooling):
    """Initial states: every temperature at T_amb unless given, quadratures at zero."""
    y = np.zeros(N_STATES)
    t0 = cfg.ambient_temperature if cfg.initial_temperature is None else cfg.initial_temperature
    y[I_TS] = t0
    y[I_TD] = t0
    ts = (
        cfg.ambient_temperature
        if cfg.sump_initial_temperature is None
        else (cfg.sump_initial_temperature)
    )
    y[I_TSUMP] = ts
    y[I_TPO] = ts if cfg.has_sump else cfg.ambient_temperature
    return y


def simulate(
    cfg,
    drive,
    t_end=None,
    y0=None,
    rtol=1e-10,
    method="Radau",
    split_at_knots=True,
    max_step=np.inf,
):
    """Integrate the thermal model under a prescribed ``drive`` from t = 0 to ``t_end``.

    With the drive prescribed, the delayed slip speed and force of (C8) are known
    functions of time, so this is an ordinary ODE. The run is split at the drive's knots
    and at the knots plus the delay when ``split_at_knots`` (the inputs have corners
    there).
    ``y0`` (a full state vector) restarts a run; without it the lag starts at h_in(0)
    (thesis Eq. 4.12), as it does when y0's h entry is NaN."""
    model = cfg if isinstance(cfg, Model) else Model(cfg)
    t_end = drive.duration if t_end is None else float(t_end)
    y = initial_state(model.c) if y0 is None else np.array(y0, dtype=float)
    if y0 is None or np.isnan(y[I_H]):
        y[I_H] = model.htc_input(0.0, y, drive)
    run = Run(model, drive, [], y.copy())
    atol = rtol * SCALE
    delay = model.delay
    stops = {t_end}
    if split_at_knots:
        stops |= {k for k in drive.knots if 0.0 < k < t_end}
        if delay > 0.0:
            stops |= {k + delay for k in drive.knots if 0.0 < k + delay < t_end}
    stops = sorted(stops)
    counter = [0]

    def rhs(t, yy):
        counter[0] += 1
        return model.evaluate(t, yy, model.htc_input(t, yy, drive), drive)["derivative"]

    t = 0.0
    tiny = 1e-12 * max(1.0, t_end)
    first_step = None
    while t < t_end - tiny:
        k = bisect.bisect_right(stops, t + tiny)
        t_stop = stops[k] if k < len(stops) else t_end
        if first_step is not None:
            first_step = min(first_step, t_stop - t)
        sol = solve_ivp(
            rhs,
            (t, t_stop),
            y,
            method=method,
            rtol=rtol,
            atol=atol,
            dense_output=True,
            first_step=first_step,
            max_step=max_step,
        )
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        t1 = float(sol.t[-1])
        run.segments.append(Segment(t, t1, sol.sol))
        if len(sol.t) > 2:
            first_step = float(sol.t[-1] - sol.t[-2])
        t, y = t1, sol.y[:, -1].copy()
    run.n_rhs = counter[0]
    return run


# ---------------------------------------------------------------------------------------
# Energy bookkeeping (docs/cooling.md section 3.4)
# ---------------------------------------------------------------------------------------


def energy_book(run, t=None):
    """Terms of the energy balance (C37) at time t (default: the end). [J]

    heat in (clutch + mesh) = stored (separators, discs, pack oil, sump)
                              + out (cooler, case, constant-temperature reservoir)."""
    m = run.model
    c = m.c
    t = run.t_end if t is None else t
    y, y0 = run.state(t), run.y0
    stored_sep = m.c_sep * (y[I_TS] - y0[I_TS])
    stored_disc = m.c_disc * (y[I_TD] - y0[I_TD]) if c.three_node else 0.0
    stored_po = m.m_po * float(c.oil.enthalpy(y[I_TPO]) - c.oil.enthalpy(y0[I_TPO]))
    stored_sump = (
        c.sump_oil_mass * float(c.oil.enthalpy(y[I_TSUMP]) - c.oil.enthalpy(y0[I_TSUMP]))
        if c.has_sump
        else 0.0
    )
    book = {
        "clutch_heat": y[I_WCL] - y0[I_WCL],
        "mesh_heat": y[I_WMESH] - y0[I_WMESH],
        "stored_separators": stored_sep,
        "stored_discs": stored_disc,
        "stored_pack_oil": stored_po,
        "stored_sump": stored_sump,
        "cooler": y[I_ECOOL] - y0[I_ECOOL],
        "case": y[I_ECASE] - y0[I_ECASE],
        "reservoir": y[I_ERES] - y0[I_ERES],
    }
    heat_in = book["clutch_heat"] + book["mesh_heat"]
    stored = stored_sep + stored_disc + stored_po + stored_sump
    out = book["cooler"] + book["case"] + book["reservoir"]
    book["residual"] = heat_in - stored - out
    book["relative_residual"] = book["residual"] / max(abs(heat_in), 1e-300)
    return book


# ---------------------------------------------------------------------------------------
# Closed forms (docs/cooling.md section 9)
# ---------------------------------------------------------------------------------------


def thesis_step(t, power, htc, cfg):
    """T_SD(t) for a constant clutch power and a constant HTC from T_amb (thesis Eqs.
    4.9-4.14 with n_c faces, docs/cooling.md (C53)). [degC]"""
    ua = cfg.faces * htc * cfg.area
    gain = power / cfg.separator_discs / ua
    return cfg.ambient_temperature + gain * (
        1.0 - np.exp(-np.asarray(t) * ua / cfg.separator_mass_heat)
    )


def cooler_effectiveness(cfg, mdot, sump_temp):
    c_oil = mdot * float(cfg.oil.cp(sump_temp))
    c_cool = cfg.coolant_flow * cfg.coolant_cp
    c_min, c_max = min(c_oil, c_cool), max(c_oil, c_cool)
    ntu, cr = cfg.cooler_ua / c_min, c_min / c_max
    if cfg.cooler_arrangement == "counterflow":
        return counterflow_effectiveness(ntu, cr), c_min
    return crossflow_effectiveness(ntu, cr), c_min


def sump_steady_state(cfg, heat):
    """Steady sump, inlet and outlet temperatures for a constant heat input into the pack
    oil (C54): all of it leaves through the cooler and the case.

    With constant oil properties this is the closed form
        T_sump = (Q + eps C_min T_c + UA_case T_air) / (eps C_min + UA_case);
    with temperature-dependent c_p and rho it is the root of the same balance (brentq).
    Returns dict(sump, inlet, outlet, cooler, case). [degC, W]"""

    def parts(ts):
        mdot = float(cfg.oil.rho(ts)) * cfg.lube_flow
        if cfg.has_cooler:
            eff, c_min = cooler_effectiveness(cfg, mdot, ts)
            g_cool, q_c = eff * c_min, eff * c_min * (ts - cfg.coolant_inlet)
        else:
            g_cool, q_c = 0.0, 0.0
        return mdot, g_cool, q_c, cfg.case_ua * (ts - cfg.air)

    const = cfg.oil.heat_capacity_slope == 0.0 and cfg.oil.expansion == 0.0
    if const:
        mdot, g_cool, _, _ = parts(cfg.ambient_temperature)
        ts = (heat + g_cool * cfg.coolant_inlet + cfg.case_ua * cfg.air) / (g_cool + cfg.case_ua)
    else:
        lo = min(cfg.coolant_inlet, cfg.air)
        ts = brentq(lambda x: heat - parts(x)[2] - parts(x)[3], lo, lo + 1e4, xtol=1e-13)
    mdot, _, q_c, q_case = parts(ts)
    t_in = ts + cfg.oil.temperature_rise(ts, -q_c / mdot) if cfg.has_cooler else ts
    t_out = t_in + cfg.oil.temperature_rise(t_in, heat / mdot)
    return {"sump": ts, "inlet": t_in, "outlet": t_out, "cooler": q_c, "case": q_case}


def stream_cap(cfg, separator_temp, inlet_temp, htc):
    """Heat one face can give the channel (C27) and its cap mdot_ch c_p (T_s - T_in). [W]"""
    mdot = float(cfg.oil.rho(cfg.ambient_temperature)) * cfg.lube_flow
    c_ch = mdot * float(cfg.oil.cp(0.5 * (inlet_temp + separator_temp))) / cfg.friction_surfaces
    ntu = htc * cfg.area / c_ch
    return c_ch * effectiveness(ntu) * (separator_temp - inlet_temp), c_ch * (
        separator_temp - inlet_temp
    )


# ---------------------------------------------------------------------------------------
# Repeated starts (docs/cooling.md section 5)
# ---------------------------------------------------------------------------------------

DYNAMIC = [I_TS, I_H, I_TD, I_TPO, I_TSUMP]


def lining_index(run, t0, t1, limit=None, n=4001):
    """Time above the separator limit and degree-seconds above it over [t0, t1] (C52),
    from the dense solution: crossings by brentq on a grid, the excess by quad between
    them. Returns (seconds, kelvin seconds)."""
    from scipy.integrate import quad

    limit = run.model.c.separator_limit if limit is None else limit
    g = lambda t: run.state(t)[I_TS] - limit  # noqa: E731
    ts = np.linspace(t0, t1, n)
    gs = np.array([g(t) for t in ts])
    edges = [t0]
    for k in np.nonzero(np.sign(gs[:-1]) * np.sign(gs[1:]) < 0)[0]:
        edges.append(brentq(g, ts[k], ts[k + 1], xtol=1e-12))
    edges.append(t1)
    seconds, kelvin_seconds = 0.0, 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b > a and g(0.5 * (a + b)) > 0.0:
            seconds += b - a
            kelvin_seconds += quad(g, a, b, epsabs=1e-9, epsrel=1e-10, limit=200)[0]
    return seconds, kelvin_seconds


def start_report(run, t0, t1):
    """Per-start figures over [t0, t1] of a run (C47)."""
    y0, y1 = run.state(t0), run.state(t1)
    peak_sep, t_peak = run.peak(I_TS, t0, t1)
    peak_sump, _ = run.peak(I_TSUMP, t0, t1) if run.model.c.has_sump else (math.nan, 0.0)
    peak_out, _ = run.peak_output("outlet", t0, t1) if run.model.c.lube_flow else (math.nan, 0.0)
    above = lining_index(run, t0, t1)
    return {
        "peak_separator_temperature": peak_sep,
        "time_of_peak": t_peak - t0,
        "peak_outlet_temperature": peak_out,
        "peak_sump_temperature": peak_sump,
        "clutch_heat": y1[I_WCL] - y0[I_WCL],
        "cooler_heat": y1[I_ECOOL] - y0[I_ECOOL],
        "case_heat": y1[I_ECASE] - y0[I_ECASE],
        "oxidation_index": y1[I_OX] - y0[I_OX],
        "time_above_limit": above[0],
        "degree_seconds_above_limit": above[1],
    }


def duty(cfg, start, interval, n_starts, y0=None, idle=(0.0, 0.0, 0.0), **kw):
    """N equally spaced starts with every temperature carried over (C47); returns
    (run, [per-start report])."""
    drive = PeriodicDrive(start, interval, n_starts, idle)
    run = simulate(cfg, drive, y0=y0, **kw)
    reports = [start_report(run, k * interval, (k + 1) * interval) for k in range(n_starts)]
    return run, reports


def period_map(model, start, interval, x, idle=(0.0, 0.0, 0.0), **kw):
    """Phi(x): the dynamic states after one period started from x (C48)."""
    y0 = np.zeros(N_STATES)
    y0[DYNAMIC] = x
    run = simulate(model, PeriodicDrive(start, interval, 1, idle), y0=y0, **kw)
    return run.y_end[DYNAMIC], run


def periodic_steady_state(cfg, start, interval, x0=None, tol=1e-6, max_iter=12, **kw):
    """Fixed point x* = Phi(x*) of the period map (C49).

    A chord (simplified Newton) iteration: the Jacobian of Phi by forward differences of
    0.01 K (1 W/(m^2 K) for h) once, at the first iterate, and again only if an iteration
    fails to shrink the residual tenfold. Phi is close to affine (its nonlinearity is the
    oil properties'), so two or three iterations reach ``tol`` [K]. The first iterate is
    one period from rest unless ``x0`` is given. Returns (x*, run of one period from x*,
    number of period integrations)."""
    model = cfg if isinstance(cfg, Model) else Model(cfg)
    count = [0]

    def phi(x):
        count[0] += 1
        return period_map(model, start, interval, x, **kw)

    if x0 is None:
        x0 = phi(initial_state(model.c)[DYNAMIC])[0]
    x = np.array(x0, dtype=float)
    active = [i for i, k in enumerate(DYNAMIC) if _is_active(model, k)]
    jac_inv, fresh = None, False
    last = math.inf
    for _ in range(max_iter):
        fx, _ = phi(x)
        r = (fx - x)[active]
        size = float(np.max(np.abs(r)))
        if size < tol or (fresh and size > 0.3 * last):
            break  # converged, or at the noise floor of the integration tolerance
        fresh = False
        if jac_inv is None or size > 0.1 * last:
            fresh = True
            jac = np.zeros((len(active), len(active)))
            for j, i in enumerate(active):
                dx = 1.0 if DYNAMIC[i] == I_H else 0.01
                xp = x.copy()
                xp[i] += dx
                jac[:, j] = (phi(xp)[0][active] - fx[active]) / dx
            jac_inv = np.linalg.inv(np.eye(len(active)) - jac)
        x[active] += jac_inv @ r
        last = size
    _, run = phi(x)
    return x, run, count[0]


def _is_active(model, k):
    c = model.c
    if k == I_H:
        return model.has_lag
    if k == I_TD:
        return c.three_node
    if k == I_TPO:
        return model.m_po > 0.0
    if k == I_TSUMP:
        return c.has_sump
    return True


def allowed_starts_per_hour(cfg, start, separator_limit, sump_limit, n_tol=0.01, **kw):
    """Largest N (starts per hour, real) whose periodic steady state of equally spaced
    starts keeps the separator peak <= separator_limit and the sump peak <= sump_limit
    (C50), by bisection on N in (0, 3600 / start.duration].

    Returns dict(n_allowed, n_integer, binding, low, high, margins at the answer)."""
    model = cfg if isinstance(cfg, Model) else Model(cfg)
    cache = {}

    guess = {}

    def margin(n):
        if n not in cache:
            near = min(guess, key=lambda m: abs(m - n)) if guess else None
            x, run, _ = periodic_steady_state(model, start, 3600.0 / n, x0=guess.get(near), **kw)
            guess[n] = x
            rep = start_report(run, 0.0, run.t_end)
            m_sep = rep["peak_separator_temperature"] - separator_limit
            m_sump = rep["peak_sump_temperature"] - sump_limit if model.c.has_sump else -math.inf
            cache[n] = (max(m_sep, m_sump), m_sep, m_sump, rep)
        return cache[n]

    n_hi = 3600.0 / start.duration
    n_lo = 0.05  # one start every 20 h: a start from the idle equilibrium
    if margin(n_lo)[0] > 0.0:
        return {
            "n_allowed": 0.0,
            "n_integer": 0,
            "binding": "single start",
            "report": margin(n_lo)[3],
        }
    if margin(n_hi)[0] <= 0.0:
        return {
            "n_allowed": n_hi,
            "n_integer": int(math.floor(n_hi)),
            "binding": "start duration",
            "report": margin(n_hi)[3],
        }
    lo, hi = n_lo, n_hi
    while hi - lo > n_tol:
        mid = 0.5 * (lo + hi)
        if margin(mid)[0] <= 0.0:
            lo = mid
        else:
            hi = mid
    _, m_sep, m_sump, rep = margin(hi)
    return {
        "n_allowed": lo,
        "n_integer": int(math.floor(lo)),
        "binding": "separator" if m_sep >= m_sump else "sump",
        "report": margin(lo)[3],
        "bracket": (lo, hi),
    }


# ---------------------------------------------------------------------------------------
# Calibration against an HTC map (docs/cooling.md section 2.9)
# ---------------------------------------------------------------------------------------


def map_equivalent_htc(
    cfg, force, slip_speed, groove_coefficient, slip_coefficient, pressure_reference
):
    """The table-equivalent HTC of the groove-flow model (C29b): heat per face over
    A_clutch (T_SD - T_in), both at T_amb (properties at T_amb, viscosity ratio 1)."""
    c = cfg
    temp = c.ambient_temperature
    mdot = float(c.oil.rho(temp)) * c.lube_flow
    g = groove_flow(
        mdot / c.friction_surfaces,
        c.groove_count,
        c.groove_width,
        c.groove_depth,
        c.length,
        c.oil,
        temp,
        temp,
    )
    h = combine_htc(
        groove_coefficient * g.htc * c.groove_area / c.area,
        slip_htc(slip_speed, c.oil, temp, slip_coefficient),
        c.htc_blend_exponent,
    )
    if pressure_reference is not None:
        h /= 1.0 + (force / c.area) / pressure_reference
    c_ch = mdot * float(c.oil.cp(temp)) / c.friction_surfaces
    return c_ch * effectiveness(h * c.area / c_ch) / c.area


def fit_htc_map(cfg, table: HtcTable, fit_pressure=True):
    """Least-squares fit of (C_g, C_r[, p_ref]) to a map on its grid (C29c); returns
    dict(coefficients, rms, max_abs, rms_relative)."""
    forces, speeds = table.force, table.speed
    target = np.array([[table(f, w) for w in speeds] for f in forces])

    def model(x):
        cg, cr = math.exp(x[0]), math.exp(x[1])
        pref = math.exp(x[2]) if fit_pressure else None
        return np.array(
            [[map_equivalent_htc(cfg, f, w, cg, cr, pref) for w in speeds] for f in forces]
        )

    x0 = [0.0, math.log(0.62)] + ([math.log(3e6)] if fit_pressure else [])
    res = least_squares(lambda x: (model(x) - target).ravel(), x0, xtol=1e-12, ftol=1e-12)
    resid = model(res.x) - target
    coeffs = {"groove_coefficient": math.exp(res.x[0]), "slip_coefficient": math.exp(res.x[1])}
    if fit_pressure:
        coeffs["htc_pressure_reference"] = math.exp(res.x[2])
    return {
        "coefficients": coeffs,
        "rms": float(np.sqrt(np.mean(resid**2))),
        "max_abs": float(np.max(np.abs(resid))),
        "rms_relative": float(np.sqrt(np.mean((resid / target) ** 2))),
    }


def with_options(cfg, **changes):
    """A copy of ``cfg`` with fields changed (``oil`` fields by ``oil_<name>``)."""
    oil_changes = {k[4:]: v for k, v in changes.items() if k.startswith("oil_")}
    rest = {k: v for k, v in changes.items() if not k.startswith("oil_")}
    if oil_changes:
        rest["oil"] = replace(cfg.oil, **oil_changes)
    return replace(cfg, **rest).check()


# ---------------------------------------------------------------------------------------
# Proposed parameter values (docs/cooling.md section 10), in the dotted names of the spec
# ---------------------------------------------------------------------------------------

CST_EXAMPLE_COOLING = {
    "thermal.htc": "groove-flow",
    "thermal.cooled_faces": 2,
    "thermal.htc_delay": "from-flow",
    "thermal.pack_model": "three-node",
    "thermal.disc_core_thickness": "3 mm",
    "thermal.lining_thickness": "0.8 mm",
    "clutch.groove_count": 180,
    "clutch.groove_width": "3 mm",
    "clutch.groove_depth": "0.5 mm",
    "oil.lube_flow": "300 L/min",
    "oil.feed_volume": "5 L",
    "oil.viscosity_100": "8.7 cSt",
    "oil.expansion_coefficient": 6.5e-4,
    "sump.oil_mass": "520 kg",
    "sump.case_ua": "120 W/K",
    "cooler.coolant": "air",
    "cooler.arrangement": "crossflow",
    "cooler.ua": "2250 W/K",
    "cooler.coolant_flow": "2.5 kg/s",
}

IVANOVIC2009_GROOVES = {
    "thermal.htc": "groove-flow",
    "clutch.groove_count": 16,
    "clutch.groove_width": "1.5 mm",
    "clutch.groove_depth": "0.3 mm",
    "oil.lube_flow": "4 L/min",
    "clutch.oil_viscosity": "68 cSt",
    "clutch.oil_density": "870 kg/m^3",
}


def cst_example_report(extra=None, allowed=True):
    """The figures of docs/cooling.md section 11 for cst-example's cst-start (a few
    minutes): the single start at rtol 1e-10 and the allowed starts per hour for the
    150 degC separator and 80 degC sump limits at rtol 1e-8."""
    import cstsim

    df = cstsim.simulate("cst-start").timeseries
    cfg = cooling_for_set("cst-example", {**CST_EXAMPLE_COOLING, **(extra or {})})
    run = simulate(cfg, Drive.from_timeseries(df, trim=False), rtol=1e-10)
    report = {"single_start": start_report(run, 0.0, run.t_end), "energy": energy_book(run)}
    if allowed:
        kw = dict(rtol=1e-8, method="LSODA", split_at_knots=False)
        report["allowed"] = allowed_starts_per_hour(
            cfg, Drive.from_timeseries(df), 150.0, 80.0, **kw
        )
    return report


if __name__ == "__main__":
    import json

    print(json.dumps(cst_example_report(), indent=1, default=float))
