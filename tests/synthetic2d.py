"""A tiny 2D stand-in for a suit video: coloured squares on a white body on grey.

For unit tests of the tracker that must know sub-pixel truth without the 3D renderer. Blocks
are drawn at 8x resolution and reduced with area averaging, so edges are partly covered
pixels exactly like a camera's.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import cv2
import numpy as np

from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS

SS = 4  # supersampling factor

DEFAULT_COLOURS = {
    "red": (215, 35, 40),
    "yellow": (230, 200, 30),
    "green": (40, 160, 70),
    "blue": (35, 80, 200),
    "magenta": (200, 40, 170),
    "cyan": (30, 180, 200),
    "orange": (240, 120, 25),
    "purple": (110, 50, 180),
}
DEFAULT_JOINTS = {
    "hip": "red",
    "neck": "red",
    "chest": "yellow",
    "r_shoulder": "green",
    "r_hip": "green",
    "l_shoulder": "blue",
    "l_hip": "blue",
    "r_elbow": "magenta",
    "r_knee": "magenta",
    "l_elbow": "cyan",
    "l_knee": "cyan",
    "r_hand": "orange",
    "r_foot": "orange",
    "l_hand": "purple",
    "l_foot": "purple",
    "head": "black",
}


class SimpleSuit:
    def __init__(
        self,
        colours: Mapping[str, tuple[int, int, int]] | None = None,
        joints: Mapping[str, str] | None = None,
    ) -> None:
        self.colours = dict(colours or DEFAULT_COLOURS)
        self.joints = dict(joints or DEFAULT_JOINTS)


def frontal_pose(width: int = 640, height: int = 480) -> np.ndarray:
    """(16, 2) image positions of an actor standing facing the camera, arms slightly out."""
    cx, top, s = width / 2, height * 0.12, height / 480.0
    pts = {
        "head": (0, 0),
        "neck": (0, 45),
        "chest": (0, 85),
        "hip": (0, 160),
        "r_shoulder": (-40, 55),
        "r_elbow": (-60, 110),
        "r_hand": (-75, 160),
        "l_shoulder": (40, 55),
        "l_elbow": (60, 110),
        "l_hand": (75, 160),
        "r_hip": (-22, 170),
        "r_knee": (-25, 250),
        "r_foot": (-27, 330),
        "l_hip": (22, 170),
        "l_knee": (25, 250),
        "l_foot": (27, 330),
    }
    return np.array([(cx + pts[j][0] * s, top + pts[j][1] * s) for j in JOINTS])


def draw(
    xy: np.ndarray,
    width: int = 640,
    height: int = 480,
    block: float = 9.0,
    suit: SimpleSuit | None = None,
    hidden: tuple[str, ...] = (),
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """BGR frame with the body and blocks at ``xy`` (block centres, pixels)."""
    suit = suit or SimpleSuit()
    big = np.full((height * SS, width * SS, 3), (120, 125, 130), np.uint8)

    def P(p: np.ndarray) -> tuple[int, int]:
        # pixel centre convention: pixel i covers [i - 0.5, i + 0.5)
        return (int(round((p[0] + 0.5) * SS)), int(round((p[1] + 0.5) * SS)))

    white = (235, 235, 235)
    from tbha_core.skeleton import BONES

    for a, b in BONES:
        if np.all(np.isfinite(xy[a])) and np.all(np.isfinite(xy[b])):
            cv2.line(big, P(xy[a]), P(xy[b]), white, int(block * 2.6 * SS))
    hx, hy = xy[INDEX["head"]]
    cv2.circle(big, P(xy[INDEX["head"]]), int(block * 1.6 * SS), (25, 25, 25), -1)
    for j, name in enumerate(JOINTS):
        if name == "head" or name in hidden or not np.all(np.isfinite(xy[j])):
            continue
        r, g, b = suit.colours[suit.joints[name]]
        x0 = int(round((xy[j][0] + 0.5 - block / 2) * SS))
        y0 = int(round((xy[j][1] + 0.5 - block / 2) * SS))
        cv2.rectangle(
            big, (x0, y0), (x0 + int(block * SS) - 1, y0 + int(block * SS) - 1), (b, g, r), -1
        )
    img = cv2.resize(big, (width, height), interpolation=cv2.INTER_AREA)
    if noise > 0:
        rng = rng or np.random.default_rng(0)
        img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    return img


class FakeVideo:
    """A FrameSource over frames made on demand (``frames[i]`` = positions of frame i)."""

    def __init__(
        self,
        positions: np.ndarray,
        fps: float = 30.0,
        width: int = 640,
        height: int = 480,
        hidden: Mapping[int, tuple[str, ...]] | None = None,
        noise: float = 0.0,
    ) -> None:
        self.positions = positions
        self.fps, self.width, self.height = fps, width, height
        self.hidden = dict(hidden or {})
        self.noise = noise
        self._cache: dict[int, np.ndarray] = {}

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    def frame(self, index: int) -> np.ndarray:
        if index in self._cache:
            return self._cache[index]
        rng = np.random.default_rng(index)
        self._cache[index] = draw(
            self.positions[index],
            self.width,
            self.height,
            hidden=self.hidden.get(index, ()),
            noise=self.noise,
            rng=rng,
        )
        return self._cache[index]

    def iter_frames(
        self, start: int = 0, stop: int | None = None
    ) -> Iterator[tuple[int, np.ndarray]]:
        stop = self.n_frames if stop is None else stop
        for i in range(start, stop):
            yield i, self.frame(i)


class RoomVideo(FakeVideo):
    """FakeVideo with things of suit colours in the room, behind the body: ``props`` holds
    ``(x0, y0, x1, y1, rgb, first)``, a rectangle there from frame ``first`` on."""

    def __init__(self, positions: np.ndarray, props: list, **kw: object) -> None:
        super().__init__(positions, **kw)  # type: ignore[arg-type]
        self.props = props

    def frame(self, index: int) -> np.ndarray:
        img = super().frame(index).copy()
        for x0, y0, x1, y1, rgb, first in self.props:
            if index >= first:
                sub = img[int(y0) : int(y1), int(x0) : int(x1)]
                room = np.all(np.abs(sub.astype(int) - (120, 125, 130)) < 12, axis=2)
                sub[room] = rgb[::-1]
        return img


def moving_positions(n: int = 30, width: int = 640, height: int = 480) -> np.ndarray:
    """Frontal pose with the arms swinging and the body drifting right."""
    base = frontal_pose(width, height)
    out = np.repeat(base[None], n, axis=0).astype(float)
    t = np.arange(n)
    out[:, :, 0] += 0.7 * t[:, None]
    swing_arms(out, across=12.0, up=10.0, period=6.0)
    return out


def swing_arms(out: np.ndarray, across: float, up: float, period: float) -> None:
    """Swing the elbows and hands of ``out`` (F, 16, 2) in place: out and up by ``across`` and
    ``up`` pixels at the elbow (twice that at the hand) times sin(frame / ``period``)."""
    wave = np.sin(np.arange(out.shape[0]) / period)
    for arm, sign in (("r_", -1), ("l_", 1)):
        for k, name in enumerate(("elbow", "hand")):
            j = INDEX[arm + name]
            out[:, j, 0] += sign * (k + 1) * across * wave
            out[:, j, 1] -= (k + 1) * up * wave


__all__ = [
    "FakeVideo",
    "RoomVideo",
    "SimpleSuit",
    "draw",
    "frontal_pose",
    "moving_positions",
    "swing_arms",
    "N_JOINTS",
]
