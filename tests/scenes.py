"""A camera framing a motion from the front, as the projected-truth tests film it."""

from __future__ import annotations

from typing import Any

from tbha_core.camera import Camera
from tbha_core.motion import Motion
from tbha_core.render.scene import CameraSettings


def frontal_camera_on(motion: Motion, distance: float = 3.5, **settings: Any) -> Camera:
    """The renderer's frontal 1280x720 camera ``distance`` m from the motion's mean root,
    taken on the floor (other :meth:`CameraSettings.frontal` settings as keywords)."""
    centre = motion.positions[:, 0].mean(axis=0)
    centre[1] = 0.0
    return CameraSettings.frontal(distance=distance, **settings).build(1280, 720, centre)
