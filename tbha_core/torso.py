"""The torso: a rigid model fitted to the whole clip and its pose in every frame (ours).

The paper tracks the key triangle from frame to frame by its side lengths alone; seen almost
frontally that triangle has two exact solutions tilted either way (method.md §9), and its
first frame comes from anthropometric tables that measure the body's outside, not its joint
centres. Here the whole torso (hip, chest, neck, shoulders, hip joints) is one rigid,
left-right symmetric model whose nine dimensions are fitted to the clip together with the
torso's pose in every frame (bundle adjustment by ``least_squares`` with ``jac_sparsity``),
starting from the poses :mod:`tbha_core.torso_ambiguity` chooses over the clip. The whole-clip
refinement lets the torso bend afterwards.

One camera cannot tell a torso's proportions from its tilt: a shorter spine looks like a
longer one leaning toward the camera, a narrower chest like a wider one turned away, and a
torso tilted the same way in every frame like one of other proportions. Measured on
projected truth with exact blocks, the fit left free drifted 6° away from upright (28° with
the blocks a few centimetres off the model's depths): the blocks' own small misfits choose
the tilt. So the model's proportions start from the image of the most upright frames and stay
near them, the lean from the world's up has a firm (soft-L1) prior, and the shoulder and
hip-joint blocks, which ride on the upper arms and thighs, count mostly across the trunk.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from tbha_core.bones import BONE_GROUP, joint_lengths
from tbha_core.camera import Camera
from tbha_core.lsq import data_only_loss, whitened_least_squares
from tbha_core.skeleton import INDEX, N_JOINTS, PARENT, rest_pose
from tbha_core.torso_ambiguity import (
    FacingSettings,
    TorsoPath,
    choose_path,
    fill_poses,
    mirror_poses,
)
from tbha_core.torso_problem import TorsoProblem, level_sight, planted_weight, sight_weight

log = logging.getLogger(__name__)

TORSO_JOINTS: tuple[int, ...] = tuple(
    INDEX[n] for n in ("hip", "chest", "neck", "r_shoulder", "l_shoulder", "r_hip", "l_hip")
)


def torso_model(groups: np.ndarray) -> np.ndarray:
    """Torso joint positions (16, 3), hip at the origin, rest-pose directions, given lengths.

    Joints outside :data:`TORSO_JOINTS` are NaN. World axes: Y up, +X the actor's left,
    facing +Z.
    """
    rest = rest_pose(1.0)
    lengths = joint_lengths(groups)
    out = np.full((N_JOINTS, 3), np.nan)
    out[INDEX["hip"]] = 0.0
    for j in TORSO_JOINTS[1:]:  # parents come first
        p = PARENT[j]
        d = rest[j] - rest[p]
        out[j] = out[p] + lengths[j] * d / np.linalg.norm(d)
    return out


# The left-right symmetric model's dimensions (metres), actor frame (Y up, +X left, facing
# +Z): hip (0, 0, 0); chest (0, spine, chest_z); neck (0, neck_y, neck_z); shoulders
# (±shoulder_x, shoulder_y, shoulder_z); hip joints (±hip_x, -hip_drop, hip_z). Seen from
# the front the torso's few centimetres of depth barely show, so a prior
# (``sigma_forward_m``) holds them near the plane unless the turning torso tells otherwise.
_DIMS = (
    "spine",
    "neck_y",
    "shoulder_x",
    "shoulder_y",
    "hip_x",
    "hip_drop",
    "chest_z",
    "neck_z",
    "shoulder_z",
    "hip_z",
)
#: The forward (depth) dimensions, which only a soft prior holds near the plane.
_FORWARD = (6, 7, 8, 9)


def model_from_dims(dims: np.ndarray) -> np.ndarray:
    """Torso model (16, 3) from the dimensions (non-torso joints NaN); missing forward
    dimensions are 0 (a planar torso)."""
    d = np.zeros(len(_DIMS))
    d[: len(dims)] = dims
    spine, ny, sx, sy, hx, hd, cz, nz, sz, hz = d
    out = np.full((N_JOINTS, 3), np.nan)
    out[INDEX["hip"]] = 0.0
    out[INDEX["chest"]] = (0.0, spine, cz)
    out[INDEX["neck"]] = (0.0, ny, nz)
    out[INDEX["r_shoulder"]] = (-sx, sy, sz)
    out[INDEX["l_shoulder"]] = (sx, sy, sz)
    out[INDEX["r_hip"]] = (-hx, -hd, hz)
    out[INDEX["l_hip"]] = (hx, -hd, hz)
    return out


def _all_dims(model: np.ndarray) -> np.ndarray:
    """All of :data:`_DIMS` of a symmetric model (the inverse of :func:`model_from_dims`)."""
    m = model
    forward = [m[INDEX[j], 2] for j in ("chest", "neck", "l_shoulder", "l_hip")]
    return np.concatenate([dims_from_model(m), forward])


def dims_from_model(model: np.ndarray) -> np.ndarray:
    """Inverse of :func:`model_from_dims` (mirror sides averaged, depth dropped)."""
    m = model
    return np.array(
        [
            m[INDEX["chest"], 1],
            m[INDEX["neck"], 1],
            (m[INDEX["l_shoulder"], 0] - m[INDEX["r_shoulder"], 0]) / 2,
            (m[INDEX["l_shoulder"], 1] + m[INDEX["r_shoulder"], 1]) / 2,
            (m[INDEX["l_hip"], 0] - m[INDEX["r_hip"], 0]) / 2,
            -(m[INDEX["l_hip"], 1] + m[INDEX["r_hip"], 1]) / 2,
        ]
    )


@dataclass(frozen=True, slots=True)
class TorsoFit:
    """The fitted torso.

    model:   (16, 3) actor-frame torso joints (others NaN), hip at the origin.
    points:  (F, 16, 3) camera-frame torso joints per frame (others NaN).
    R, t:    (F, 3, 3) model -> camera rotations, (F, 3) translations.
    rms_px:  reprojection RMS of the fit.
    up:      (3,) the world's up in the camera frame, as the fit found it.
    pitch_deg: the camera's pitch that up implies (down positive).
    blocks:  (F, 16, 3) camera-frame torso blocks as the model places them (others NaN).
    cost:    the fit's final least-squares cost (NaN where not fitted).
    """

    model: np.ndarray
    points: np.ndarray
    R: np.ndarray
    t: np.ndarray
    rms_px: float
    up: np.ndarray
    pitch_deg: float
    blocks: np.ndarray
    cost: float = float("nan")


@dataclass(frozen=True, slots=True)
class TorsoSettings:
    """Standard deviations of the torso fit's residuals.

    sigma_px:     reprojection, pixels.
    block_scale:  per torso joint (order of :data:`TORSO_JOINTS`), how much looser its block
                  fits across the trunk, and ``block_scale_up`` along it: the shoulder and
                  hip-joint blocks sit on the upper arm and the thigh and ride up and down
                  with them (a thigh lifted in a march takes its block 15 cm up), the others
                  sit on the trunk.
    block_depth:  per torso joint, how far (fraction of stature) its block sits in front of
                  the joint centre, on the body's surface: the trunk's half-depth at the
                  pelvis, chest and neck, the upper arm's and thigh's radius at the shoulders
                  and hip joints. The blocks turn with the trunk, so a bow or a turn moves
                  them off the joints' lines; the fit places the joints behind them.
    sigma_forward_m: the model's forward (depth) dimensions of chest, neck and shoulders,
                  held near the plane (seen from the front they barely show, and a
                  centimetre of them trades against the torso's tilt);
    sigma_hip_forward_m: the hip joints', freer: people (and motion-capture skeletons) put
                  the hip joints a few centimetres in front of the pelvis centre or behind
                  it, and a walk toward the camera shows it (CMU walk: 62 -> 58 mm).
    sigma_dims_rel: the model's other dimensions against those read off the upright frames,
                  as a fraction of the spine.
    facing:       the costs of the pose's lean and facing (:mod:`tbha_core.torso_ambiguity`);
                  the facing cost is also the fit's prior.
    lean_sigma:   the fit's prior on the lean from the world's up (sine; forwards,
                  backwards, sideways), soft-L1: a constant tilt of every frame is all but
                  invisible to one camera (it trades against the torso's proportions), a
                  real bow is not.
    rot_accel:    typical angular acceleration, rad/s²; lin_accel: linear, m/s².
    sight_accel:  the pelvis's typical level acceleration along the line of sight, m/s²
                  (soft-L1; 0: no such prior). Along the line of sight one camera sees the
                  torso's distance only by its image size, which a squat's riding blocks
                  and forward lean shrink: a squat filmed from 20° above stood 0.9 m too far
                  at the bottom, and every bone read from the clip came out long. People
                  seldom move their pelvis toward or away from the camera in a sustained
                  way; when they do, they walk (little acceleration) or jump, and a jump
                  shows in the image as the pelvis's vertical acceleration:
    sight_hop_share: that share of the pelvis's vertical acceleration in the image (the
                  largest within a quarter of a second either side) replaces
                  ``sight_accel`` where it is larger, so that a forward jump may push off.
    planted_sigma: the pelvis's typical level speed along the line of sight, m/s, while
                  both feet stand still in the image (soft-L1; 0: no such prior). The
                  acceleration's prior lets a squat's distance swing slowly: a rendered
                  squat's pelvis stood 0.9 m nearer upright than at the bottom in the first
                  fit (truth: 5 cm), the torso leant back to make its held spine fit, and
                  the knees bent forward.
                  Standing on both feet, the pelvis moves a few centimetres along the line of
                  sight at most (the rendered squats: 0.06 m/s at most, 0.03 at the median).
    planted_speed: a foot stands still while its block moves less than this many
                  hip-to-neck lengths a second in the image.
    mirror_frames: the fit is run from the chosen path's poses and from their mirror images
                  (:func:`tbha_core.torso_ambiguity.mirror_poses`), on every k-th frame so
                  that at most this many are judged, and the branch whose fit ends at the
                  lower cost is kept (0: the chosen path alone). The path is chosen before
                  the model's proportions are fitted, and there the two branches fit alike.
    whitened:     with the analytic Jacobian, the fit runs in whitened variables
                  (:func:`tbha_core.lsq.whitened_least_squares`; False: ``least_squares``'
                  own column scaling): a minute's torso fits took 3.6 s instead of 6.6.
    """

    sigma_px: float = 1.0
    block_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    block_scale_up: tuple[float, ...] = (1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0)
    sigma_forward_m: float = 0.001
    block_depth: tuple[float, ...] = (0.055, 0.055, 0.035, 0.028, 0.028, 0.045, 0.045)
    sigma_dims_rel: float = 0.1
    facing: FacingSettings = field(default_factory=FacingSettings)
    lean_sigma: tuple[float, float, float] = (0.1, 0.05, 0.1)
    sigma_hip_forward_m: float = 0.01
    rot_accel: float = 30.0
    lin_accel: float = 4.0
    sight_accel: float = 0.5
    sight_hop_share: float = 0.5
    planted_sigma: float = 0.05
    planted_speed: float = 0.3
    mirror_frames: int = 120
    max_nfev: int = 30
    jacobian: str = "analytic"
    whitened: bool = True


def fixed_block_offsets(settings: TorsoSettings, height: float) -> np.ndarray:
    """(16, 3) the model's own block-minus-joint vectors (model frame, +Z forward): each torso
    block ``block_depth`` of stature in front of its joint; zero elsewhere."""
    out = np.zeros((N_JOINTS, 3))
    out[list(TORSO_JOINTS), 2] = np.asarray(settings.block_depth, dtype=float) * height
    return out


def fit_torso(
    xy: np.ndarray,
    weight: np.ndarray,
    camera: Camera,
    groups: np.ndarray,
    fps: float,
    settings: TorsoSettings = TorsoSettings(),
    height: float = 1.75,
    *,
    offsets: np.ndarray | None = None,
    start: TorsoFit | None = None,
) -> TorsoFit:
    """Fit the symmetric torso model and every frame's pose to the clip.

    xy (F, 16, 2) gap-filled px; weight (F, 16) > 0 where observed; groups: the bone-length
    prior, whose spine sets the model's scale (held: one camera cannot see the scale).

    The model starts from the image of the upright frames (:func:`dims_from_image`), the poses
    from the mirror-ambiguity choice of :mod:`tbha_core.torso_ambiguity` or from their mirror
    images, whichever ends lower (``settings.mirror_frames``); the fit then moves
    the dimensions (within ``sigma_dims_rel`` of the spine) and every pose together, with the
    lean and facing priors, the pose changing smoothly from frame to frame.

    offsets (F, 16, 3): model-frame block-minus-joint vectors that replace the blocks' fixed
    depths (``block_depth``) where finite, e.g. a shoulder block carried round by its upper
    arm. start: a previous fit whose dimensions, poses and up the fit starts from instead.
    """
    s = settings
    n = xy.shape[0]
    idx = list(TORSO_JOINTS)
    k = len(idx)
    prior6 = dims_from_model(torso_model(groups))
    dims_prior = np.concatenate([prior6, np.zeros(len(_FORWARD))])
    upright = upright_frames(xy, weight)
    dims_img = np.concatenate([dims_from_image(xy, upright, prior6), np.zeros(len(_FORWARD))])
    blocks0 = fixed_block_offsets(s, height)[idx]
    blocks = np.broadcast_to(blocks0, (n, k, 3)).copy()
    if offsets is not None:
        given = np.all(np.isfinite(offsets[:, idx]), axis=-1)
        blocks[given] = offsets[:, idx][given]
    uv = xy[:, idx]
    observed = (weight[:, idx] > 0) & np.all(np.isfinite(uv), axis=-1)
    # the poses' candidates from the trunk and shoulders alone where four of them are seen:
    # the hip-joint blocks ride on the thighs
    trunk = observed.copy()
    enough = trunk[:, :5].sum(axis=1) >= 4
    trunk[enough, 5:] = False
    if start is None:
        path = choose_path(uv, trunk, model_from_dims(dims_img)[idx] + blocks0, camera.K, s.facing)
        if s.mirror_frames > 0:
            return _either_branch(xy, weight, camera, groups, fps, s, height, path, dims_img)
        R_start, t_start, up = path.R, path.t, path.up
        dims_start = dims_img
    else:
        R_start, t_start, up = start.R, start.t, start.up
        dims_start = _all_dims(start.model)
    pitch = float(np.degrees(np.arcsin(np.clip(-up[2], -1.0, 1.0))))
    base = Rotation.from_matrix(R_start[0])
    rv0 = (Rotation.from_matrix(R_start) * base.inv()).as_rotvec()  # small rotations about frame 0
    w = np.where(np.all(np.isfinite(uv), axis=-1), np.sqrt(np.clip(weight[:, idx], 0, None)), 0.0)
    uv = np.nan_to_num(uv)
    sig_dims = np.concatenate(
        [
            np.full(5, s.sigma_dims_rel * dims_prior[0]),
            [s.sigma_forward_m] * 3 + [s.sigma_hip_forward_m],
        ]
    )
    # the model's small misfits pull its dimensions harder the longer the clip; the priors are
    # per-frame pseudo-observations so that their balance does not change with the length
    dims_weight = np.sqrt(max(n, 1) / DIMS_PRIOR_FRAMES)
    basis = np.stack([model_from_dims(d)[idx] for d in np.eye(len(_DIMS))], axis=-1)
    spine_m = float(np.linalg.norm(torso_model(groups)[INDEX["neck"]]))  # hip to neck
    prob = TorsoProblem(
        uv,
        blocks,
        w / (s.sigma_px * np.asarray(s.block_scale, dtype=float)),
        w / (s.sigma_px * np.asarray(s.block_scale_up, dtype=float)),
        (camera.f, camera.cx, camera.cy),
        basis,
        float(dims_prior[0]),
        dims_img[1:],
        sig_dims / dims_weight,
        base.as_matrix(),
        up,
        s.lean_sigma,
        s.facing.facing_margin,
        np.sqrt(observed[:, :3].sum(axis=1)),
        fps**2 / s.rot_accel,
        fps**2 / s.lin_accel,
        level_sight(t_start, up),
        sight_weight(xy, weight, fps, spine_m, s.sight_accel, s.sight_hop_share),
        planted_weight(xy, weight, fps, s.planted_sigma, s.planted_speed),
    )
    x0 = np.concatenate([dims_start[1:], np.column_stack([rv0, t_start]).ravel()])
    if s.jacobian not in ("analytic", "finite-difference"):
        raise ValueError(f"jacobian must be 'analytic' or 'finite-difference', got {s.jacobian!r}")
    loss = data_only_loss(prob.n_reproj, 3.0, "soft_l1")  # robust on the blocks, not the priors
    if s.jacobian == "analytic" and s.whitened:
        n_dims = x0.size - 6 * n  # the model's dimensions, then each frame's pose
        sol = whitened_least_squares(
            prob.residuals, prob.jacobian, x0, n_dims, loss=loss, max_nfev=s.max_nfev
        )
    else:
        jac_args: dict[str, object] = (
            {"jac": prob.jacobian}
            if s.jacobian == "analytic"
            else {"jac": "2-point", "jac_sparsity": prob.pattern(x0)}
        )
        sol = least_squares(
            prob.residuals,
            x0,
            method="trf",
            x_scale="jac",
            loss=loss,
            max_nfev=s.max_nfev,
            **jac_args,  # type: ignore[arg-type]
        )
    log.debug("torso fit: %s, %d evaluations, cost %.1f", sol.message, sol.nfev, sol.cost)
    dims, R, poses = prob.unpack(sol.x)
    model = model_from_dims(dims)
    pts = np.full((n, N_JOINTS, 3), np.nan)
    pts[:, idx] = np.einsum("fab,jb->fja", R, model[idx]) + poses[:, None, 3:]
    on_body = np.full((n, N_JOINTS, 3), np.nan)
    on_body[:, idx] = np.einsum("fab,fjb->fja", R, model[idx] + blocks) + poses[:, None, 3:]
    res = sol.fun[: prob.n_reproj].reshape(n, k, 2)
    used = w > 0
    unw = np.stack([prob.w_across, prob.w_up], axis=-1)
    rms = float(
        np.sqrt(np.mean(np.sum((res / np.where(used[..., None], unw, 1.0)) ** 2, -1)[used]))
    )
    log.info(
        "torso model fitted to %d frames: rms %.2f px, camera pitch %.1f deg, %s",
        n,
        rms,
        pitch,
        ", ".join(f"{nm}={v:.3f}" for nm, v in zip(_DIMS, dims, strict=True)),
    )
    return TorsoFit(model, pts, R, poses[:, 3:].copy(), rms, up, pitch, on_body, float(sol.cost))


#: The mirrored branch replaces the chosen one only where its cost is this much lower: from
#: either start the fit often ends at one and the same pose (a frontal actor's two costs
#: agreed to 5 digits), and a start other than the chosen path then changes only where the
#: full fit stops.
MIRROR_MARGIN = 0.01


def _either_branch(
    xy: np.ndarray,
    weight: np.ndarray,
    camera: Camera,
    groups: np.ndarray,
    fps: float,
    settings: TorsoSettings,
    height: float,
    path: TorsoPath,
    dims: np.ndarray,
) -> TorsoFit:
    """The fit from the chosen poses ``path`` or from their mirror images, whichever ends
    at the lower cost (by :data:`MIRROR_MARGIN`).

    The path is chosen with the model read off the image as if the actor faced the camera
    (:func:`dims_from_image`), and there both mirror images of a nearly flat torso fit
    alike; which one the clip's blocks agree with shows only once the model's proportions
    are fitted too. From the true blocks of a boxer turning 15-37° one way, the path took
    the other for most of the clip (facing 40° off at the median); the fit from its mirror
    images ends at a cost 1.6 % lower, 14.5° off.

    A clip longer than ``settings.mirror_frames`` is first judged on every k-th frame, so
    that no more are: only where the mirror images end lower there is the whole clip fitted
    from them too, and the lower of the two whole fits kept. Each whole fit starts from its
    branch's fit on those frames (its proportions, its poses interpolated between them).
    Measured before the fit was whitened, when every whole fit stopped at ``max_nfev`` short
    of its optimum: from there it ended nearer (98 rendered cases, tracked: 60.9 -> 59.6 mm).
    Whitened, a minute's whole fit ends by ``ftol`` in 22 evaluations.
    """
    n = xy.shape[0]
    step = max(1, -(-n // settings.mirror_frames))
    image_model = model_from_dims(dims)
    empty = np.empty(0)
    branches = (path.R, mirror_poses(path.R, path.t))

    def begin(model: np.ndarray, R: np.ndarray, t: np.ndarray) -> TorsoFit:
        # a fit's start: only its model, poses and up are read
        return TorsoFit(model, empty, R, t, float("nan"), path.up, 0.0, empty)

    def lower(a: TorsoFit, b: TorsoFit, frames: int) -> bool:
        log.info(
            "torso fit's branches on %d frames: cost %.1f as chosen, %.1f mirrored",
            frames,
            a.cost,
            b.cost,
        )
        return b.cost < (1.0 - MIRROR_MARGIN) * a.cost

    if step == 1:
        chosen, mirrored = (
            fit_torso(
                xy,
                weight,
                camera,
                groups,
                fps,
                settings,
                height,
                start=begin(image_model, R, path.t),
            )
            for R in branches
        )
        return mirrored if lower(chosen, mirrored, n) else chosen
    sub = slice(None, None, step)
    frames = np.arange(n)[sub]
    # a second or so between the frames judged is too coarse for the priors measured over a
    # fraction of a second (a hop's push, the feet standing still)
    judge = replace(settings, sight_accel=0.0, planted_sigma=0.0)
    a, b = (
        fit_torso(
            xy[sub],
            weight[sub],
            camera,
            groups,
            fps / step,
            judge,
            height,
            start=begin(image_model, R[sub], path.t[sub]),
        )
        for R in branches
    )

    def whole_from(few: TorsoFit) -> TorsoFit:  # the whole clip from the sampled frames' fit
        start = begin(few.model, *fill_poses(frames, few.R, few.t, n))
        return fit_torso(xy, weight, camera, groups, fps, settings, height, start=start)

    chosen = whole_from(a)
    if not lower(a, b, frames.size):
        return chosen
    mirrored = whole_from(b)
    return mirrored if lower(chosen, mirrored, n) else chosen


#: The dimensions' prior standard deviations hold for a clip of this many frames (3 s).
DIMS_PRIOR_FRAMES = 90

#: Percentage of frames (those with the longest spine in the image) the model is read from.
UPRIGHT_PERCENT = 30.0


def upright_frames(xy: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(F,) bool: the frames where the torso most likely stands upright and faces the camera.

    Of the frames with all seven torso blocks observed, those with the longest spine in the
    image (the top :data:`UPRIGHT_PERCENT`; a bow or a squat shortens it and moves the trunk's
    blocks, which sit in front of the joints, off their joints' line). Fewer than three such
    frames: none.
    """
    idx = list(TORSO_JOINTS)
    p = xy[:, idx]
    ok = np.all(weight[:, idx] > 0, axis=1) & np.all(np.isfinite(p), axis=(1, 2))
    out = np.zeros(xy.shape[0], dtype=bool)
    if ok.sum() < 3:
        return out
    spine_px = np.linalg.norm(p[:, 2] - p[:, 0], axis=-1)  # hip to neck
    chest_px = np.sum((p[:, 1] - p[:, 0]) * (p[:, 2] - p[:, 0]), axis=-1) / np.maximum(
        spine_px, 1e-9
    )
    ok &= chest_px > 1.0
    if ok.sum() < 3:
        return out
    out[ok] = spine_px[ok] >= np.percentile(spine_px[ok], 100.0 - UPRIGHT_PERCENT)
    return out if out.sum() >= 3 else np.zeros_like(out)


def dims_from_image(xy: np.ndarray, upright: np.ndarray, prior_dims: np.ndarray) -> np.ndarray:
    """Model dimensions read off the image in the ``upright`` frames (F,) bool, assuming the
    torso stands upright and faces the camera there.

    The blocks are measured along the torso's image axes (up: hip to neck; left: across) in
    units of the hip-to-chest distance, which a lean toward the camera shortens as much as
    every other height; the median over frames, times the prior spine, gives the dimensions.
    Without upright frames, ``prior_dims``.
    """
    if upright.sum() < 3:
        return np.array(prior_dims, dtype=float)
    p = xy[upright][:, list(TORSO_JOINTS)]
    p = p - p[:, :1]  # hip at the origin
    j = {
        name: i for i, name in enumerate(("hip", "chest", "neck", "r_sh", "l_sh", "r_hip", "l_hip"))
    }
    up = p[:, j["neck"]] / np.linalg.norm(p[:, j["neck"]], axis=-1, keepdims=True)
    left = np.stack([-up[:, 1], up[:, 0]], axis=-1)
    across = p[:, j["l_sh"]] - p[:, j["r_sh"]]
    left *= np.sign(np.sum(left * across, axis=-1, keepdims=True))
    a = np.sum(p * left[:, None], axis=-1)
    b = np.sum(p * up[:, None], axis=-1)
    unit = b[:, j["chest"]]
    a, b = a / unit[:, None], b / unit[:, None]
    spine = float(prior_dims[0])
    med = lambda v: float(np.median(v)) * spine  # noqa: E731
    return np.array(
        [
            spine,
            med(b[:, j["neck"]]),
            med((a[:, j["l_sh"]] - a[:, j["r_sh"]]) / 2),
            med((b[:, j["l_sh"]] + b[:, j["r_sh"]]) / 2),
            med((a[:, j["l_hip"]] - a[:, j["r_hip"]]) / 2),
            med(-(b[:, j["l_hip"]] + b[:, j["r_hip"]]) / 2),
        ]
    )


def torso_groups(model: np.ndarray, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bone groups with the torso bones measured on ``model``, and the rigid distances."""
    from tbha_core.bones import N_RIGID_GROUPS, RIGID_GROUP, RIGID_PAIRS

    out = np.array(groups, dtype=float)
    for name in ("chest", "neck", "r_shoulder", "r_hip"):
        j = INDEX[name]
        out[BONE_GROUP[j]] = float(np.linalg.norm(model[j] - model[PARENT[j]]))
    rigid = np.zeros(N_RIGID_GROUPS)
    count = np.zeros(N_RIGID_GROUPS)
    for (a, b), g in zip(RIGID_PAIRS, RIGID_GROUP, strict=True):
        rigid[g] += np.linalg.norm(model[a] - model[b])
        count[g] += 1
    return out, rigid / count
