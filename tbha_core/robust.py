"""The robust reconstruction (ours): the paper's ray–sphere inside a whole-clip method.

1. The torso's model and its pose in every frame (:mod:`tbha_core.torso`), the mirror
   ambiguity of its nearly flat blocks resolved over the clip
   (:mod:`tbha_core.torso_ambiguity`); fitted again after the first pass where the limbs
   carried the shoulder and hip-joint blocks far off the rigid model (:func:`refit_torso`).
2. The actor's bone lengths from the clip (:mod:`tbha_core.bones`), scaled to the user's
   height.
3. Limbs by ray–sphere with both roots kept, the ambiguity resolved over the clip by dynamic
   programming (:mod:`tbha_core.ambiguity`).
4. All frames refined together by sparse least squares (:mod:`tbha_core.refine`), optionally
   with the focal length.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from tbha_core.ambiguity import AreaEvidence, resolve_limbs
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
from tbha_core.refine import RefineSettings, refine_clip, unseen_runs
from tbha_core.skeleton import INDEX, N_JOINTS, PARENT
from tbha_core.surface import BLOCK_SIDE, block_offsets, joint_pixels, seen_offsets
from tbha_core.torso import (
    TORSO_JOINTS,
    TorsoFit,
    TorsoSettings,
    fit_torso,
    fixed_block_offsets,
    torso_groups,
)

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

    torso_refit, ride_agree_m, ride_far_m, ride_share, ride_max_nfev, ride_rms_ratio: after
    the first pass (with ``surface_passes``), fit the torso again with the shoulder and
    hip-joint blocks placed on the first pass's limbs (:func:`refit_torso`).

    dp_area: the weight of the tracked blocks' areas in the depth programme
    (:class:`tbha_core.ambiguity.AreaEvidence`); 0 leaves them out.

    unseen_elbow_frames: an elbow unseen for this many frames or more has its arm's reach
    held near a bent elbow's in the refinement (:class:`tbha_core.refine.RefineSettings`).

    shin_from_thigh: the shin's floor is the thigh's clip estimate over its prior, within
    these bounds (None: ``prior_floor``). The shin's bounds cannot show its length: its parent
    (the knee) is placed at its ray's closest approach to the hip joint, and a camera above
    the feet sees an upright shin at 15-25° to its rays, so that even from the true joints
    and camera the bounds' 92nd percentile is 0.81-0.98 of the shin (0.91 on frontal jumping
    jacks, 0.81 from 20° above), while the thigh's, from the torso's hip joints, reach
    0.99-1.00. People's shins are in proportion to their thighs, so the thigh sets the shin.
    Measured: suite 47.5 -> 44.2 mm, held-out 71.2 -> 69.5 (the prior's shin as the floor:
    45.0 and 69.4; the floor of 0.95 left the shins 0.93 of the truth on most clips).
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
    dp_area: float = 20.0
    unseen_elbow_frames: int = 30
    shin_from_thigh: tuple[float, float] | None = (0.9, 1.1)
    surface_passes: int = 0
    refine_first_pass: bool = False
    torso_refit: bool = True
    ride_agree_m: float = 0.03
    ride_far_m: float = 0.04
    ride_share: float = 0.1
    ride_max_nfev: int = 10
    ride_rms_ratio: float = 1.3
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
    area: np.ndarray | None = None,
) -> RobustResult:
    """Reconstruct from gap-filled image points ``xy`` (F, 16, 2) px.

    weight (F, 16): the tracker's confidence where observed, 0 where the point was filled in.
    area (F, 16): the tracked blocks' areas in pixels (NaN where not tracked), or None.
    With ``settings.surface_passes`` > 0, the blocks' offsets from the joint centres are
    predicted from the result (:mod:`tbha_core.surface`), the image points moved onto the
    joints, and the reconstruction run again, that many times.
    """
    uv = np.array(xy, dtype=float)
    ride_share = float("nan")
    evidence = (
        AreaEvidence(np.asarray(area, dtype=float), height, camera.f, settings.dp_area)
        if area is not None and settings.dp_area > 0
        else None
    )
    report(progress, 0, 4, "reconstruction: torso model and pose")
    # the torso's blocks are modelled by the torso fit itself and the surface passes move only
    # the limbs' and the head's; the torso is fitted again only where its limbs carried the
    # shoulder and hip-joint blocks off the rigid model
    fit = fit_torso(xy, weight, camera, prior_groups(height), fps, settings.torso_settings, height)
    check(cancel)

    def once(uv: np.ndarray, fit: TorsoFit, refine: bool) -> RobustResult:
        return _reconstruct_once(
            uv,
            weight,
            camera,
            height,
            fps,
            settings,
            fit,
            refine,
            progress=progress,
            cancel=cancel,
            area=evidence,
        )

    for _ in range(settings.surface_passes):
        first = once(uv, fit, settings.refine_first_pass)
        if settings.torso_refit:
            fit, ride_share = refit_torso(
                fit, first.points_camera, xy, weight, height, fps, camera, settings
            )
        offsets = seen_offsets(first.points_camera, height, BLOCK_SIDE * height)
        uv = joint_pixels(xy, first.points_camera, offsets, camera)
    res = once(uv, fit, True)
    res.report["surface_passes"] = settings.surface_passes
    res.report["torso_ride_share"] = ride_share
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
    area: AreaEvidence | None = None,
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
    groups = np.maximum(groups, _floors(settings, observed, groups / prior) * prior)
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
        area=area,
        up=fit.up,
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
            reach=unseen_runs(observed, settings.unseen_elbow_frames),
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


#: The torso blocks sewn on a limb (they turn round their joint with the upper arm or the
#: thigh), each with the limb's next joint.
RIDERS: tuple[tuple[str, str], ...] = (
    ("r_shoulder", "r_elbow"),
    ("l_shoulder", "l_elbow"),
    ("r_hip", "r_knee"),
    ("l_hip", "l_knee"),
)


def refit_torso(
    fit: TorsoFit,
    points: np.ndarray,
    xy: np.ndarray,
    weight: np.ndarray,
    height: float,
    fps: float,
    camera: Camera,
    settings: RobustSettings,
) -> tuple[TorsoFit, float]:
    """The torso fitted again with the shoulder and hip-joint blocks where a first
    reconstruction ``points`` (F, 16, 3, camera frame) puts them; and the share of frames
    in which one of them rode far off the rigid model.

    Those four blocks sit on the upper arms and thighs and turn round their joints with
    them: a thigh lifted to a squat's horizontal takes its block 30-50 px up at 720p, arms
    held forward take the shoulders' 12-16 px. The rigid model reads them as a trunk
    leaning less and standing farther (a squat filmed from 20° above came out 0.9 m too
    far, its hip joints 15 cm behind the pelvis). Here each block's offset from its joint
    is predicted from the first reconstruction's limb (:func:`block_offsets`), where the
    limb's two depth roots agree on it within ``ride_agree_m`` (an arm raised sideways or
    forwards puts it differently; then the model's own offset stays). Unless a block rides
    farther than ``ride_far_m`` from the model's offset in ``ride_share`` of the frames,
    the first fit is kept: its offsets are as good there, and a refit only perturbs the
    limbs' root choices downstream. A refit whose blocks sit more than ``ride_rms_ratio``
    times farther (RMS) from the torso than the first fit's is rejected too: the image does
    not show the riding the first pass predicts (on projected truth whose blocks stay in
    front of their joints, 1.4-2.9 times; on rendered clips where they ride, 0.6-1.2).
    """
    off = block_offsets(points, height, tuple(b for b, _ in RIDERS))  # camera frame
    other = np.array(points, dtype=float)
    for block, child in RIDERS:  # the child's other root on its ray
        c, b = INDEX[child], INDEX[block]
        t = np.linalg.norm(points[:, c], axis=-1, keepdims=True)
        ray = points[:, c] / np.maximum(t, 1e-9)
        other[:, c] = (2.0 * np.sum(ray * points[:, b], axis=-1, keepdims=True) - t) * ray
    off_other = block_offsets(other, height, tuple(b for b, _ in RIDERS))
    model_off = np.einsum("fba,fjb->fja", fit.R, off)  # into the torso's model frame
    riders = np.isin(np.arange(N_JOINTS), [INDEX[b] for b, _ in RIDERS])
    sure = np.linalg.norm(off_other - off, axis=-1) <= settings.ride_agree_m
    model_off[~(sure & riders[None, :])] = np.nan
    fixed = fixed_block_offsets(settings.torso_settings, height)
    moved = np.linalg.norm(np.nan_to_num(model_off - fixed), axis=-1)
    share = float(np.mean(np.any(moved > settings.ride_far_m, axis=1)))
    if share < settings.ride_share:
        return fit, share
    refit = fit_torso(
        xy,
        weight,
        camera,
        prior_groups(height),
        fps,
        dataclasses.replace(settings.torso_settings, max_nfev=settings.ride_max_nfev),
        height,
        offsets=model_off,
        start=fit,
    )
    if refit.rms_px > settings.ride_rms_ratio * fit.rms_px:
        log.info(
            "torso refit rejected: blocks %.2f px off the refitted torso against %.2f",
            refit.rms_px,
            fit.rms_px,
        )
        return fit, share
    log.info(
        "torso refitted: a shoulder or hip-joint block rode off in %.0f%% of frames", 100 * share
    )
    return refit, share


def _floors(
    settings: RobustSettings, observed: np.ndarray, ratio: np.ndarray | None = None
) -> np.ndarray:
    """(N_BONE_GROUPS,) the smallest length of each bone group, as a fraction of the prior;
    ``observed`` (F, 16) bool, the joints' 2D points tracked; ``ratio`` (N_BONE_GROUPS,) the
    clip's estimates over the prior, whose thigh sets the shin's floor
    (``RobustSettings.shin_from_thigh``)."""
    out = np.full(len(BONE_GROUP_NAMES), settings.prior_floor)
    seen_whole = np.zeros(len(BONE_GROUP_NAMES), dtype=np.int64)
    for j in range(N_JOINTS):
        if PARENT[j] >= 0:
            seen_whole[BONE_GROUP[j]] += int(np.sum(observed[:, j] & observed[:, PARENT[j]]))
    for g, name in enumerate(BONE_GROUP_NAMES):
        if name in ("upper arm", "forearm") and seen_whole[g] >= settings.arm_min_samples:
            out[g] = settings.arm_prior_floor
    if ratio is not None and settings.shin_from_thigh is not None:
        thigh, shin = BONE_GROUP_NAMES.index("thigh"), BONE_GROUP_NAMES.index("shin")
        lo, hi = settings.shin_from_thigh
        out[shin] = float(np.clip(max(ratio[thigh], out[thigh]), lo, hi))
    return out


def xy_observed(xy: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Image points with the filled-in ones set to NaN."""
    out = np.array(xy, dtype=float)
    out[~observed] = np.nan
    return out
