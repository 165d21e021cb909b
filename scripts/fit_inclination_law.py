"""Fit the paper's closed-form OL inclination law (eq. 14) with scipy least squares.

u_ab,j(alpha_bar, beta_bar) = f_j1(alpha_bar) f_j2(beta_bar) for the five independent EM pairs,
f_j1 = sum_{i=1,2} a_ji cos(i a) + b_ji sin(i a), f_j2 = c_j0 + sum_{i=1..3} d_ji cos(i b) +
e_ji sin(i b), fitted (eq. 14a) to the exact push-pull inverse
(swm_gym.controllers.push_pull_inclination: the paper's eq. 12 at gamma = 0) on a grid of ZYZ
targets alpha_bar in [-180, 180) deg, beta_bar in (0, BETA_MAX]. The product has a scale
ambiguity (f1 s, f2 / s); we fix it by max |f_j2| = 1 over the grid. Start: the rank-1 SVD of
each pair's data matrix, whose two factors are fitted by linear least squares; then all 11
coefficients jointly by scipy.optimize.least_squares.

    python scripts/fit_inclination_law.py [--preset default] [--out swm_gym/data/ol_fourier.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from swm_gym.control.context import ControllerContext
from swm_gym.control.open_loop import FourierLaw, push_pull_inclination
from swm_gym.physics.geometry import zyz_to_xyz
from swm_gym.physics.loader import load_yaml
from swm_gym.physics.params import default

BETA_MAX_DEG = 10.0


def basis1(a: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(a), np.cos(2 * a), np.sin(a), np.sin(2 * a)], axis=1)


def basis2(b: np.ndarray) -> np.ndarray:
    cols = [np.ones_like(b)]
    cols += [np.cos(i * b) for i in (1, 2, 3)]
    cols += [np.sin(i * b) for i in (1, 2, 3)]
    return np.stack(cols, axis=1)


def data(ctx: ControllerContext, n_alpha: int = 72, n_beta: int = 20):
    a_bar = np.radians(np.arange(n_alpha) * 360.0 / n_alpha - 180.0)
    b_bar = np.radians(np.linspace(BETA_MAX_DEG / n_beta, BETA_MAX_DEG, n_beta))
    A, Bb = np.meshgrid(a_bar, b_bar, indexing="ij")
    zyz = np.stack([A.ravel(), Bb.ravel(), -A.ravel()], axis=1)
    target = zyz_to_xyz(zyz)[:, :2]
    u = push_pull_inclination(ctx, target).reshape(n_alpha, n_beta, 5)
    return a_bar, b_bar, u


def fit_pair(a_bar, b_bar, U):
    """Coefficients (a (2,), b (2,), c0, d (3,), e (3,)) for one pair's data U (na, nb)."""
    P1, P2 = basis1(a_bar), basis2(b_bar)
    uu, s, vt = np.linalg.svd(U, full_matrices=False)
    g, h = uu[:, 0] * s[0], vt[0]
    x1 = np.linalg.lstsq(P1, g, rcond=None)[0]
    x2 = np.linalg.lstsq(P2, h, rcond=None)[0]

    def resid(x):
        return ((P1 @ x[:4])[:, None] * (P2 @ x[4:])[None, :] - U).ravel()

    sol = least_squares(resid, np.concatenate([x1, x2]), method="lm", xtol=1e-14, ftol=1e-14)
    x = sol.x
    scale = np.max(np.abs(P2 @ x[4:]))
    x[:4] *= scale
    x[4:] /= scale
    rms = float(np.sqrt(np.mean(resid(x) ** 2)))
    return x, rms


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default=None, help="params YAML (default: the default preset)")
    ap.add_argument("--out", default="swm_gym/data/ol_fourier.json")
    args = ap.parse_args(argv)
    p = load_yaml(args.preset) if args.preset else default()
    ctx = ControllerContext(p, 5.0, p.timing.control_period, 0.0, "full", "current")
    a_bar, b_bar, u = data(ctx)
    coef = np.zeros((5, 11))
    rms = []
    for j in range(5):
        coef[j], r = fit_pair(a_bar, b_bar, u[:, :, j])
        rms.append(r)
    law = FourierLaw(
        a=coef[:, [0, 1]],
        b=coef[:, [2, 3]],
        c0=coef[:, 4],
        d=coef[:, 5:8],
        e=coef[:, 8:11],
        beta_max_deg=BETA_MAX_DEG,
    )
    A, Bb = np.meshgrid(a_bar, b_bar, indexing="ij")
    pred = law(A.ravel(), Bb.ravel()).reshape(u.shape)
    out = law.to_dict()
    out["rms_fit_error"] = [float(v) for v in np.sqrt(np.mean((pred - u) ** 2, axis=(0, 1)))]
    out["preset"] = args.preset or "default"
    out["command"] = "python scripts/fit_inclination_law.py" + (
        f" --preset {args.preset}" if args.preset else ""
    )
    out["comment"] = (
        "eq. 14 fitted to the push-pull inverse of eq. 12 at gamma = 0 (row 1 detent); "
        "alpha_bar in [-180, 180) deg x beta_bar in (0, 10] deg; scale fixed by max |f_j2| = 1"
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"data rms |u_ab| per pair: {np.round(np.sqrt(np.mean(u**2, axis=(0, 1))), 4)}")
    print(f"fit rms error per pair:   {np.round(out['rms_fit_error'], 4)}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
