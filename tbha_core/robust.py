"""The robust reconstruction (ours): the paper's ray–sphere inside a whole-clip method.

1. The torso's model and its pose in every frame (:mod:`tbha_core.torso`), the mirror
   ambiguity of its nearly flat blocks resolved over the clip
   (:mod:`tbha_core.torso_ambiguity`); fitted once, since the surface passes move only the
   limbs' and the head's image points.
2. The actor's bone lengths from the clip (:mod:`tbha_core.bones`), scaled to the user's
   height.
3. Limbs by ray–sphere with both roots kept, the ambiguity resolved over the clip by dynamic
   programming (:mod:`tbha_core.ambiguity`).
4. All frames refined together by sparse least squares (:mod:`tbha_core.refine`), optionally
   with the focal length.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from tbha_core.ambiguity import resolve_limbs
from tbha_core.bones import (
    BONE_GROUP,
    BONE_GROUP_NAMES,
    estimate_limb_lengths,
    joint_lengths,
    prior_groups,
    span,
)
from tbha_core.camera import Camera
from tbha_core.progress import CancelToken, Progress, check, report
from tbha_core.refine import RefineSettings, refine_clip
from tbha_core.skeleton import N_JOINTS, PARENT
from tbha_core.surface import block_offsets, joint_pixels
from tbha_core.torso import TORSO_JOINTS, TorsoFit, TorsoSettings, fit_torso, torso_groups

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class RobustSettings:
    """Settings of the robust method (see :class:`tbha_core.reconstruction.ReconstructOptions`).

    prior_floor, arm_prior_floor: the shortest a bone read from the clip may be, as a
    fraction of the prior. A bone's clip estimate is a high percentile of lower bounds
    (:func:`tbha_core.bones.estimate_limb_lengths`), reached only when the bone lies across
    the view. The legs, the trunk and the head stay near upright, seen from a camera a
    little above or below them, so their bounds fall short of their lengths (a jumping
    jack's shin reads 0.83-0.93 of its length) and the floor stays near the prior. Arms
    swing and rise across the view, so their bounds reach their lengths (within 3 % on
    rendered clips), and people's arms differ from the prior: a CMU actor's forearm is
    0.76 of it, the boxer's upper arm 0.79. There the floor only guards against nonsense,
    once the arm's bone is seen whole (both its blocks) in ``arm_min_samples`` frames, left
    and right counted together; a few glimpses of a mostly hidden elbow (a boxer's guard)
    read short, and then the bone keeps the legs' floor.
    """

    refine: bool = True
    refine_focal: bool = False
    passes: int = 1
    length_percentile: float = 92.0
    prior_floor: float = 0.95
    arm_prior_floor: float = 0.8
    arm_min_samples: int = 60
    dp_accel_ms2: tuple[float, float] = (30.0, 60.0)
    dp_sigma_limit: float = 0.02
    dp_posture: float = 2.0
    dp_balance: float = 2.0
    dp_length_scale: float = 0.98
    surface_passes: int = 0
    refine_first_pass: bool = False
    refine_settings: RefineSettings = field(default_factory=RefineSettings)
    torso_settings: TorsoSettings = field(default_factory=TorsoSettings)


@dataclass(frozen=True, slots=True)
class RobustResult:
    """Camera-frame joints (F, 16, 3), per-joint bone lengths (16,), focal length, masks
    (F, 16) of rays that missed their bone sphere and of ambiguous roots, and a report."""

    points_camera: np.ndarray
    bone_lengths: np.ndarray
    f: float
    missed: np.ndarray
    ambiguous: np.ndarray
    report: dict[str, object]


def reconstruct_robust(
    xy: np.ndarray,
    weight: np.ndarray,
    camera: Camera,
    height: float,
    fps: float,
    settings: RobustSettings = RobustSettings(),
    *,
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
) -> RobustResult:
    """Reconstruct from gap-filled image points ``xy`` (F, 16, 2) px.

    weight (F, 16): the tracker's confidence where observed, 0 where the point was filled in.
    With ``settings.surface_passes`` > 0, the blocks' offsets from the joint centres are
    predicted from the result (:mod:`tbha_core.surface`), the image points moved onto the
    joints, and the reconstruction run again, that many times.
    """
    uv = np.array(xy, dtype=float)
    report(progress, 0, 4, "reconstruction: torso model and pose")
    # the torso's blocks are modelled by the torso fit itself and the surface passes move only
    # the limbs' and the head's, so the torso is fitted once
    fit = fit_torso(xy, weight, camera, prior_groups(height), fps, settings.torso_settings, height)
    check(cancel)
    for _ in range(settings.surface_passes):
        first = _reconstruct_once(
            uv,
            weight,
            camera,
            height,
            fps,
            settings,
            fit,
            settings.refine_first_pass,
            progress=progress,
            cancel=cancel,
        )
        offsets = block_offsets(first.points_camera, height)
        uv = joint_pixels(xy, first.points_camera, offsets, camera)
    res = _reconstruct_once(
        uv, weight, camera, height, fps, settings, fit, True, progress=progress, cancel=cancel
    )
    res.report["surface_passes"] = settings.surface_passes
    report(progress, 4, 4, "reconstruction: done")
    return res


def _reconstruct_once(
    xy: np.ndarray,
    weight: np.ndarray,
    camera: Camera,
    height: float,
    fps: float,
    settings: RobustSettings,
    fit: TorsoFit,
    refine: bool,
    *,
    progress: Progress | None,
    cancel: CancelToken | None,
) -> RobustResult:
    observed = weight > 0
    prior = prior_groups(height)
    span0 = span(prior)
    rays = camera.rays(xy)
    groups, rigid = torso_groups(fit.model, prior)
    torso = fit.points
    check(cancel)
    report(progress, 1, 4, "reconstruction: bone lengths")
    groups = estimate_limb_lengths(
        rays, torso, observed, groups, percentile=settings.length_percentile
    )
    groups = np.maximum(groups, _floors(settings, observed) * prior)
    k = span0 / span(groups)
    groups *= k
    rigid *= k
    torso = torso * k  # scaling about the camera centre keeps every pixel
    check(cancel)
    report(progress, 2, 4, "reconstruction: depth ambiguity")
    pts, missed, ambiguous = resolve_limbs(
        rays,
        torso,
        joint_lengths(groups) * settings.dp_length_scale,
        fps=fps,
        accel_ms2=settings.dp_accel_ms2,
        sigma_limit=settings.dp_sigma_limit,
        posture_weight=settings.dp_posture,
        balance_weight=settings.dp_balance,
    )
    f = camera.f
    rep: dict[str, object] = {
        "bone_lengths_initial": {str(i): float(v) for i, v in enumerate(groups)},
        "rays_missed_initial": int(missed.sum()),
        "focal_px": f,
    }
    # the refinement fits joints, so the torso's block pixels move onto the torso's joints
    uv_joints = np.array(xy, dtype=float)
    tj = list(TORSO_JOINTS)
    uv_joints[:, tj] += camera.project_camera(fit.points[:, tj]) - camera.project_camera(
        fit.blocks[:, tj]
    )
    for pass_no in range(settings.passes if (settings.refine and refine) else 0):
        check(cancel)
        report(progress, 3, 4, f"reconstruction: refinement {pass_no + 1}")
        res = refine_clip(
            pts,
            xy_observed(uv_joints, observed),
            weight,
            f=f,
            cx=camera.cx,
            cy=camera.cy,
            fps=fps,
            groups0=groups,
            rigid0=rigid,
            span0=span0,
            refine_focal=settings.refine_focal,
            settings=settings.refine_settings,
        )
        pts, groups, rigid, f = res.points, res.groups, res.rigid, res.f
        rep.update(
            {
                "refinement_cost": res.cost,
                "refinement_initial_cost": res.initial_cost,
                "refinement_seconds": res.seconds,
                "refinement_evaluations": res.nfev,
                "reprojection_rms_px": res.rms_px,
                "focal_px": f,
            }
        )
    return RobustResult(pts, joint_lengths(groups), f, missed, ambiguous, rep)


def _floors(settings: RobustSettings, observed: np.ndarray) -> np.ndarray:
    """(N_BONE_GROUPS,) the smallest length of each bone group, as a fraction of the prior;
    ``observed`` (F, 16) bool, the joints' 2D points tracked."""
    out = np.full(len(BONE_GROUP_NAMES), settings.prior_floor)
    seen_whole = np.zeros(len(BONE_GROUP_NAMES), dtype=np.int64)
    for j in range(N_JOINTS):
        if PARENT[j] >= 0:
            seen_whole[BONE_GROUP[j]] += int(np.sum(observed[:, j] & observed[:, PARENT[j]]))
    for g, name in enumerate(BONE_GROUP_NAMES):
        if name in ("upper arm", "forearm") and seen_whole[g] >= settings.arm_min_samples:
            out[g] = settings.arm_prior_floor
    return out


def xy_observed(xy: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Image points with the filled-in ones set to NaN."""
    out = np.array(xy, dtype=float)
    out[~observed] = np.nan
    return out
