"""3D reconstruction: the 2D tracks and the camera to the 3D skeleton (method.md §5–§6).

One entry point, :func:`reconstruct`, with two methods:

- ``"paper"``: the plain method exactly as the paper gives it (:mod:`tbha_core.paper`):
  anthropometric bone lengths, the first frame's torso from the calibration, ray–sphere with
  anatomy and then motion continuity choosing the root, the key triangle from frame to frame.
  It is the baseline (method.md §9 explains its 88–264 mm).
- ``"robust"`` (default, :mod:`tbha_core.robust`): the actor's torso and bone lengths fitted
  to the whole clip, the depth ambiguity resolved over the clip by dynamic programming, all
  frames refined together by sparse least squares.

Joints the tracker lost are filled in from their neighbours in time (2D) before either
method runs and then reconstructed like the others (the robust method without their
reprojection); over gaps longer than ``max_gap_frames`` the result is NaN.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from tbha_core.camera import Camera
from tbha_core.errors import ReconstructionError
from tbha_core.level import level
from tbha_core.paper import reconstruct_paper
from tbha_core.points import PointFlag, Points3D, point_confidence
from tbha_core.progress import CancelToken, Progress, report
from tbha_core.refine import RefineSettings
from tbha_core.robust import RobustSettings, reconstruct_robust
from tbha_core.skeleton import BONES, JOINTS, N_JOINTS, PARENT, prior_bone_lengths
from tbha_core.torso import TORSO_JOINTS, TorsoSettings
from tbha_core.tracks import JointState, Tracks2D

log = logging.getLogger(__name__)

METHODS = ("robust", "paper")


@dataclass(frozen=True, slots=True)
class ReconstructOptions:
    """How to reconstruct.

    method:          ``"robust"`` (default) or ``"paper"`` (the plain baseline).
    refine:          robust only: run the whole-clip least-squares refinement.
    level:           robust only: turn the result (and its camera) so the floor's normal is
                     +Y (:mod:`tbha_core.level`); the calibration's world is the torso's.
    refine_focal:    robust only: let the refinement adjust the focal length (the camera's f
                     is then a prior; the result is in ``meta["focal_px"]``).
    max_gap_frames:  a lost joint is filled in over at most this many frames; longer gaps
                     are left NaN (flag MISSING).
    surface_correction: robust only: move the limbs' image points (elbows, hands, knees,
                     feet) from their blocks on the body's surface to the joint centres as
                     predicted from a first reconstruction, and reconstruct again
                     (:mod:`tbha_core.surface`; the trunk's blocks are modelled in the torso
                     fit). Twice the time; on rendered clips a CMU walk 72 -> 57 mm, a march
                     34 -> 44 mm.
    torso_refit:     robust only, with ``surface_correction``: fit the torso again where the
                     first pass's limbs carried the shoulder and hip-joint blocks far off the
                     rigid torso (:func:`tbha_core.robust.refit_torso`; squats, kicks, arms
                     held forward).
    pitch_deg, roll_deg: robust only: the camera's pitch (down positive) and roll (the up's
                     lean toward the image's right) that set the world's up, against which
                     the torso's lean is judged; pitch None: ``torso_settings``' own (5°, no
                     roll). :mod:`tbha_core.vertical` measures them from the room.
    refine_settings, torso_settings: the robust method's finer settings.
    """

    method: str = "robust"
    refine: bool = True
    refine_focal: bool = False
    level: bool = True
    max_gap_frames: int = 15
    surface_correction: bool = True
    torso_refit: bool = True
    pitch_deg: float | None = None
    roll_deg: float = 0.0
    refine_settings: RefineSettings = field(default_factory=RefineSettings)
    torso_settings: TorsoSettings = field(default_factory=TorsoSettings)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.max_gap_frames < 0:
            raise ValueError(f"max_gap_frames must be >= 0, got {self.max_gap_frames!r}")
        if self.pitch_deg is not None and not -90.0 < self.pitch_deg < 90.0:
            raise ValueError(f"pitch_deg must be between -90 and 90 degrees, got {self.pitch_deg}")
        if not -90.0 < self.roll_deg < 90.0:
            raise ValueError(f"roll_deg must be between -90 and 90 degrees, got {self.roll_deg}")


def observed_mask(tracks: Tracks2D) -> np.ndarray:
    """(F, 16) bool: the joint's 2D position is known in that frame."""
    return (tracks.state != JointState.MISSING) & np.all(np.isfinite(tracks.xy), axis=-1)


def fill_gaps(xy: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fill unobserved image points by linear interpolation in time (held at the ends).

    Returns ``(filled (F, 16, 2), gap_length (F, 16))``: for each filled point the length in
    frames of the gap it lies in (0 where observed). A joint never observed in the whole clip
    (its block hidden throughout, or lost by the tracker) stands in between its neighbours
    (:func:`stand_in`), with a gap of the whole clip; if its neighbours are never observed
    either, :class:`ReconstructionError`.
    """
    n = xy.shape[0]
    out = np.array(xy, dtype=float)
    gap = np.zeros((n, N_JOINTS), dtype=np.int64)
    t = np.arange(n)
    never = np.asarray(~observed.any(axis=0), dtype=bool)
    for j in np.flatnonzero(~never):
        ok = observed[:, j]
        for a in range(2):
            out[:, j, a] = np.interp(t, t[ok], xy[ok, j, a])
        edges = np.diff(np.concatenate([[0], (~ok).astype(np.int8), [0]]))
        for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            gap[s:e, j] = e - s
    for j in np.flatnonzero(never):
        out[:, j] = stand_in(out, never, int(j))
        gap[:, j] = n
    return out, gap


def stand_in(xy: np.ndarray, never: np.ndarray, j: int) -> np.ndarray:
    """Image points (F, 2) for joint ``j``, never observed, from its observed neighbours
    (``never`` (16,) bool): between its parent and its children; a hand, foot or head beyond
    its parent, away from the grandparent, by the prior bone-length ratio; the root between
    its hip joints. They carry no weight in the reconstruction; they only let the joints
    beyond be solved. Raises :class:`ReconstructionError` when the neighbours are unseen too.
    """
    kids = [c for p_, c in BONES if p_ == j and not never[c]]
    parent = PARENT[j]
    lengths = prior_bone_lengths()
    if parent < 0 and kids:
        return xy[:, kids].mean(axis=1)
    if parent >= 0 and not never[parent]:
        if kids:
            return 0.5 * (xy[:, parent] + xy[:, kids].mean(axis=1))
        grand = PARENT[parent]
        if not [c for p_, c in BONES if p_ == j] and grand >= 0 and not never[grand]:
            ratio = lengths[j] / max(lengths[parent], 1e-9)
            return xy[:, parent] + ratio * (xy[:, parent] - xy[:, grand])
    raise ReconstructionError(
        f"the {JOINTS[j]} block is never tracked, nor enough of its neighbours to stand in "
        "for it; mark it by hand in a few frames"
    )


def rigid_bones(xyz: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Joints ``(F, 16, 3)`` rebuilt from the root outward with every bone exactly
    ``lengths[j]`` long and pointing where it pointed (joint order has parents first)."""
    out = xyz.copy()
    for parent, child in BONES:
        d = xyz[:, child] - xyz[:, parent]
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = np.where(n > 1e-12, d / n, np.nan)
        moved = out[:, parent] + lengths[child] * unit
        ok = np.isfinite(moved).all(axis=-1)
        out[ok, child] = moved[ok]
    return out


def _with_up(settings: TorsoSettings, pitch_deg: float | None, roll_deg: float) -> TorsoSettings:
    if pitch_deg is None:
        return settings
    facing = replace(settings.facing, pitch_deg=float(pitch_deg), roll_deg=float(roll_deg))
    return replace(settings, facing=facing)


def _drop_orphans(xyz: np.ndarray, flags: np.ndarray) -> None:
    """NaN (flag MISSING), in place, every limb joint and the head in the frames where their
    limb's root on the torso (shoulder, hip joint, neck) is NaN.

    A limb's depth is measured from its root's: with the root unknown it has none, whatever
    its 2D. The actor's back to the camera hides every block but the hair, and a head placed
    beside a torso filled in over a long gap was on average 0.36 m off the truth (h-hops-far,
    57 of 151 frames). A limb whose middle joint alone is unknown (an elbow hidden through a
    boxer's guard) keeps its hand: the reconstruction places the elbow from the skeleton's
    constraints, and the hand is what a punch is about.
    """
    torso = set(TORSO_JOINTS)
    for j in range(N_JOINTS):  # parents come first
        root = PARENT[j]
        if root < 0 or j in torso:
            continue
        while root not in torso:
            root = PARENT[root]
        orphan = np.isnan(xyz[:, root, 0]) & ~np.isnan(xyz[:, j, 0])
        xyz[orphan, j] = np.nan
        flags[orphan, j] |= np.uint8(PointFlag.MISSING)


def reconstruct(
    tracks: Tracks2D,
    camera: Camera,
    *,
    height: float = 1.75,
    options: ReconstructOptions = ReconstructOptions(),
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
) -> Points3D:
    """The 3D skeleton (world frame via ``camera``'s R, t) of the actor in ``tracks``.

    height: the actor's stature in metres; it sets the scale (one camera cannot).
    Flags: MISSING where the joint was not tracked (INTERPOLATED too where the gap was short
    enough to fill, else the point is NaN) or its limb's root on the torso is NaN (then it is
    NaN too: a limb's depth is measured from its root's), BONE_ADJUSTED where the ray missed
    its bone sphere, AMBIGUOUS where the two depth roots were too close to tell apart.
    ``meta`` holds a small report (method, bones lengthened, ambiguities, refinement cost,
    focal length, seconds).
    """
    t0 = time.perf_counter()
    if not (np.isfinite(height) and 0.5 < height < 2.6):
        raise ReconstructionError(f"the actor's height must be in metres (0.5-2.6), got {height!r}")
    if tracks.n_frames == 0:
        raise ReconstructionError("the tracks hold no frames")
    observed = observed_mask(tracks)
    xy, gap = fill_gaps(tracks.xy, observed)
    weight = np.where(observed, np.clip(tracks.confidence, 1e-3, 1.0), 0.0)
    n = tracks.n_frames
    flags = np.zeros((n, N_JOINTS), dtype=np.uint8)
    meta: dict[str, object] = {"method": options.method}
    out_camera = camera
    if options.method == "paper":
        res = reconstruct_paper(xy, camera, height, progress=progress, cancel=cancel)
        pc, lengths = res.points_camera, res.bone_lengths
        flags |= res.flags
        meta.update({"bones_lengthened": res.lengthened, "ambiguities": res.ambiguities})
    else:
        settings = RobustSettings(
            refine=options.refine,
            refine_focal=options.refine_focal,
            refine_settings=options.refine_settings,
            torso_settings=_with_up(options.torso_settings, options.pitch_deg, options.roll_deg),
            surface_passes=1 if options.surface_correction else 0,
            torso_refit=options.torso_refit,
        )
        rob = reconstruct_robust(
            xy,
            weight,
            camera,
            height,
            tracks.fps,
            settings,
            progress=progress,
            cancel=cancel,
            area=tracks.tracked_area(),
        )
        pc, lengths = rob.points_camera, rob.bone_lengths
        flags[rob.missed] |= np.uint8(PointFlag.BONE_ADJUSTED)
        flags[rob.ambiguous] |= np.uint8(PointFlag.AMBIGUOUS)
        meta.update(rob.report)
        meta["camera_pitch_deg"] = settings.torso_settings.facing.pitch_deg
        meta["camera_roll_deg"] = settings.torso_settings.facing.roll_deg
        meta.update(
            {"bones_lengthened": int(rob.missed.sum()), "ambiguities": int(rob.ambiguous.sum())}
        )
        if options.refine_focal:
            out_camera = Camera(
                f=rob.f,
                cx=camera.cx,
                cy=camera.cy,
                R=camera.R,
                t=camera.t,
                width=camera.width,
                height=camera.height,
                kappa1=camera.kappa1,
                method=f"{camera.method}+refined",
                rms_px=camera.rms_px,
            )
    xyz = camera.to_world(pc)
    if options.method != "paper":
        # A skeleton, not a cloud of points: every bone exactly its length in every frame,
        # so the BVH (one length per bone) reproduces these points by its own kinematics.
        xyz = rigid_bones(xyz, lengths)
    lost = ~observed
    flags[lost] |= np.uint8(PointFlag.MISSING)
    short = lost & (gap <= options.max_gap_frames)
    if options.method != "paper":
        # a torso joint lies on the rigid torso, known wherever four other torso blocks are
        torso = list(TORSO_JOINTS)
        seen = observed[:, torso].sum(axis=1)
        short[:, torso] |= lost[:, torso] & ((seen[:, None] - observed[:, torso]) >= 4)
    flags[short] |= np.uint8(PointFlag.INTERPOLATED)
    xyz[lost & ~short] = np.nan
    if options.method != "paper":
        _drop_orphans(xyz, flags)
    never = ~observed.any(axis=0)
    if never.any():
        meta["never_tracked"] = [JOINTS[j] for j in np.flatnonzero(never)]
    meta["seconds"] = time.perf_counter() - t0
    log.info("reconstruction (%s): %d frames in %.2f s", options.method, n, meta["seconds"])
    report(progress, 1, 1, "reconstruction: done")
    # the tracks' 2D confidence, 0.3 where filled, halved per doubt flag, 0 where unknown
    confidence = point_confidence(flags, np.all(np.isfinite(xyz), axis=-1), tracks.confidence)
    points = Points3D(tracks.frames, xyz, flags, lengths, out_camera, tracks.fps, meta, confidence)
    if options.method != "paper" and options.level:
        points = level(points)  # the floor's normal as +Y (tbha_core.level)
    return points
