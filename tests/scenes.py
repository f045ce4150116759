"""A camera framing a motion from the front, as the projected-truth tests film it, and the
blocks the renderer sews, projected by it."""

from __future__ import annotations

from typing import Any

import numpy as np

from tbha_core.camera import Camera
from tbha_core.motion import Motion
from tbha_core.render.scene import CameraSettings
from tbha_core.tracks import JointState, Tracks2D


def frontal_camera_on(motion: Motion, distance: float = 3.5, **settings: Any) -> Camera:
    """The renderer's frontal 1280x720 camera ``distance`` m from the motion's mean root,
    taken on the floor (other :meth:`CameraSettings.frontal` settings as keywords)."""
    centre = motion.positions[:, 0].mean(axis=0)
    centre[1] = 0.0
    return CameraSettings.frontal(distance=distance, **settings).build(1280, 720, centre)


def sewn_tracks(
    motion: Motion, camera: Camera, noise_px: float = 0.0, seed: int = 0, height: float = 1.75
) -> Tracks2D:
    """Tracks of ``motion`` with every block where the renderer sews it on an actor of
    ``height`` m, projected by ``camera`` (1280x720) with ``noise_px`` of Gaussian noise
    (none: exactly), every joint tracked in every frame (no tracker)."""
    from tbha_core.render.body import BodyShape, blocks, primitives

    shape = BodyShape(height=height)
    sewn = np.stack(
        [[b.centre for b in blocks(p, shape, primitives(p, shape))] for p in motion.positions]
    )
    n = sewn.shape[0]
    uv = camera.project(sewn)
    if noise_px > 0:
        uv = uv + np.random.default_rng(seed).normal(0.0, noise_px, uv.shape)
    return Tracks2D(
        np.arange(n),
        uv,
        np.ones((n, 16)),
        np.full((n, 16), JointState.TRACKED, dtype=np.uint8),
        image_size=(1280, 720),
        fps=motion.fps,
    )
