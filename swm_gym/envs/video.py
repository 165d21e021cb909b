"""Videos of SWM episodes that can be watched: a frame every ``frame_skip`` steps, played at
``speed`` times real time.

The env renders one frame per control period and declares ``render_fps = 1 / dt`` (1000 at
1 ms), so Gymnasium's ``RecordVideo`` makes a 300-step episode a 0.3 s video: real time, but
too short to see. :class:`RecordVideo` here keeps one frame in ``frame_skip`` and sets the
video's fps to ``speed / (dt * frame_skip)``; ``speed=1`` plays in real time, ``speed=0.1``
ten times slower. Example::

    from swm_gym.envs.video import RecordVideo
    env = RecordVideo(gym.make("SWM-v1", render_mode="rgb_array"), "out/video",
                      frame_skip=10, speed=0.25)   # 25 fps, a quarter of real time

It needs the ``video`` extra (moviepy), as Gymnasium's does.
"""

from __future__ import annotations

import math
from typing import Any

from gymnasium.wrappers import RecordVideo as _GymRecordVideo

__all__ = ["RecordVideo", "video_fps"]


def video_fps(dt: float, frame_skip: int = 1, speed: float = 1.0) -> float:
    """The playback fps that shows steps of ``dt`` seconds, one frame per ``frame_skip``, at
    ``speed`` times real time. ValueError on a non-positive or non-finite argument."""
    if isinstance(frame_skip, bool) or not isinstance(frame_skip, int) or frame_skip < 1:
        raise ValueError(f"frame_skip: must be an int >= 1, got {frame_skip!r}")
    for name, v in (("speed", speed), ("dt", dt)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
    return speed / (dt * frame_skip)


class RecordVideo(_GymRecordVideo):
    """Gymnasium's ``RecordVideo`` with a frame every ``frame_skip`` steps (the first and
    each ``frame_skip``-th after it) and a playback ``speed`` (1: real time). Other arguments
    as Gymnasium's (``episode_trigger``, ``step_trigger``, ``video_length`` in frames, ...)."""

    def __init__(
        self, env: Any, video_folder: str, frame_skip: int = 10, speed: float = 1.0, **kw: Any
    ):
        if "fps" in kw:
            raise ValueError("fps: set by frame_skip and speed (video_fps)")
        dt = float(env.unwrapped.dt)
        self.frame_skip = frame_skip
        self.speed = speed
        fps = video_fps(dt, frame_skip, speed)
        self._count = 0
        super().__init__(env, video_folder, fps=fps, **kw)  # type: ignore[arg-type]

    def _capture_frame(self) -> None:
        if self._count % self.frame_skip == 0:
            super()._capture_frame()
        self._count += 1

    def start_recording(self, video_name: str) -> None:
        self._count = 0
        super().start_recording(video_name)
