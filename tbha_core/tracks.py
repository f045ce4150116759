"""2D joint tracks: the tracker's output and the user's corrections.

``Tracks2D`` holds, for F frames of the video, each of the 16 joints' image position
(pixels, origin at the top-left pixel's centre, y down), a confidence in [0, 1] and a state.
The CSV form is ``frame,joint,x,y,confidence,state`` with x, y empty when missing.
"""

from __future__ import annotations

import csv
import enum
import io
import os
from dataclasses import dataclass, field

import numpy as np

from tbha_core.atomic import atomic_open
from tbha_core.errors import InputError
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS


class JointState(enum.IntEnum):
    """How a joint's 2D position in one frame was obtained."""

    TRACKED = 0
    MISSING = 1
    CORRECTED = 2
    INTERPOLATED = 3

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, text: str) -> JointState:
        try:
            return cls[text.strip().upper()]
        except KeyError:
            names = ", ".join(s.label for s in cls)
            raise InputError(f"unknown joint state {text!r}; expected one of {names}") from None


def _check_shape(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> None:
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")


@dataclass(frozen=True, slots=True)
class Tracks2D:
    """Joint tracks over F frames.

    frames:     (F,) int64, 0-based frame indices in the video, strictly increasing.
    xy:         (F, 16, 2) float64 pixels; NaN where the state is MISSING.
    confidence: (F, 16) float64 in [0, 1]; 0 where MISSING.
    state:      (F, 16) uint8, values of :class:`JointState`.
    image_size: (width, height) pixels of the video.
    fps:        frames per second of the video.
    area:       (F, 16) float64 or None: the tracked block's area in the image, pixels (its
                summed colour membership), NaN where the tracker did not measure one; it
                holds only where the state is TRACKED. None when not known at all (tracks
                read from a CSV file). The reconstruction reads the blocks' depth and turn
                from it (:mod:`tbha_core.surface`).
    """

    frames: np.ndarray
    xy: np.ndarray
    confidence: np.ndarray
    state: np.ndarray
    image_size: tuple[int, int] = (0, 0)
    fps: float = 30.0
    meta: dict[str, object] = field(default_factory=dict, compare=False)
    area: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        frames = np.asarray(self.frames, dtype=np.int64)
        n = frames.shape[0] if frames.ndim == 1 else -1
        if frames.ndim != 1:
            raise ValueError(f"frames: expected shape (F,), got {frames.shape}")
        xy = np.asarray(self.xy, dtype=np.float64)
        conf = np.asarray(self.confidence, dtype=np.float64)
        state = np.asarray(self.state, dtype=np.uint8)
        _check_shape("xy", xy, (n, N_JOINTS, 2))
        _check_shape("confidence", conf, (n, N_JOINTS))
        _check_shape("state", state, (n, N_JOINTS))
        if n > 1 and np.any(np.diff(frames) <= 0):
            raise ValueError("frames must be strictly increasing")
        if np.any(state > max(JointState)):
            raise ValueError("state holds values that are not JointState codes")
        if np.any((conf < 0) | (conf > 1)):
            raise ValueError("confidence must lie in [0, 1]")
        for name, arr in (("frames", frames), ("xy", xy), ("confidence", conf), ("state", state)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.area is not None:
            area = np.asarray(self.area, dtype=np.float64)
            _check_shape("area", area, (n, N_JOINTS))
            area.setflags(write=False)
            object.__setattr__(self, "area", area)

    def tracked_area(self) -> np.ndarray | None:
        """(F, 16) block areas where the state is TRACKED, NaN elsewhere; None if unknown."""
        if self.area is None:
            return None
        return np.where(self.state == JointState.TRACKED, self.area, np.nan)

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def missing(self) -> np.ndarray:
        """(F, 16) bool: joint not known in that frame."""
        return self.state == JointState.MISSING

    @classmethod
    def empty(cls, frames: np.ndarray, image_size: tuple[int, int], fps: float) -> Tracks2D:
        f = np.asarray(frames, dtype=np.int64)
        n = f.shape[0]
        return cls(
            frames=f,
            xy=np.full((n, N_JOINTS, 2), np.nan),
            confidence=np.zeros((n, N_JOINTS)),
            state=np.full((n, N_JOINTS), JointState.MISSING, dtype=np.uint8),
            image_size=image_size,
            fps=fps,
        )

    def row_of(self, frame: int) -> int:
        """Row index of video frame ``frame`` (raises KeyError if not tracked)."""
        i = int(np.searchsorted(self.frames, frame))
        if i >= self.n_frames or self.frames[i] != frame:
            raise KeyError(frame)
        return i

    def replace_rows(
        self,
        rows: np.ndarray | slice,
        xy: np.ndarray,
        confidence: np.ndarray,
        state: np.ndarray,
    ) -> Tracks2D:
        """A copy with the given rows replaced (the value itself stays frozen)."""
        new_xy, new_c, new_s = self.xy.copy(), self.confidence.copy(), self.state.copy()
        new_xy[rows], new_c[rows], new_s[rows] = xy, confidence, state
        return Tracks2D(
            self.frames, new_xy, new_c, new_s, self.image_size, self.fps, dict(self.meta), self.area
        )

    def with_joint(
        self,
        frame: int,
        joint: int | str,
        xy: tuple[float, float] | None,
        state: JointState,
        confidence: float = 1.0,
    ) -> Tracks2D:
        """A copy with one joint in one frame set (``xy=None`` makes it missing)."""
        j = INDEX[joint] if isinstance(joint, str) else int(joint)
        r = self.row_of(frame)
        new_xy, new_c, new_s = self.xy.copy(), self.confidence.copy(), self.state.copy()
        if xy is None:
            new_xy[r, j] = np.nan
            new_c[r, j] = 0.0
            new_s[r, j] = JointState.MISSING
        else:
            new_xy[r, j] = xy
            new_c[r, j] = confidence
            new_s[r, j] = state
        return Tracks2D(
            self.frames, new_xy, new_c, new_s, self.image_size, self.fps, dict(self.meta), self.area
        )


def tracks_to_csv_text(tracks: Tracks2D) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "joint", "x", "y", "confidence", "state"])
    for r, frame in enumerate(tracks.frames):
        for j, name in enumerate(JOINTS):
            st = JointState(int(tracks.state[r, j]))
            if st == JointState.MISSING or not np.all(np.isfinite(tracks.xy[r, j])):
                w.writerow([int(frame), name, "", "", "0", JointState.MISSING.label])
            else:
                x, y = tracks.xy[r, j]
                w.writerow(
                    [
                        int(frame),
                        name,
                        f"{x:.3f}",
                        f"{y:.3f}",
                        f"{tracks.confidence[r, j]:.3f}",
                        st.label,
                    ]
                )
    return buf.getvalue()


def write_tracks_csv(tracks: Tracks2D, path: str | os.PathLike[str]) -> None:
    """Write TRACKS.csv atomically (header ``frame,joint,x,y,confidence,state``)."""
    with atomic_open(path, "w") as fh:
        fh.write(tracks_to_csv_text(tracks))


def read_tracks_csv(
    path: str | os.PathLike[str], image_size: tuple[int, int] = (0, 0), fps: float = 30.0
) -> Tracks2D:
    """Read a TRACKS.csv written by TBHA or another tool; joints not listed are missing."""
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise InputError(f"cannot read tracks file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"tracks file {path} is not UTF-8 text") from None
    need = {"frame", "joint", "x", "y", "confidence", "state"}
    if not rows or not need.issubset(rows[0].keys()):
        raise InputError(f"tracks file {path} must have the header {','.join(sorted(need))}")
    try:
        frames = np.array(sorted({int(r["frame"]) for r in rows}), dtype=np.int64)
    except ValueError:
        raise InputError(f"tracks file {path}: a frame number is not an integer") from None
    out = Tracks2D.empty(frames, image_size, fps)
    xy, conf, state = out.xy.copy(), out.confidence.copy(), out.state.copy()
    row_of = {int(f): i for i, f in enumerate(frames)}
    for line_no, r in enumerate(rows, start=2):
        name = r["joint"].strip()
        if name not in INDEX:
            raise InputError(f"tracks file {path} line {line_no}: unknown joint {name!r}")
        i, j = row_of[int(r["frame"])], INDEX[name]
        st = JointState.parse(r["state"])
        if st == JointState.MISSING:
            continue
        try:
            xy[i, j] = (float(r["x"]), float(r["y"]))
            conf[i, j] = min(1.0, max(0.0, float(r["confidence"])))
        except ValueError:
            raise InputError(
                f"tracks file {path} line {line_no}: x, y, confidence must be numbers"
            ) from None
        state[i, j] = st
    return Tracks2D(frames, xy, conf, state, image_size, fps)
