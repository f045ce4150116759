"""Sessions with every part filled in, for the session tests (tests/gui/test_session_model.py)
and the session fuzzer's seed (tests/test_fuzz_session.py): a stand-in video (a name and a
size: the session checks nothing else), labels, tracks with a missing, an interpolated and
a corrected joint, a camera, 3D points with their confidence, settings and a viewed frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tbha_core.camera import Camera
from tbha_core.points import Points3D
from tbha_core.session import Session, VideoRef
from tbha_core.skeleton import INDEX, N_JOINTS
from tbha_core.suit import default_suit
from tbha_core.tracks import JointState, Tracks2D

#: The correction every filled session has, on the left hand.
HAND_FIX = (101.25, 77.5)


class StandInVideo:
    """What ``Session.load``'s opener returns: the clip's length, size and frame rate."""

    def __init__(
        self, path: Path, n: int = 20, width: int = 320, height: int = 240, fps: float = 25.0
    ) -> None:
        self.path, self.n_frames, self.fps = path, n, fps
        self.width, self.height = width, height


def sample_tracks(
    n: int = 20, interpolated: tuple[int, int] = (7, 2), rng: np.random.Generator | None = None
) -> Tracks2D:
    """``n`` frames of 320x240 tracks at 25 fps: joint 5 missing on frame 3, the
    ``interpolated`` (frame, joint) interpolated, the rest tracked at random places."""
    rng = rng if rng is not None else np.random.default_rng(1)
    xy = rng.uniform(0, 300, (n, N_JOINTS, 2))
    state = np.zeros((n, N_JOINTS), np.uint8)
    state[3, 5], xy[3, 5] = JointState.MISSING, np.nan
    state[interpolated] = JointState.INTERPOLATED
    conf = np.where(state == JointState.MISSING, 0.0, rng.uniform(0.5, 1.0, (n, N_JOINTS)))
    return Tracks2D(np.arange(n), xy, conf, state, (320, 240), 25.0)


def filled_session(
    folder: Path,
    n: int = 20,
    *,
    interpolated: tuple[int, int] = (7, 2),
    corrected_frame: int = 12,
    frame: int = 9,
    video_bytes: bytes = b"not really a video",
    rngs: tuple[np.random.Generator, ...] | None = None,
) -> Session:
    """A session of ``n`` frames with every part filled in, its video ``folder/clip.mp4``
    (written with ``video_bytes``): label 3 unknown, the tracks of :func:`sample_tracks`,
    the left hand corrected to :data:`HAND_FIX` on ``corrected_frame``, a camera, random 3D
    points (joint 6 unknown on frame 4) with a random confidence, actor height 1.62 m,
    hfov 70°, viewing ``frame``.

    rngs: the generators of the tracks, the 3D points and their confidence (default: seeds
    1, 2 and 3; the same generator three times draws them all from one).
    """
    tracks_rng, xyz_rng, conf_rng = rngs if rngs is not None else (
        np.random.default_rng(1), np.random.default_rng(2), np.random.default_rng(3)
    )  # fmt: skip
    video = folder / "clip.mp4"
    video.write_bytes(video_bytes)
    s = Session(default_suit())
    s.set_video(VideoRef.of(StandInVideo(video, n)))
    labels = np.full((N_JOINTS, 2), 10.0)
    labels[3] = np.nan
    s.set_labels(labels)
    s.set_tracks(sample_tracks(n, interpolated, tracks_rng))
    s.add_correction(corrected_frame, INDEX["l_hand"], HAND_FIX)
    cam = Camera(
        f=400.0,
        cx=160.0,
        cy=120.0,
        t=np.array([0.0, 0.0, 4.0]),
        width=320,
        height=240,
        method="prior:hfov=65",
        rms_px=0.7,
    )
    xyz = xyz_rng.normal(size=(n, N_JOINTS, 3))
    xyz[4, 6] = np.nan
    pts = Points3D(
        np.arange(n),
        xyz,
        np.zeros((n, N_JOINTS), np.uint8),
        np.linspace(0, 0.5, N_JOINTS),
        cam,
        25.0,
        {"rms": 1.5},
        conf_rng.uniform(0, 1, (n, N_JOINTS)),
    )
    s.set_points(pts, cam)
    s.set_settings(height=1.62, hfov_deg=70.0)
    s.set_frame(frame)
    return s
