"""Switching (spin) controller, eq. 11 and Tables 1, 4, 5, derived from the geometry.

Derivation (docs/model.md, "Switching law"): around the rotor, the PM outer-end polarities
alternate, a square wave of p = m_r/2 periods per revolution (electrical angle = p times
mechanical angle). EM pair j at azimuth delta_sj attracts the PMs it faces when its
polarity equals theirs, so the pattern

    u_j(theta) = |u_m| sgn cos(p delta_sj - theta)

has a stable detent at spin angle gamma = theta/p (both layers agree: the lower ends see
the mirrored polarities). As theta grows, one independent EM pair flips every pi/n_max of
electrical angle, i.e. every psi_min of mechanical angle: these constant patterns are the
rows of Table 1. Row 1 is the pattern that starts where EM pair 1 turns N. Level n advances
n rows per switching interval (Table 4).

With (-1)^j sgn sin(x + pi/2 + j pi) = sgn cos(x), this is eq. 11's square wave with
omega_s = n pi/(n_max dt_s) and phases theta_j = theta_1 + pi/2 - p delta_sj - j pi, i.e. a
constant step of +pi/5 per EM pair for the paper's layout (pi/5 = 36 deg electrical,
independent of n). The phases printed in Table 5, theta_j = -pi(n-1)/n_max - j n psi_min -
theta_o, do not generate Table 4 (see :func:`printed_table5_phases` and the tests).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from swm_gym.physics.params import Geometry

__all__ = [
    "SwitchingSymmetry",
    "commanded_angle",
    "eq11_currents",
    "eq11_phases",
    "printed_table5_phases",
    "row_detent_angles",
    "row_index",
    "row_theta",
    "spin_currents",
    "switching_rows",
    "symmetry",
    "table1",
    "table4",
    "table5",
]


@dataclass(frozen=True)
class SwitchingSymmetry:
    """Symmetry numbers of a layout (Switching controller section).

    psi_sym = LCM(delta_r, delta_s) = 2 pi/gcd(m_r, m_s); psi_min = GCD(delta_r, delta_s)
    = 2 pi/lcm(m_r, m_s); n_sym = int(2 pi/psi_sym); n_max = int(delta_r/psi_min); the
    rows of Table 1 repeat after n_rows = 2 m_s/n_sym; p = m_r/2 electrical periods.
    """

    psi_sym: float
    psi_min: float
    n_sym: int
    n_max: int
    n_rows: int
    p: int
    independent: int  # m_s / n_sym independent EM pairs (Table 1 columns)
    group_sign: int  # u_{j + m_s/n_sym} = group_sign * u_j

    @property
    def electrical_step(self) -> float:
        """Electrical angle of one row, p psi_min = pi/n_max [rad]."""
        return math.pi / self.n_max


@functools.lru_cache(maxsize=32)
def symmetry(geometry: Geometry) -> SwitchingSymmetry:
    """Symmetry numbers of ``geometry``."""
    m_r, m_s = geometry.m_r, geometry.m_s
    g = math.gcd(m_r, m_s)
    lcm = m_r * m_s // g
    return SwitchingSymmetry(
        psi_sym=2 * math.pi / g,
        psi_min=2 * math.pi / lcm,
        n_sym=g,
        n_max=lcm // m_r,
        n_rows=2 * m_s // g,
        p=m_r // 2,
        independent=m_s // g,
        group_sign=1 if (m_r // g) % 2 == 0 else -1,
    )


def _row1_theta(sym: SwitchingSymmetry) -> float:
    # EM pair 1 (delta = 0) turns N where cos(-theta) crosses 0 upward: theta = -pi/2.
    # Row 1 spans [-pi/2, -pi/2 + pi/n_max); its detent is the middle.
    return -math.pi / 2 + sym.electrical_step / 2


def row_theta(sym: SwitchingSymmetry, row: int) -> float:
    """Electrical angle theta [rad] of the centre of 0-based row ``row``: the switching field's
    angle, u_j = |u_m| sgn cos(p delta_sj - theta) (detent at gamma = theta/p)."""
    return _row1_theta(sym) + row * sym.electrical_step


@functools.lru_cache(maxsize=32)
def _rows(geometry: Geometry) -> np.ndarray:
    sym = symmetry(geometry)
    theta = _row1_theta(sym) + sym.electrical_step * np.arange(sym.n_rows)
    d = np.arange(geometry.m_s) * geometry.delta_s
    rows = np.sign(np.cos(sym.p * d[None, :] - theta[:, None]))
    if np.any(rows == 0):  # cannot happen at row centres; guards a degenerate layout
        raise ValueError(f"geometry: a row centre falls on a polarity change ({geometry})")
    rows.setflags(write=False)
    return rows


def switching_rows(geometry: Geometry) -> np.ndarray:
    """All Table 1 rows for all m_s EM pairs, (n_rows, m_s), entries +1 (N) / -1 (S)."""
    return _rows(geometry)


def row_detent_angles(geometry: Geometry) -> np.ndarray:
    """Spin angle gamma [rad] of the zero-tilt detent of each row, (n_rows,)."""
    sym = symmetry(geometry)
    theta = _row1_theta(sym) + sym.electrical_step * np.arange(sym.n_rows)
    return theta / sym.p


def table1(geometry: Geometry) -> list[str]:
    """Table 1: one string per row over the independent EM pairs, e.g. 'NSNSN'."""
    sym = symmetry(geometry)
    rows = switching_rows(geometry)[:, : sym.independent]
    return ["".join("N" if v > 0 else "S" for v in row) for row in rows]


def row_index(step: np.ndarray, level: np.ndarray | int, n_rows: int) -> np.ndarray:
    """0-based row after ``step`` switching steps at level n (Table 4: S_N = n k - (n-1))."""
    return (np.asarray(level) * np.asarray(step)) % n_rows


def table4(geometry: Geometry) -> list[dict]:
    """Table 4 for n = 1..n_max: step psi [deg], 1-based row sequence S_N, period in
    switching intervals and in mechanical degrees."""
    sym = symmetry(geometry)
    out = []
    for n in range(1, sym.n_max + 1):
        period = sym.n_rows // math.gcd(n, sym.n_rows)
        seq = [int(r) + 1 for r in row_index(np.arange(period), n, sym.n_rows)]
        out.append(
            {
                "n": n,
                "psi_deg": round(math.degrees(n * sym.psi_min), 10),
                "sequence": seq,
                "period_steps": period,
                "period_deg": round(math.degrees(period * n * sym.psi_min), 10),
            }
        )
    return out


def eq11_phases(geometry: Geometry) -> np.ndarray:
    """Phases theta_j [rad] of eq. 11 that generate Tables 1 and 4, (m_s,), in (-pi, pi].

    theta_j = theta_1 + pi/2 - p delta_sj - j pi with j = 1..m_s (module docstring); they do
    not depend on the level n. The square wave is sampled at row centres (t = k dt_s).
    """
    sym = symmetry(geometry)
    j = np.arange(1, geometry.m_s + 1)
    th = _row1_theta(sym) + math.pi / 2 - sym.p * (j - 1) * geometry.delta_s - j * math.pi
    return -((-th + math.pi) % (2 * math.pi) - math.pi)


def printed_table5_phases(
    geometry: Geometry, n: int, theta_o: float = math.radians(5.0)
) -> np.ndarray:
    """The phases as printed with eq. 11 / Table 5: -pi(n-1)/n_max - j n psi_min - theta_o."""
    sym = symmetry(geometry)
    j = np.arange(1, geometry.m_s + 1)
    return -math.pi * (n - 1) / sym.n_max - j * n * sym.psi_min - theta_o


def eq11_currents(
    t: np.ndarray, omega_s: float, phases: np.ndarray, u_m: float = 1.0
) -> np.ndarray:
    """Eq. 11, u_gamma_j = (-1)^j |u_m| sgn[sin(omega_s t + theta_j)] at times t (T,),
    -> (T, m_s); sgn(0) = +1 as in the paper. ``phases`` (m_s,) from :func:`eq11_phases`
    or :func:`printed_table5_phases`; omega_s = n pi/(n_max dt_s) from :func:`table5`."""
    t = np.asarray(t, dtype=float)
    j = np.arange(1, len(phases) + 1)
    x = omega_s * t[:, None] + phases[None, :]
    s = np.sin(x)
    # sgn with sgn(0) = 1; round x to kill 1e-16 noise at exact zero crossings
    sg = np.where(np.abs(s) < 1e-9, 1.0, np.sign(s))
    return (-1.0) ** j * u_m * sg


def table5(geometry: Geometry, switch_interval: float = 1e-3) -> list[dict]:
    """Table 5 for n = 1..n_max at switching interval ``switch_interval`` [s]: omega_s [rad/s],
    period T [s], steady spin [rpm], our phases and the printed phases (theta_o = 5 deg)."""
    sym = symmetry(geometry)
    ours = eq11_phases(geometry)
    out = []
    for row in table4(geometry):
        n = row["n"]
        out.append(
            {
                "n": n,
                "omega_s_rad_s": n * math.pi / (sym.n_max * switch_interval),
                "period_s": row["period_steps"] * switch_interval,
                "spin_rpm": n * sym.psi_min / switch_interval * 60 / (2 * math.pi),
                "theta_j_ours": ours[: sym.independent].tolist(),
                "theta_j_printed": printed_table5_phases(geometry, n)[: sym.independent].tolist(),
            }
        )
    return out


def commanded_angle(t: np.ndarray, spin_rate: np.ndarray, ramp_time: float) -> np.ndarray:
    """Commanded mechanical spin angle Theta(t) [rad] of the start-up ramp.

    The step rate rises linearly from 0 to its final value over ``ramp_time`` (constant
    commanded acceleration), then stays: Theta = w t^2/(2 T_r) for t < T_r, else
    w (t - T_r/2). Steps fall where Theta crosses multiples of n psi_min, so the step
    interval shrinks from long to dt_s and, after the ramp, steps land on t = T_r/2 + k dt_s.
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(spin_rate, dtype=float)
    if ramp_time <= 0:
        return w * t
    return np.where(t < ramp_time, w * t * t / (2 * ramp_time), w * (t - ramp_time / 2))


def spin_currents(
    t: np.ndarray,
    level: np.ndarray,
    switch_interval: np.ndarray,
    ramp_time: float,
    geometry: Geometry,
    u_m: float = 1.0,
    fine_start: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Switching currents u_gamma (B, m_s) and the 0-based row (B,) at times t (B,).

    Level n (B,), switching interval dt_s (B,) [s]; the commanded spin angle follows the
    start-up ramp of :func:`commanded_angle` to the steady spin n psi_min/dt_s. With
    ``fine_start`` the ramp is stepped one row (psi_min) at a time, as a drive starting a
    stepper with small steps, and the level switches to n at the first steady step time
    after the ramp, t* = T_r/2 + ceil(T_r/(2 dt_s)) dt_s, where both quantizations give the
    same row (so the commanded angle and speed are continuous). Level 0 holds row 1.
    """
    sym = symmetry(geometry)
    t = np.asarray(t, dtype=float)
    level = np.asarray(level).astype(np.int64)
    dts = np.asarray(switch_interval, dtype=float)
    theta = commanded_angle(t, level * sym.psi_min / dts, ramp_time)
    step_level = np.maximum(level, 1)
    if fine_start and ramp_time > 0:
        t_shift = ramp_time / 2 + np.ceil(ramp_time / (2 * dts) - 1e-9) * dts
        step_level = np.where(t < t_shift - 1e-12, 1, step_level)
    k = np.floor(theta / (step_level * sym.psi_min) + 1e-9).astype(np.int64)
    row = row_index(k * step_level, 1, sym.n_rows)
    return u_m * switching_rows(geometry)[row], row
