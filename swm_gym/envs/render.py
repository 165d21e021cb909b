"""Headless rendering of the SWM as a uint8 RGB frame in numpy (no display, no GPU); the
labels are drawn with Pillow when it is installed (the plot and video extras bring it),
else the frame has no text.

- Header: time, spin rate, tilt error.
- Left: the rotor seen from an oblique camera: rotor outline, shaft (rotor z axis), PM
  pole-pair ends (small discs, red N / blue S outward), EM pole-pair ends (black-rimmed
  discs coloured by their current: red positive, blue negative, white zero; size grows
  with |u|).
- Right: alpha and beta over the last second against time, their targets (dashed) and the
  settling band around them (grey), in degrees.
- Bottom: the 20 coil currents as bars [A].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

W, H = 720, 400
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


def _rect(img, x0, y0, x1, y1, color):
    x0, x1 = int(max(min(x0, x1), 0)), int(min(max(x0, x1), img.shape[1] - 1))
    y0, y1 = int(max(min(y0, y1), 0)), int(min(max(y0, y1), img.shape[0] - 1))
    if x0 <= x1 and y0 <= y1:
        img[y0 : y1 + 1, x0 : x1 + 1] = color


def _columns(x0: float, x1: float, xs, ys) -> tuple[np.ndarray, np.ndarray]:
    """The pixel columns of [x0, x1] and the curve (xs increasing, ys) sampled at them."""
    cols = np.arange(math.ceil(x0), int(x1) + 1)
    if len(xs) == 0:
        return cols[:0], cols[:0].astype(float)
    cols = cols[(cols >= xs[0]) & (cols <= xs[-1])] if len(xs) > 1 else cols[:0]
    return cols, np.interp(cols, xs, ys)


def _fill_runs(img, cols, top, bottom, color):
    """Colour, in each pixel column ``cols[k]``, the rows from ``top[k]`` to ``bottom[k]``
    (one mask for all columns)."""
    if not len(cols):
        return
    r0 = int(max(np.floor(top.min()), 0))
    r1 = int(min(np.ceil(bottom.max()), img.shape[0] - 1))
    rows = np.arange(r0, r1 + 1)[:, None]
    sub = img[r0 : r1 + 1, cols]
    sub[(rows >= top[None, :]) & (rows <= bottom[None, :])] = color
    img[r0 : r1 + 1, cols] = sub


def _fill_between(img, x0, x1, xs, y_top, y_bottom, color):
    """Fill between two curves over the pixel columns of [x0, x1]."""
    cols, top = _columns(x0, x1, xs, y_top)
    _, bottom = _columns(x0, x1, xs, y_bottom)
    _fill_runs(img, cols, top, bottom, color)


def _curve(img, x0, x1, xs, ys, color, width=1, dash=0):
    """A curve sampled per pixel column, each column joined to the next by a vertical run
    (no gaps at steep slopes); ``dash``: on/off runs of that many columns."""
    cols, y = _columns(x0, x1, xs, ys)
    if len(cols) < 2:
        return
    lo = np.minimum(y[:-1], y[1:]) - width / 2
    hi = np.maximum(y[:-1], y[1:]) + width / 2
    cols = cols[:-1]
    if dash:
        keep = ((cols - cols[0]) // dash) % 2 == 0
        cols, lo, hi = cols[keep], lo[keep], hi[keep]
    _fill_runs(img, cols, lo, hi, color)


ALPHA_C, BETA_C = (30, 130, 30), (230, 120, 0)


def render_frame(
    R,
    stator_axes,
    rotor_axes,
    currents,
    times,
    trace,
    targets,
    *,
    band_deg: float = 0.1,
    spin_rate: float = 0.0,
    spin_rate_cmd: float | None = None,
    current_scale: float = 1.0,
) -> np.ndarray:
    """Frame (H, W, 3) uint8.

    Args:
        R: rotor-to-stator rotation (3, 3); stator_axes (m_s, 3); rotor_axes (m_r, 3) with
        polarity; currents (m_s,) [A]; times (n,) [s], trace (n, 2) (alpha, beta) [rad] and
        targets (n, 2) [rad] of the recent steps (the last is now); band_deg: the settling
        band drawn around the targets; spin_rate [rad/s] (the env passes its 100 ms mean) and
        spin_rate_cmd, the drive's; current_scale [A]: the bars' full scale.
    """
    scale = max(float(current_scale), 1e-9)
    img = _background(float(band_deg), scale).copy()
    texts: list[tuple[float, float, str, tuple[int, int, int], int]] = []
    cam = _camera()
    cx, cy, rad = CX, CY, RAD

    def proj(v, k=1.0):
        p = cam @ v
        return cx + rad * k * p[0], cy - rad * k * p[1], p[2]

    items = []
    for j, s in enumerate(stator_axes):
        for sign in (1.0, -1.0):
            x, y, d = proj(sign * s, 1.18)
            items.append((d, "em", x, y, sign * currents[j] / scale))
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

    # right: alpha, beta against time, targets dashed, the band around them
    px0, px1, py0, py1 = PLOT
    t = np.asarray(times, float)
    tr = np.degrees(np.asarray(trace, float).reshape(-1, 2))
    tg = np.degrees(np.asarray(targets, float).reshape(-1, 2))
    t_now = float(t[-1]) if len(t) else 0.0
    t_lo = t_now - 1.0
    vals = np.concatenate([tr.ravel(), tg.ravel(), [0.0]])
    lo, hi = float(vals.min()) - 2 * band_deg - 0.05, float(vals.max()) + 2 * band_deg + 0.05

    def X(tt):
        return px0 + (px1 - px0) * (np.asarray(tt) - t_lo) / 1.0

    def Y(v):
        return py1 - (py1 - py0) * (np.asarray(v) - lo) / (hi - lo)

    xs = X(t)
    for j in range(2):
        _fill_between(img, px0, px1, xs, Y(tg[:, j] + band_deg), Y(tg[:, j] - band_deg),
                      (225, 225, 225))  # fmt: skip
    for v in np.linspace(lo, hi, 5):
        texts.append((px0 - 42, float(Y(v)) - 6, f"{v:6.2f}", (90, 90, 90), 10))
    for j, color in enumerate((ALPHA_C, BETA_C)):
        _curve(img, px0, px1, xs, Y(tg[:, j]), (0, 0, 0), width=1, dash=6)
        _curve(img, px0, px1, xs, Y(tr[:, j]), color, width=2)
    texts += [
        (px0, py1 + 4, f"{t_lo:.2f} s", (90, 90, 90), 10),
        (px1 - 45, py1 + 4, f"{t_now:.2f} s", (90, 90, 90), 10),
    ]

    # bottom: the coil currents
    bx0, bx1, by = BARS
    m = len(currents)
    w = (bx1 - bx0) / max(m, 1)
    for j, u in enumerate(currents):
        h = 35.0 * max(-1.0, min(1.0, float(u) / scale))
        _rect(img, bx0 + j * w + 2, by, bx0 + (j + 1) * w - 2, by - h, _current_color(u / scale))

    # header
    e = float(np.hypot(*(tr[-1] - tg[-1]))) if len(tr) else 0.0
    rpm = spin_rate * 60 / (2 * math.pi)
    cmd = "" if spin_rate_cmd is None else f" (drive {spin_rate_cmd * 60 / (2 * math.pi):.1f})"
    header = f"t = {t_now:.3f} s    spin {rpm:.1f} rpm{cmd}    tilt error {e:.3f}°"
    texts.insert(0, (10, 8, header, (0, 0, 0), 14))
    return _draw_texts(img, texts)


CX, CY, RAD = 150.0, 175.0, 105.0  # the rotor view
PLOT = (360.0, 705.0, 45.0, 285.0)  # the tilt plot: x0, x1, y0, y1
BARS = (360.0, 705.0, 355.0)  # the current bars: x0, x1, baseline
_BACKGROUNDS: dict[tuple[float, float], np.ndarray] = {}


def _background(band_deg: float, scale: float) -> np.ndarray:
    """What does not change from frame to frame (outlines, captions, legend): drawn once."""
    key = (band_deg, scale)
    bg = _BACKGROUNDS.get(key)
    if bg is None:
        img = np.full((H, W, 3), 255, dtype=np.uint8)
        _circle(img, CX, CY, RAD, (90, 90, 90))
        px0, px1, py0, py1 = PLOT
        for a, b, c, d in ((px0, py0, px1, py0), (px0, py1, px1, py1),
                           (px0, py0, px0, py1), (px1, py0, px1, py1)):  # fmt: skip
            _rect(img, a, b, c, d, (120, 120, 120))
        bx0, bx1, by = BARS
        _rect(img, bx0, by, bx1, by, (150, 150, 150))
        texts = [
            (10, 300, "PM: N red, S blue; coils: current + red, - blue", (60, 60, 60), 10),
            (px0, py0 - 18, "tilt [deg], last 1 s", (40, 40, 40), 11),
            (px0 + 150, py0 - 18, "alpha", ALPHA_C, 11),
            (px0 + 195, py0 - 18, "beta", BETA_C, 11),
            (px0 + 235, py0 - 18, "- - target", (0, 0, 0), 11),
            (px0 + 300, py0 - 18, f"band ±{band_deg:g}", (150, 150, 150), 11),
            (bx0, 305, f"coil currents, full scale ±{scale:.2g} A", (40, 40, 40), 11),
        ]
        bg = _BACKGROUNDS[key] = _draw_texts(img, texts)
    return bg


_FONTS: dict[int, Any] = {}


def _draw_texts(img: np.ndarray, texts) -> np.ndarray:
    """The labels, with Pillow's default font; the frame unlabelled without Pillow."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:
        return img
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    for x, y, text, color, size in texts:
        font = _FONTS.get(size)
        if font is None:
            try:
                font = _FONTS[size] = ImageFont.load_default(size=size)
            except TypeError:  # Pillow < 10.1: one bitmap size
                font = _FONTS[size] = ImageFont.load_default()
        draw.text((x, y), text, fill=color, font=font)
    return np.asarray(im).copy()


def trace_row(task: Any, i: int = 0) -> np.ndarray:
    """Env ``i``'s row of the render trace: time, alpha, beta, their targets, gamma."""
    now = task.state.k[i] * task.dt
    tg = task.targets(np.array([now]))[i]  # (B, 2): every env's target at env i's time
    return np.array([now, *task.state.euler[i, :2], *tg, task.state.euler[i, 2]])


def task_frame(task: Any, params: Any, trace: list[np.ndarray], fps: int, i: int = 0) -> np.ndarray:
    """The frame of env ``i`` of an SWMBatch now, with the last second (``fps`` rows) of its
    ``trace`` (rows of :func:`trace_row`)."""
    from swm_gym.physics.geometry import quat_to_matrix

    g = params.geometry
    tr = np.array(trace[-fps:])  # the last second
    return render_frame(
        quat_to_matrix(task.state.quat[i]),
        g.stator_axes,
        g.rotor_axes,
        task.last_currents[i],
        tr[:, 0],
        tr[:, 1:3],
        tr[:, 3:5],
        spin_rate=mean_rate(tr[:, 0], tr[:, 5], 0.1),
        spin_rate_cmd=float(task.out.spin_rate_cmd[i]),
        band_deg=0.1,
        current_scale=float(params.coils.u_sat),
    )


def mean_rate(times: np.ndarray, angle: np.ndarray, window: float) -> float:
    """The mean rate of a wrapped angle over the last ``window`` seconds (the spin rate
    through the stepping ripple, whose instantaneous value swings through zero)."""
    k = np.flatnonzero(times >= times[-1] - window)
    if len(k) < 2:
        return 0.0
    a = np.unwrap(angle[k])
    return float((a[-1] - a[0]) / (times[k[-1]] - times[k[0]]))
