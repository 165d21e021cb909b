import math

import numpy as np
import pytest

from swm_gym.physics import switching as S
from swm_gym.physics.params import Geometry

PAPER = Geometry()
OTHER = Geometry(m_r=6, m_s=8, phi_r=math.radians(15), phi_s=math.radians(22))


def test_symmetry_numbers_paper():
    s = S.symmetry(PAPER)
    assert math.degrees(s.psi_sym) == pytest.approx(180.0)
    assert math.degrees(s.psi_min) == pytest.approx(9.0)
    assert (s.n_sym, s.n_max, s.n_rows, s.p) == (2, 5, 10, 4)


def test_table1_paper():
    # the paper's Table 1 structure for m_s/n_sym = 5 columns: one EM flips per row, from the
    # last column to the first, and rows 6..10 are the negatives of rows 1..5
    assert S.table1(PAPER) == [
        "NSNSN",
        "NSNSS",
        "NSNNS",
        "NSSNS",
        "NNSNS",
        "SNSNS",
        "SNSNN",
        "SNSSN",
        "SNNSN",
        "SSNSN",
    ]


def test_pairs_6_to_10_carry_the_currents_of_1_to_5():
    rows = S.switching_rows(PAPER)
    assert np.array_equal(rows[:, 5:], rows[:, :5])


def test_table4_paper():
    t4 = {r["n"]: r for r in S.table4(PAPER)}
    assert t4[1]["sequence"] == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
    assert t4[2]["sequence"] == [1, 3, 5, 7, 9]
    assert t4[3]["sequence"] == [1, 4, 7, 10, 3, 6, 9, 2, 5, 8]
    assert t4[4]["sequence"] == [1, 5, 9, 3, 7]
    assert t4[5]["sequence"] == [1, 6]
    assert [t4[n]["period_deg"] for n in range(1, 6)] == [90, 90, 270, 180, 90]
    assert [t4[n]["period_steps"] for n in range(1, 6)] == [10, 5, 10, 5, 2]
    assert [t4[n]["psi_deg"] for n in range(1, 6)] == [9, 18, 27, 36, 45]


def test_table5_paper():
    t5 = S.table5(PAPER, 1e-3)
    assert [round(r["omega_s_rad_s"]) for r in t5] == [628, 1257, 1885, 2513, 3142]
    assert [round(r["period_s"] * 1e3) for r in t5] == [10, 5, 10, 5, 2]
    assert [r["spin_rpm"] for r in t5] == pytest.approx([1500, 3000, 4500, 6000, 7500])
    # the printed constants of Table 5: theta_j = -a j - b with (a, b) per level
    printed = {
        1: (0.1571, 0.0873),
        2: (0.3142, 0.7156),
        3: (0.4713, 1.3439),
        4: (0.6284, 1.9723),
        5: (0.7855, 2.6006),
    }
    for r in t5:
        a, b = printed[r["n"]]
        j = np.arange(1, 6)
        assert np.allclose(r["theta_j_printed"], -a * j - b, atol=2e-3)


def _sampled_rows(currents, geometry):
    rows = S.switching_rows(geometry)
    out = []
    for u in currents:
        match = np.flatnonzero(np.all(np.sign(u) == rows, axis=1))
        out.append(int(match[0]) + 1 if len(match) else None)
    return out


@pytest.mark.parametrize("geometry", [PAPER, OTHER])
def test_eq11_with_our_phases_generates_table4(geometry):
    s = S.symmetry(geometry)
    phases = S.eq11_phases(geometry)
    dts = 1e-3
    for row in S.table4(geometry):
        n = row["n"]
        omega_s = n * math.pi / (s.n_max * dts)
        k = np.arange(3 * row["period_steps"])
        u = S.eq11_currents(k * dts, omega_s, phases)
        seq = _sampled_rows(u, geometry)
        assert seq == (row["sequence"] * 3), f"level {n}"


def test_eq11_ours_has_constant_pi_over_5_phase_step():
    d = np.diff(S.eq11_phases(PAPER))
    d = (d + math.pi) % (2 * math.pi) - math.pi
    assert np.allclose(d, math.pi / 5)


def test_printed_table5_phases_do_not_generate_table4():
    """The discrepancy of DESIGN.md: with the printed theta_j, n = 1 flips three EM pairs at
    once, then two, then holds for four steps -- not one flip per row."""
    s = S.symmetry(PAPER)
    dts = 1e-3
    omega_s = math.pi / (s.n_max * dts)
    u = S.eq11_currents(np.arange(12) * dts, omega_s, S.printed_table5_phases(PAPER, 1))
    flips = np.sum(u[1:, :5] != u[:-1, :5], axis=1)
    # 3 flips, 2 flips, then the same pattern for four samples, then 3 flips again
    assert flips[:6].tolist() == [3, 2, 0, 0, 0, 3]
    for n in range(1, 6):
        omega_s = n * math.pi / (s.n_max * dts)
        row = S.table4(PAPER)[n - 1]
        u = S.eq11_currents(
            np.arange(row["period_steps"]) * dts, omega_s, S.printed_table5_phases(PAPER, n)
        )
        sampled = _sampled_rows(u, PAPER)
        # not the Table 4 order from any starting row
        rotations = [row["sequence"][i:] + row["sequence"][:i] for i in range(len(sampled))]
        assert sampled not in rotations, n


def test_other_layout_is_self_consistent():
    s = S.symmetry(OTHER)
    assert math.degrees(s.psi_min) == pytest.approx(15.0)
    assert math.degrees(s.psi_sym) == pytest.approx(180.0)
    assert (s.n_sym, s.n_max, s.n_rows) == (2, 4, 8)
    rows = S.switching_rows(OTHER)
    # one independent EM pair flips per row, cyclically
    flips = np.sum(np.roll(rows, -1, axis=0)[:, :4] != rows[:, :4], axis=1)
    assert np.all(flips == 1)
    # p = 3 is odd: the pair half a turn away carries the opposite current
    assert s.group_sign == -1 and np.array_equal(rows[:, 4:], -rows[:, :4])
    # rows n_rows/2 apart are exact negatives (180 deg electrical)
    assert np.array_equal(rows[4:], -rows[:4])
    for r in S.table4(OTHER):
        assert r["period_steps"] == s.n_rows // math.gcd(r["n"], s.n_rows)
        assert len(set(r["sequence"])) == r["period_steps"]


def test_detents_advance_psi_min_per_row():
    for g in (PAPER, OTHER):
        d = np.diff(S.row_detent_angles(g))
        assert np.allclose(d, S.symmetry(g).psi_min)


def test_spin_currents_steady_state_follow_table4():
    ramp = 1.0
    for n in range(1, 6):
        dts = 8e-3
        t_steady = ramp / 2 + np.ceil(ramp / (2 * dts)) * dts
        k = np.arange(12)
        t = t_steady + k * dts
        _, row = S.spin_currents(t, np.full(12, n), np.full(12, dts), ramp, PAPER)
        seq = ((row - row[0]) % 10).tolist()
        expected = [(n * kk) % 10 for kk in k]
        assert seq == expected, n
        # the row is held constant between steps
        _, row_mid = S.spin_currents(t + dts / 2, np.full(12, n), np.full(12, dts), ramp, PAPER)
        assert np.array_equal(row_mid, row)


def test_spin_ramp_is_monotone_and_continuous():
    t = np.arange(0, 2.0, 1e-3)
    th = S.commanded_angle(t, 19.635, 1.0)
    assert np.all(np.diff(th) >= 0)
    assert np.max(np.diff(th)) <= 19.635 * 1e-3 + 1e-12
    _, row = S.spin_currents(t, np.ones_like(t), np.full_like(t, 8e-3), 1.0, PAPER)
    steps = np.diff(row) % 10
    assert set(steps.tolist()) <= {0, 1}  # never skips a row
