"""An independent reference of the elastic belt (docs/model.md section 12), written from
the equations there and not from the C: the loop of 2N Kelvin-Voigt elements between
lumped masses, with the drive pulley's surface speed given as a function of time. Used
by tests/test_belt.py and bench/bench_belt.py with scipy's BDF and a sparse Jacobian
pattern."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse import lil_matrix

G = 9.80665


@dataclass
class Belt:
    """The belt's constants from the parameter values (SI, by dotted name)."""

    n: int
    L: float
    m_ret: float  # kg per metre of each strand, idlers included
    m_car: float
    R_ret: float  # running resistance per metre, main + secondary
    R_car: float
    G_ret: float  # gravity along the strand per metre, braking forward
    G_car: float
    kv: float  # speed resistance per metre
    kb: float
    v_creep: float
    v_stribeck: float
    k: float  # EA / le
    c: float  # damping of one element
    F_w: float  # take-up force
    m_tail: float
    m_carriage: float | None  # None: fixed take-up

    @classmethod
    def from_values(cls, v: dict) -> Belt:
        n = int(v["belt.elements"])
        L = v["belt.length"]
        le = L / n
        sin_d = v["belt.lift"] / L
        cos_d = math.sqrt(1 - sin_d**2)
        mB, mG = v["belt.mass_per_metre"], v["belt.load_per_metre"] * v["belt.load_factor"]
        mRO, mRU = v["belt.carry_idler_mass"], v["belt.return_idler_mass"]
        Cf = v["belt.length_coefficient"] * v["belt.friction_factor"]
        ea = v["belt.ea"]
        if math.isnan(ea):
            ea = v["belt.cord_rating"] * v["belt.width"] / 7 / 0.002
        m_car, m_ret = mB + mG + mRO, mB + mRU
        # loss factor eta at the loop's first mode omega_1 = pi c_wave / L
        omega1 = math.pi * math.sqrt(ea / (0.5 * (m_car + m_ret))) / L
        tau = v["belt.loss_factor"] / omega1
        r = v["belt.pulley_radius"]
        gravity = v["belt.takeup"] == 0.0
        return cls(
            n=n,
            L=L,
            m_ret=m_ret,
            m_car=m_car,
            R_ret=Cf * G * (mRU + mB * cos_d),
            R_car=Cf * G * (mRO + (mB + mG) * cos_d),
            G_ret=-mB * G * sin_d,
            G_car=(mB + mG) * G * sin_d,
            kv=v["belt.speed_resistance"] / (2 * L),
            kb=v["belt.breakaway_factor"],
            v_creep=v["belt.creep_speed"],
            v_stribeck=v["belt.stribeck_speed"],
            k=ea / le,
            c=tau * ea / le,
            F_w=v["belt.takeup_force"],
            m_tail=0.5 * (m_car + m_ret) * le + v["belt.tail_pulley_inertia"] / r**2,
            m_carriage=(v["belt.takeup_mass"] + v["belt.takeup_force"] / G) if gravity else None,
        )

    @property
    def le(self) -> float:
        return self.L / self.n

    def resistance(self, R, G_, v):
        s = (1 + (self.kb - 1) * np.exp(-np.abs(v) / self.v_stribeck)) * np.tanh(v / self.v_creep)
        return R * s + self.kv * self.le * v + G_

    # state: [e_ret (n), e_car (n), v_ret (n-1, nodes 1..n-1), v_car (n-1), v_tail, (xdot)]
    def size(self) -> int:
        return 4 * self.n - 1 + (self.m_carriage is not None)

    def rest(self, v0: float = 0.0) -> np.ndarray:
        n, le = self.n, self.le
        g_tail = 0.5 * (self.G_car + self.G_ret) * le
        Tr = np.empty(n)
        Tc = np.empty(n)
        Tr[n - 1] = 0.5 * (self.F_w - g_tail)
        Tc[n - 1] = 0.5 * (self.F_w + g_tail)
        for k in range(n - 1, 0, -1):  # each free node in equilibrium at rest
            Tr[k - 1] = Tr[k] - self.G_ret * le
            Tc[k - 1] = Tc[k] + self.G_car * le
        y = np.concatenate([Tr / self.k, Tc / self.k, np.full(2 * (n - 1) + 1, v0)])
        if self.m_carriage is not None:
            y = np.append(y, 0.0)
        return y

    def split(self, y, v_head):
        n = self.n
        er, ec = y[:n], y[n : 2 * n]
        vt = y[4 * n - 2]
        xd = y[4 * n - 1] if self.m_carriage is not None else 0.0
        vr = np.concatenate([[v_head], y[2 * n : 3 * n - 1], [vt]])  # nodes 0..n of return
        vc = np.concatenate([[v_head], y[3 * n - 1 : 4 * n - 2], [vt]])  # carry, from the head
        return er, ec, vr, vc, vt, xd

    def tensions(self, y, v_head):
        n = self.n
        er, ec, vr, vc, _, xd = self.split(y, v_head)
        grow = np.zeros(n)
        grow[-1] = xd
        der = vr[1:] - vr[:-1] + grow  # return element k joins node k to node k+1
        dec = vc[:-1] - vc[1:] + grow  # carry element k: from node k+1 (behind) to node k
        return self.k * er + self.c * der, self.k * ec + self.c * dec, der, dec

    def rhs(self, y, v_head):
        n, le = self.n, self.le
        er, ec, vr, vc, vt, xd = self.split(y, v_head)
        Tr, Tc, der, dec = self.tensions(y, v_head)
        f = np.empty_like(y)
        f[:n] = der
        f[n : 2 * n] = dec
        f[2 * n : 3 * n - 1] = (
            Tr[1:] - Tr[:-1] - self.resistance(self.R_ret * le, self.G_ret * le, vr[1:n])
        ) / (self.m_ret * le)
        f[3 * n - 1 : 4 * n - 2] = (
            Tc[:-1] - Tc[1:] - self.resistance(self.R_car * le, self.G_car * le, vc[1:n])
        ) / (self.m_car * le)
        r_end = 0.5 * (self.R_car + self.R_ret) * le
        g_end = 0.5 * (self.G_car + self.G_ret) * le
        f[4 * n - 2] = (Tc[-1] - Tr[-1] - self.resistance(r_end, g_end, vt)) / self.m_tail
        if self.m_carriage is not None:
            f[4 * n - 1] = (self.F_w - Tr[-1] - Tc[-1]) / self.m_carriage
        return f

    def sparsity(self):
        """Which rates depend on which states (the pattern scipy's BDF colours)."""
        n, m = self.n, self.size()
        S = lil_matrix((m, m))
        y = self.rest(0.1) + 1e-3
        f0 = self.rhs(y, 0.1)
        for j in range(m):  # the pattern by perturbation, once: it is what the equations give
            yp = y.copy()
            yp[j] += 1e-6
            S[np.flatnonzero(self.rhs(yp, 0.1) != f0), j] = 1
        del n
        return S.tocsr()


def solve(belt: Belt, t, v_head, rtol=1e-6, method="BDF", sparse=True):
    """The belt with the drive pulley's speed v_head(t) (interpolated from samples at t)
    from rest; returns the solve_ivp result at the sample times."""

    def head(s):
        return float(np.interp(s, t, v_head))

    kw = {"jac_sparsity": belt.sparsity()} if sparse and method in ("BDF", "Radau") else {}
    y0 = belt.rest(v_head[0])
    scale = np.concatenate(
        [np.full(2 * belt.n, belt.F_w / belt.k), np.full(belt.size() - 2 * belt.n, 1.0)]
    )
    return solve_ivp(
        lambda s, y: belt.rhs(y, head(s)),
        (t[0], t[-1]),
        y0,
        method=method,
        t_eval=t,
        rtol=rtol,
        atol=rtol * scale,
        **kw,
    )
