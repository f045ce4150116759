"""Foot contacts: detect when a foot stands on the floor, and lock it there so it does not slide.

Floor frame. The reconstruction's world frame is the calibration torso's, whose Y axis need
not be vertical (a torso leaning in the calibration frame tilts it), so the floor is found
from the motion itself: "up" starts as the clip's mean direction from the feet to the pelvis
(the body stands over its feet), and every direction along which the feet's slow positions
(footprints) spread by more than ``footprint_spread_m`` (a walk's line of steps) is made
horizontal, since footprints lie on the floor. ``up="y"`` takes the points' own +Y instead.
The contact level is a low percentile of the feet's heights along up.

Detection (per foot, hysteresis): a foot enters contact when it is within ``height_on_m`` of
the contact level and slower than ``speed_on``; it leaves when it rises above
``height_off_m`` or moves faster than ``speed_off``. Speeds are taken after a light zero-lag
filter (``speed_cutoff_hz``) so tracking noise does not break contacts; contacts shorter than
``min_contact_s`` are dropped.

Locking. During a contact the foot is moved to its anchor (the median of its positions over
the contact); between contacts the correction passes smoothly from one contact's to the
next's over the whole swing (or fades over ``blend_s`` where no contact is near), so the
foot never jumps (:func:`foot_offsets`). The knee follows by two-bone analytic IK
that keeps the hip joint where it is, both leg bones at their lengths in that frame, and the
knee in the plane through the hip, the foot and the knee's own position (so it bends the way
it bent). A foot its leg cannot reach stops at full stretch along the line to its anchor
(counted in ``Contacts.unreachable``).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from tbha_core.points import PointFlag, Points3D
from tbha_core.skeleton import INDEX
from tbha_core.smoothing import known_runs, max_cutoff, zero_lag

log = logging.getLogger(__name__)

#: The two feet and their legs: (hip joint, knee, foot) indices, right then left.
LEGS: tuple[tuple[int, int, int], ...] = tuple(
    (INDEX[f"{s}_hip"], INDEX[f"{s}_knee"], INDEX[f"{s}_foot"]) for s in ("r", "l")
)
FEET: tuple[str, ...] = ("r_foot", "l_foot")


@dataclass(frozen=True, slots=True)
class ContactOptions:
    """How contacts are found and locked (lengths in metres, speeds in m/s, times in s).

    up:                 ``"auto"`` (found from the motion, see the module text) or ``"y"``.
    height_on_m, height_off_m: enter / leave contact within / above this height over the
                        contact level.
    speed_on, speed_off: enter / leave contact below / above this foot speed.
    min_contact_s:      shorter contacts are dropped.
    blend_s:            length of the fade into a contact and out of it, when no other
                        contact of that foot is near.
    bridge_s:           two contacts of a foot closer than this share one blend over the
                        swing between them.
    speed_cutoff_hz:    zero-lag filter on the feet before their speed is taken.
    floor_percentile:   percentile of the feet's heights that is the contact level.
    footprint_spread_m: footprints spread more than this (standard deviation) along a
                        direction make it horizontal.
    """

    up: str = "auto"
    height_on_m: float = 0.10
    height_off_m: float = 0.14
    speed_on: float = 0.6
    speed_off: float = 1.2
    min_contact_s: float = 0.1
    blend_s: float = 0.2
    bridge_s: float = 1.0
    speed_cutoff_hz: float = 6.0
    floor_percentile: float = 5.0
    footprint_spread_m: float = 0.25

    def __post_init__(self) -> None:
        if self.up not in ("auto", "y"):
            raise ValueError(f"up must be 'auto' or 'y', got {self.up!r}")
        if not (0 <= self.height_on_m <= self.height_off_m):
            raise ValueError("need 0 <= height_on_m <= height_off_m")
        if not (0 < self.speed_on <= self.speed_off):
            raise ValueError("need 0 < speed_on <= speed_off")
        if self.min_contact_s < 0 or self.blend_s < 0:
            raise ValueError("min_contact_s and blend_s must be >= 0")
        if self.bridge_s < 2 * self.blend_s:
            raise ValueError("bridge_s must be at least twice blend_s")


@dataclass(frozen=True, slots=True)
class Contacts:
    """Foot contacts of a clip.

    mask:        (F, 2) bool, foot in contact (columns: r_foot, l_foot).
    intervals:   (foot column, start row, stop row) of each contact, stop exclusive.
    anchors:     (K, 3) metres, where each of the K contacts holds its foot.
    offset:      (F, 2, 3) metres, the correction locking adds to each foot (see
                 :func:`foot_offsets`), 0 where there is none.
    up:          (3,) unit vector, the floor's normal, in the points' frame.
    level:       the contact level along ``up``, metres.
    unreachable: frames where a leg could not reach its target.
    """

    mask: np.ndarray
    intervals: tuple[tuple[int, int, int], ...]
    anchors: np.ndarray
    offset: np.ndarray
    up: np.ndarray
    level: float
    unreachable: int = 0


def joint_speed(xyz: np.ndarray, fps: float, cutoff: float) -> np.ndarray:
    """Speed (F,) m/s of one joint's path (F, 3), filtered per known run; NaN where unknown."""
    out = np.full(xyz.shape[0], np.nan)
    ok = np.all(np.isfinite(xyz), axis=-1)
    for s, e in known_runs(ok):
        if e - s < 3:
            continue
        x = zero_lag(xyz[s:e], fps, min(cutoff, max_cutoff(fps))) if e - s >= 6 else xyz[s:e]
        out[s:e] = np.linalg.norm(np.gradient(x, axis=0), axis=-1) * fps
    return out


def floor_up(xyz: np.ndarray, speeds: np.ndarray, options: ContactOptions) -> np.ndarray:
    """The floor's unit normal (3,) in the frame of ``xyz`` (F, 16, 3) (see the module text).

    speeds: (F, 2) feet speeds, m/s, used to pick the footprints.
    """
    return floor_normal(xyz, speeds, options)[0]


def floor_normal(
    xyz: np.ndarray, speeds: np.ndarray, options: ContactOptions
) -> tuple[np.ndarray, bool]:
    """:func:`floor_up`, and whether the footprints spanned the floor (else the normal is
    only the mean direction from the feet to the hip)."""
    if options.up == "y":
        return np.array([0.0, 1.0, 0.0]), False
    feet = xyz[:, [leg[2] for leg in LEGS]]
    known = np.all(np.isfinite(feet), axis=-1, keepdims=True)  # (F, 2, 1)
    count = known.sum(axis=1)
    mid = np.where(known, feet, 0.0).sum(axis=1) / np.where(count > 0, count, np.nan)
    lift = xyz[:, INDEX["hip"]] - mid  # NaN where neither foot is known
    ok = np.all(np.isfinite(lift), axis=-1)
    if not ok.any():
        return np.array([0.0, 1.0, 0.0]), False
    up = lift[ok].mean(axis=0)
    up /= np.linalg.norm(up)
    spanned = False
    timed = np.isfinite(speeds)
    if not timed.any():  # a single frame: no speeds, no footprints
        return up, False
    slow = timed & (speeds <= np.percentile(speeds[timed], 30.0))
    prints = feet[slow]
    if prints.shape[0] >= 6:
        centred = prints - prints.mean(axis=0)
        _, sv, vt = np.linalg.svd(centred, full_matrices=False)
        spread = sv / math.sqrt(prints.shape[0])
        for d, sd in zip(vt, spread, strict=True):
            if sd >= options.footprint_spread_m and abs(float(d @ up)) < 0.7:
                up = up - float(up @ d) * d
                up /= np.linalg.norm(up)
                spanned = True
    return up, spanned


def detect_contacts(
    points: Points3D, fps: float | None = None, options: ContactOptions = ContactOptions()
) -> Contacts:
    """Contacts of both feet of ``points`` (see the module text); locks nothing."""
    rate = float(points.fps if fps is None else fps)
    xyz = np.asarray(points.xyz, dtype=float)
    n = xyz.shape[0]
    speeds = np.stack(
        [joint_speed(xyz[:, leg[2]], rate, options.speed_cutoff_hz) for leg in LEGS], 1
    )
    up = floor_up(xyz, speeds, options)
    heights = xyz[:, [leg[2] for leg in LEGS]] @ up
    known = np.isfinite(heights) & np.isfinite(speeds)
    mask = np.zeros((n, 2), dtype=bool)
    level = float(np.percentile(heights[known], options.floor_percentile)) if known.any() else 0.0
    h_on, h_off = level + options.height_on_m, level + options.height_off_m
    for c in range(2):
        state = False
        for i in range(n):
            h, v = heights[i, c], speeds[i, c]
            if not known[i, c]:
                state = False
            elif state:
                state = h <= h_off and v <= options.speed_off
            else:
                state = h <= h_on and v <= options.speed_on
            mask[i, c] = state
    shortest = max(1, int(round(options.min_contact_s * rate)))
    intervals = []
    for c in range(2):
        for s, e in known_runs(mask[:, c]):
            if e - s < shortest:
                mask[s:e, c] = False
            else:
                intervals.append((c, int(s), int(e)))
    feet = xyz[:, [leg[2] for leg in LEGS]]
    anchors, offset = foot_offsets(feet, intervals, rate, options)
    return Contacts(mask, tuple(intervals), anchors, offset, up, level)


def foot_offsets(
    feet: np.ndarray, intervals: list[tuple[int, int, int]], fps: float, options: ContactOptions
) -> tuple[np.ndarray, np.ndarray]:
    """(anchors (K, 3), offsets (F, 2, 3)) that lock the feet (F, 2, 3) during the contacts.

    In a contact the offset takes the foot to the contact's anchor (the median of its
    positions there). Between two contacts of a foot less than ``bridge_s`` apart, the
    offset passes from the one's last value to the next one's first by a raised cosine
    over the whole swing; otherwise it fades in and out over ``blend_s``. So the correction
    changes as slowly as it can and the foot never jumps.
    """
    n = feet.shape[0]
    offset = np.zeros((n, 2, 3))
    anchors = np.zeros((len(intervals), 3))
    blend = int(round(options.blend_s * fps))
    bridge = int(round(options.bridge_s * fps))
    for c in range(2):
        mine = sorted((s, e, k) for k, (cc, s, e) in enumerate(intervals) if cc == c)
        path = np.nan_to_num(feet[:, c])
        for s, e, k in mine:
            anchors[k] = np.median(feet[s:e, c], axis=0)
            offset[s:e, c] = anchors[k] - path[s:e]
        for i, (s, e, _) in enumerate(mine):
            first, last = offset[s, c], offset[e - 1, c]
            nxt = mine[i + 1][0] if i + 1 < len(mine) else None
            if nxt is not None and nxt - e <= bridge:
                w = 0.5 * (1.0 - np.cos(np.pi * np.arange(1, nxt - e + 1) / (nxt - e + 1)))
                offset[e:nxt, c] = (1.0 - w)[:, None] * last + w[:, None] * offset[nxt, c]
                continue
            fade = 0.5 * (1.0 + np.cos(np.pi * np.arange(1, blend + 1) / (blend + 1)))
            out = fade[: max(0, min(blend, n - e))]
            offset[e : e + out.size, c] = out[:, None] * last
            prev_e = mine[i - 1][1] if i > 0 else None
            if prev_e is None or s - prev_e > bridge:
                into = fade[: max(0, min(blend, s))]
                offset[s - into.size : s, c] = into[::-1, None] * first
    offset[~np.all(np.isfinite(feet), axis=-1)] = 0.0
    return anchors, offset


def two_bone_ik(
    hip: np.ndarray, knee: np.ndarray, foot: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knee and foot (each (F, 3)) that put the foot at ``target`` with the hip kept.

    Thigh and shank keep the lengths they have in each frame; the knee stays in the plane
    through the hip, the target and the old knee (on the old knee's side). A target out of
    reach is met at full stretch (or full fold) along the line from the hip. Returns (knee,
    foot, reached (F,) bool).
    """
    a = np.linalg.norm(knee - hip, axis=-1)
    b = np.linalg.norm(foot - knee, axis=-1)
    to = target - hip
    d = np.linalg.norm(to, axis=-1)
    u = to / np.maximum(d, 1e-12)[:, None]
    lo, hi = np.abs(a - b) * (1 + 1e-9) + 1e-9, (a + b) * (1 - 1e-9)
    reached = (d >= lo) & (d <= hi)
    d = np.clip(d, lo, hi)
    # distance along u from the hip to the knee's foot point, and the knee's offset from u
    x = (a**2 - b**2 + d**2) / (2.0 * d)
    r = np.sqrt(np.maximum(a**2 - x**2, 0.0))
    pole = knee - hip
    pole = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    norm = np.linalg.norm(pole, axis=-1, keepdims=True)
    side = np.cross(u, np.array([1.0, 0.0, 0.0]))
    side = np.where(
        np.linalg.norm(side, axis=-1, keepdims=True) < 1e-6, np.cross(u, [0, 0, 1.0]), side
    )
    side /= np.linalg.norm(side, axis=-1, keepdims=True)
    pole = np.where(norm > 1e-9, pole / np.maximum(norm, 1e-12), side)
    new_knee = hip + x[:, None] * u + r[:, None] * pole
    new_foot = hip + d[:, None] * u
    return new_knee, new_foot, reached


def lock_feet(
    points: Points3D, fps: float | None = None, options: ContactOptions = ContactOptions()
) -> tuple[Points3D, Contacts]:
    """``points`` with each foot locked during its contacts, and the contacts.

    Only knees and feet move; the locked feet get the flag :attr:`PointFlag.CONTACT`.
    ``meta["contacts"]`` counts the contacts and the frames a leg could not reach.
    """
    contacts = detect_contacts(points, fps, options)
    xyz = np.array(points.xyz, dtype=float)
    flags = np.array(points.flags, dtype=np.uint8)
    unreachable = 0
    for c, (hj, kj, fj) in enumerate(LEGS):
        rows = np.flatnonzero(np.any(contacts.offset[:, c] != 0, axis=-1))
        rows = rows[np.all(np.isfinite(xyz[rows][:, [hj, kj, fj]]), axis=(1, 2))]
        if rows.size == 0:
            continue
        target = xyz[rows, fj] + contacts.offset[rows, c]
        knee, foot, reached = two_bone_ik(xyz[rows, hj], xyz[rows, kj], xyz[rows, fj], target)
        xyz[rows, kj], xyz[rows, fj] = knee, foot
        unreachable += int((~reached).sum())
        flags[rows[contacts.mask[rows, c]], fj] |= np.uint8(PointFlag.CONTACT)
    contacts = dataclasses.replace(contacts, unreachable=unreachable)
    meta = dict(points.meta)
    meta["contacts"] = len(contacts.intervals)
    meta["contact_frames"] = int(contacts.mask.sum())
    meta["contact_unreachable_frames"] = unreachable
    log.info(
        "feet: %d contacts over %d foot-frames locked, %d frames out of reach",
        len(contacts.intervals),
        int(contacts.mask.sum()),
        unreachable,
    )
    return dataclasses.replace(points, xyz=xyz, flags=flags, meta=meta), contacts
