"""The camera's pitch and roll from the room's vertical lines (ours; beyond method.md §4).

The reconstruction needs the world's up in the camera frame: the torso's lean is judged
against it (:mod:`tbha_core.torso_ambiguity`). One camera cannot measure it from the actor
(a torso tilted the same way in every frame looks like one of other proportions), and the
paper's calibration takes it from five body points that barely span any depth. The room
shows it: door frames, wall corners, wardrobes and window edges are vertical, and their
images all run to one point, the vertical vanishing point ``v``, whose ray ``K⁻¹ v`` is the
up (or down) direction in the camera frame.

:func:`find_vertical` detects line segments in one frame (``cv2.ximgproc`` Fast Line
Detector) away from the actor, keeps the steep ones, and finds the vanishing point that the
most line length agrees with (RANSAC over pairs, then the least-squares point of the
agreeing lines by SVD). Measured on the benchmark clips' first frames, with the focal length
known: within 0.7° of the true pitch from 5° to 20°; with the focal prior's focal length
(6 % short there) 0.3-1.4° below it (a pitch scales with the focal length). Without enough
steep lines (a plain wall, an outdoor shot) it returns None and the prior's pitch stands.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tbha_core.camera import Camera
from tbha_core.errors import TbhaError
from tbha_core.torso_ambiguity import FacingSettings
from tbha_core.tracks import Tracks2D

log = logging.getLogger(__name__)

#: The pitch assumed when the room shows none: a phone or camcorder at chest height filming
#: a whole person looks a little down (:class:`tbha_core.torso_ambiguity.FacingSettings`).
DEFAULT_PITCH_DEG = FacingSettings().pitch_deg


@dataclass(frozen=True, slots=True)
class VerticalSettings:
    """How :func:`find_vertical` reads the room.

    max_tilt_deg:   a segment counts as steep within this of the image's vertical.
    min_length:     a segment's shortest length, as a fraction of the image height.
    agree_deg:      a segment agrees with a vanishing point if it points at it within this.
    min_lines, min_total: the fewest agreeing segments, and their least total length (in
                    image heights), for a measurement.
    pitch_range_deg: pitches (down positive) outside this are not a camera filming a person.
    max_roll_deg:   nor rolls beyond this.
    trials:         RANSAC pairs.
    """

    max_tilt_deg: float = 30.0
    min_length: float = 0.04
    agree_deg: float = 1.0
    min_lines: int = 5
    min_total: float = 0.6
    pitch_range_deg: tuple[float, float] = (-30.0, 60.0)
    max_roll_deg: float = 30.0
    trials: int = 300


@dataclass(frozen=True, slots=True)
class Vertical:
    """The world's up as the room's vertical lines show it.

    up:        (3,) unit vector, camera frame (x right, y down, z forward).
    pitch_deg: the camera's pitch, down positive; roll_deg: how far the world's up leans
               toward the image's right.
    lines:     the segments that agree; length: their total length in image heights.
    """

    up: np.ndarray
    pitch_deg: float
    roll_deg: float
    lines: int
    length: float

    def describe(self) -> str:
        return (
            f"camera pitch {self.pitch_deg:.1f}° down, roll {self.roll_deg:+.1f}°, "
            f"from {self.lines} vertical lines in the room"
        )


def actor_box(xy: np.ndarray, size: tuple[int, int]) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) px round the actor in one frame's blocks ``xy`` (16, 2) (NaN unseen):
    their bounding box widened by the arms' and head's reach; the whole frame if none."""
    w, h = size
    ok = np.all(np.isfinite(xy), axis=-1)
    if ok.sum() < 2:
        return (0.0, 0.0, float(w), float(h))
    (x0, y0), (x1, y1) = xy[ok].min(axis=0), xy[ok].max(axis=0)
    bw, bh = x1 - x0, y1 - y0
    pad = 0.02 * h
    return (
        float(x0 - 0.35 * bw - pad),
        float(y0 - 0.25 * bh - pad),
        float(x1 + 0.35 * bw + pad),
        float(y1 + 0.15 * bh + pad),
    )


def find_vertical(
    image: np.ndarray,
    f: float,
    cx: float,
    cy: float,
    exclude: tuple[float, float, float, float] | None = None,
    settings: VerticalSettings = VerticalSettings(),
    *,
    seed: int = 0,
) -> Vertical | None:
    """The world's up from the steep line segments of ``image`` (BGR or grey) outside the
    ``exclude`` box (x0, y0, x1, y1) px, for a camera of focal length ``f`` px and principal
    point (cx, cy); None where too few of them agree on a plausible camera."""
    s = settings
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    h = gray.shape[0]
    detector = cv2.ximgproc.createFastLineDetector(length_threshold=max(int(s.min_length * h), 8))
    found = detector.detect(gray)
    if found is None:
        return None
    seg = found.reshape(-1, 4).astype(float)
    p1, p2 = seg[:, :2], seg[:, 2:]
    d = p2 - p1
    length = np.linalg.norm(d, axis=1)
    keep = np.degrees(np.arctan2(np.abs(d[:, 0]), np.abs(d[:, 1]))) <= s.max_tilt_deg
    mid = 0.5 * (p1 + p2)
    if exclude is not None:
        x0, y0, x1, y1 = exclude
        keep &= ~((mid[:, 0] > x0) & (mid[:, 0] < x1) & (mid[:, 1] > y0) & (mid[:, 1] < y1))
    if keep.sum() < s.min_lines:
        return None
    p1, p2, mid, length = p1[keep], p2[keep], mid[keep], length[keep]
    direction = (p2 - p1) / length[:, None]

    def rays(p: np.ndarray) -> np.ndarray:
        return np.column_stack([(p[:, 0] - cx) / f, (p[:, 1] - cy) / f, np.ones(len(p))])

    lines = np.cross(rays(p1), rays(p2))  # each segment's image line, normalised coordinates
    lines /= np.linalg.norm(lines, axis=1, keepdims=True)

    def agree(v: np.ndarray) -> np.ndarray:
        # the angle between each segment and the line from its middle to the vanishing point
        to = np.column_stack(
            [v[0] * f + (cx - mid[:, 0]) * v[2], v[1] * f + (cy - mid[:, 1]) * v[2]]
        )
        to /= np.linalg.norm(to, axis=1, keepdims=True) + 1e-12
        sin = np.abs(direction[:, 0] * to[:, 1] - direction[:, 1] * to[:, 0])
        return np.degrees(np.arcsin(np.clip(sin, 0.0, 1.0))) <= s.agree_deg

    rng = np.random.default_rng(seed)
    best: np.ndarray | None = None
    best_length = 0.0
    for _ in range(s.trials):
        i, j = rng.choice(len(length), 2, replace=False)
        v = np.cross(lines[i], lines[j])
        norm = np.linalg.norm(v)
        if norm < 1e-12:
            continue
        up = _upward(v / norm)
        if not _plausible(up, s):
            continue
        inliers = agree(up)
        total = float(length[inliers].sum())
        if total > best_length:
            best, best_length = inliers, total
    if best is None or best.sum() < s.min_lines or best_length < s.min_total * h:
        return None
    up = _upward(np.linalg.svd(lines[best] * length[best, None])[2][-1])
    if not _plausible(up, s):
        return None
    pitch, roll = _angles(up)
    return Vertical(up, pitch, roll, int(best.sum()), best_length / h)


def _upward(v: np.ndarray) -> np.ndarray:
    """``v`` or ``-v``, whichever points up the image (camera y is down)."""
    return -v if v[1] > 0 else v


def _angles(up: np.ndarray) -> tuple[float, float]:
    """(pitch down, up's lean to the image's right) in degrees, of the world's ``up`` in the
    camera frame."""
    pitch = float(np.degrees(np.arcsin(np.clip(-up[2], -1.0, 1.0))))
    roll = float(np.degrees(np.arctan2(up[0], -up[1])))
    return pitch, roll


def _plausible(up: np.ndarray, s: VerticalSettings) -> bool:
    pitch, roll = _angles(up)
    lo, hi = s.pitch_range_deg
    return lo <= pitch <= hi and abs(roll) <= s.max_roll_deg


def camera_pitch(
    frame: np.ndarray | None, xy: np.ndarray, camera: Camera, given: float | None = None
) -> tuple[float | None, float, str]:
    """(pitch, roll) for the reconstruction (:class:`ReconstructOptions`' ``pitch_deg`` and
    ``roll_deg``) and a report line: ``given`` (no roll) if not None, else measured on
    ``frame`` (the clip's first tracked frame, whose blocks ``xy`` (16, 2) mark the actor to
    leave out), else None (the default :data:`DEFAULT_PITCH_DEG` stands)."""
    if given is not None:
        return float(given), 0.0, f"camera pitch {given:.1f}° down (given)"
    assumed = f"camera pitch {DEFAULT_PITCH_DEG:.1f}° down (assumed"
    if frame is None:
        return None, 0.0, f"{assumed}: no frame of the clip to measure it on)"
    size = (frame.shape[1], frame.shape[0])
    found = find_vertical(frame, camera.f, camera.cx, camera.cy, actor_box(xy, size))
    if found is None:
        why = "too few vertical lines in the room to measure it; --pitch gives it"
        return None, 0.0, f"{assumed}: {why})"
    return found.pitch_deg, found.roll_deg, found.describe()


def clip_up(
    video_path: str | Path, tracks: Tracks2D, camera: Camera, given: float | None = None
) -> tuple[float | None, float, str]:
    """:func:`camera_pitch` on the clip's first tracked frame, read from ``video_path`` (a
    clip that cannot be read leaves the prior's pitch; the 3D does not need the frame)."""
    from tbha_core.video import open_video

    frame = None
    if given is None:
        try:
            with open_video(video_path) as video:
                frame = np.array(video.frame(int(tracks.frames[0])))
        except TbhaError as exc:
            log.warning("camera pitch not measured: %s", exc)
    return camera_pitch(frame, tracks.xy[0], camera, given)
