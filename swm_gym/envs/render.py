"""Headless rendering of the SWM as a uint8 RGB frame, in pure numpy (no display, no GPU).

Left panel: the rotor seen from an oblique camera: rotor outline, shaft (rotor z axis), PM
pole-pair ends (small discs, red N / blue S outward), EM pole-pair ends (black-rimmed discs
coloured by their current: red positive, blue negative, white zero; size grows with |u|).
Right panel: the trace of the inclination (alpha, beta) over the last second and the target
(cross), +-10 deg field.
"""

from __future__ import annotations

import math

import numpy as np

W, H = 640, 320
_CAM = None


def _camera() -> np.ndarray:
    global _CAM
    if _CAM is None:
        el, az = math.radians(25), math.radians(-60)
        # rows: screen x, screen y (up), depth
        x = np.array([-math.sin(az), math.cos(az), 0.0])
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        y = np.cross(d, x)
        _CAM = np.stack([x, y, d])
    return _CAM


def _disk(img, cx, cy, r, color):
    r = max(r, 1.0)
    x0, x1 = int(max(cx - r, 0)), int(min(cx + r + 1, img.shape[1]))
    y0, y1 = int(max(cy - r, 0)), int(min(cy + r + 1, img.shape[0]))
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    m = (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r
    img[y0:y1, x0:x1][m] = color


def _line(img, p0, p1, color, width=1):
    n = int(max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]))) + 1
    xs = np.linspace(p0[0], p1[0], n)
    ys = np.linspace(p0[1], p1[1], n)
    for dx in range(-(width // 2), width // 2 + 1):
        for dy in range(-(width // 2), width // 2 + 1):
            xi = np.clip(np.round(xs + dx).astype(int), 0, img.shape[1] - 1)
            yi = np.clip(np.round(ys + dy).astype(int), 0, img.shape[0] - 1)
            img[yi, xi] = color


def _circle(img, cx, cy, r, color):
    t = np.linspace(0, 2 * math.pi, int(8 * r))
    xi = np.clip(np.round(cx + r * np.cos(t)).astype(int), 0, img.shape[1] - 1)
    yi = np.clip(np.round(cy + r * np.sin(t)).astype(int), 0, img.shape[0] - 1)
    img[yi, xi] = color


def _current_color(u: float) -> tuple[int, int, int]:
    a = min(abs(u), 1.0)
    if u > 0:
        return (200, int(200 * (1 - a)), int(200 * (1 - a)))
    return (int(200 * (1 - a)), int(200 * (1 - a)), 200)


def render_frame(R, stator_axes, rotor_axes, currents, trace, target) -> np.ndarray:
    """Frame (H, W, 3) uint8.

    Args:
        R: rotor-to-stator rotation (3, 3); stator_axes (m_s, 3); rotor_axes (m_r, 3) with
        polarity; currents (m_s,) [A]; trace (n, 2) recent (alpha, beta) [rad]; target (2,).
    """
    img = np.full((H, W, 3), 255, dtype=np.uint8)
    cam = _camera()
    cx, cy, rad = 160.0, 160.0, 110.0

    def proj(v, scale=1.0):
        p = cam @ v
        return cx + rad * scale * p[0], cy - rad * scale * p[1], p[2]

    _circle(img, cx, cy, rad, (90, 90, 90))
    items = []
    for j, s in enumerate(stator_axes):
        for sign in (1.0, -1.0):
            x, y, d = proj(sign * s, 1.18)
            items.append((d, "em", x, y, sign * currents[j]))
    for xk in rotor_axes:
        r = R @ xk
        for sign in (1.0, -1.0):
            x, y, d = proj(sign * r, 0.95)
            items.append((d, "pm", x, y, sign))
    shaft = R[:, 2]
    x0, y0, _ = proj(-shaft, 1.35)
    x1, y1, _ = proj(shaft, 1.35)
    for _, kind, x, y, v in sorted(items, key=lambda it: -it[0]):
        if kind == "em":
            rr = 5 + 4 * min(abs(v), 1.0)
            _disk(img, x, y, rr + 2, (0, 0, 0))
            _disk(img, x, y, rr, _current_color(v))
        else:
            _disk(img, x, y, 5, (220, 40, 40) if v > 0 else (40, 60, 220))
    _line(img, (x0, y0), (x1, y1), (20, 20, 20), width=3)
    # right panel: inclination trace
    ox, oy, half = 480.0, 160.0, 130.0
    lim = math.radians(10.0)
    _line(img, (ox - half, oy), (ox + half, oy), (200, 200, 200))
    _line(img, (ox, oy - half), (ox, oy + half), (200, 200, 200))
    _circle(img, ox, oy, half, (200, 200, 200))
    for a, b in trace[-1000::4]:
        _disk(img, ox + half * a / lim, oy - half * b / lim, 1.5, (30, 120, 30))
    tx, ty = ox + half * target[0] / lim, oy - half * target[1] / lim
    _line(img, (tx - 7, ty), (tx + 7, ty), (200, 0, 0), width=2)
    _line(img, (tx, ty - 7), (tx, ty + 7), (200, 0, 0), width=2)
    return img
