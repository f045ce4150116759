"""The torso's mirror ambiguity resolved over the clip, and the torso fit built on it.

Synthetic torsos (the model's own seven points, blocks in front of them) seen by a pinhole
camera with pixel noise, so every test knows the true pose; then projected truth of whole
motions (tbha_core.groundtruth), where the blocks sit a random few centimetres off the
model's depths.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scenes import frontal_camera_on, sewn_tracks
from scipy.optimize._numdiff import approx_derivative
from scipy.spatial.transform import Rotation

from tbha_core.bones import prior_groups
from tbha_core.calibration import FocalPrior, calibrate
from tbha_core.errors import ReconstructionError
from tbha_core.groundtruth import TrackSimulation, simulate_tracks
from tbha_core.reconstruction import fill_gaps, observed_mask
from tbha_core.render.procedural import procedural_motion
from tbha_core.skeleton import INDEX
from tbha_core.torso import (
    TORSO_JOINTS,
    TorsoSettings,
    dims_from_model,
    fit_torso,
    model_from_dims,
    torso_model,
)
from tbha_core.torso_ambiguity import (
    FacingSettings,
    choose_path,
    evidence_cost,
    lean_cost,
    mirror_poses,
    up_from_pitch,
)
from tbha_core.torso_problem import TorsoProblem, level_sight, planted_weight, sight_weight
from tbha_core.tracks import JointState, Tracks2D

F, CX, CY = 1000.0, 639.5, 359.5
K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
IDX = list(TORSO_JOINTS)


def _blocks() -> np.ndarray:
    obj = torso_model(prior_groups(1.75))[IDX]
    obj[:, 2] += 0.08  # the blocks on the body's front
    return obj


def _facing_camera(pitch_deg: float = 5.0) -> np.ndarray:
    """Model -> camera rotation of an upright torso facing a camera pitched down."""
    left = np.array([1.0, 0.0, 0.0])  # the actor's left on the image's right
    up = up_from_pitch(pitch_deg)
    return np.column_stack([left, up, np.cross(left, up)])  # model +Z toward the camera


def _bowing_clip(n: int = 90, bow_deg: float = 45.0, seed: int = 0):  # type: ignore[no-untyped-def]
    """Torso upright, bowing forward (toward the camera) and back up: R (n, 3, 3), t, uv."""
    rng = np.random.default_rng(seed)
    bow = np.radians(bow_deg) * np.sin(np.linspace(0, np.pi, n)) ** 2
    R0 = _facing_camera()
    # a forward bow turns the model's up toward its forward about its left (+X) axis
    R = np.stack([R0 @ Rotation.from_rotvec([b, 0.0, 0.0]).as_matrix() for b in bow])
    t = np.tile([0.0, 0.3, 4.0], (n, 1))
    pc = np.einsum("fab,jb->fja", R, _blocks()) + t[:, None]
    uv = pc[..., :2] / pc[..., 2:3] * F + np.array([CX, CY])
    return R, t, uv + rng.normal(0, 0.7, uv.shape), bow


def test_lean_cost_prefers_a_forward_bow_to_its_mirror() -> None:
    R, _, _, _ = _bowing_clip()
    up = up_from_pitch(5.0)
    deep = R[45]
    # the mirror of a bow toward the camera is a backward lean by about as much
    mirror = deep.copy()
    mirror[:, 1] *= np.array([1.0, 1.0, -1.0])  # up axis reflected through the image plane
    mirror[:, 1] /= np.linalg.norm(mirror[:, 1])
    s = FacingSettings()
    assert lean_cost(deep, up, s) < 2.0 < 10.0 < lean_cost(mirror, up, s)


def test_viterbi_keeps_the_bow_on_its_branch() -> None:
    R_true, _, uv, bow = _bowing_clip()
    use = np.ones(uv.shape[:2], dtype=bool)
    path = choose_path(uv, use, _blocks(), K)
    deep = bow > np.radians(25.0)
    # the torso's top comes toward the camera in every deep frame, as it truly does
    assert np.all(path.R[deep, 2, 1] < -0.3)
    err = np.degrees(
        np.arccos(np.clip(np.sum(path.R[:, :, 1] * R_true[:, :, 1], axis=-1), -1.0, 1.0))
    )
    assert np.median(err) < 5.0


def test_seen_front_blocks_mean_the_torso_faces_the_camera() -> None:
    R0 = _facing_camera()
    back = R0 @ Rotation.from_rotvec([0.0, np.pi, 0.0]).as_matrix()  # turned round
    R = np.stack([R0, back])[None]
    t = np.array([[[0.0, 0.3, 4.0], [0.0, 0.3, 4.0]]])
    seen = np.ones((1, 7), dtype=bool)
    cost = evidence_cost(R, t, _blocks(), seen, FacingSettings())
    assert cost[0, 0] == 0.0 and cost[0, 1] > 100.0
    # front blocks hidden: nothing to say
    none = np.zeros((1, 7), dtype=bool)
    assert np.all(evidence_cost(R, t, _blocks(), none, FacingSettings()) == 0.0)


def test_the_seen_shoulder_of_a_side_view_is_the_near_one() -> None:
    R0 = _facing_camera()
    R_left = R0 @ Rotation.from_rotvec([0.0, np.pi / 2, 0.0]).as_matrix()
    R_right = R0 @ Rotation.from_rotvec([0.0, -np.pi / 2, 0.0]).as_matrix()
    R = np.stack([R_left, R_right])[None]
    t = np.tile([0.0, 0.3, 4.0], (1, 2, 1))
    depth = np.einsum("fsab,jb->fsja", R, _blocks())[..., 2]
    seen = np.zeros((1, 7), dtype=bool)
    r_sh, l_sh = 3, 4
    near = int(np.argmin([depth[0, 0, r_sh], depth[0, 1, r_sh]]))
    seen[0, r_sh] = True  # the right shoulder seen, the left one hidden
    cost = evidence_cost(R, t, _blocks(), seen, FacingSettings())
    assert cost[0, near] == 0.0 < cost[0, 1 - near]
    assert depth[0, near, r_sh] < depth[0, near, l_sh]


def test_no_pose_without_four_torso_blocks() -> None:
    _, _, uv, _ = _bowing_clip(n=5)
    use = np.zeros(uv.shape[:2], dtype=bool)
    use[:, :3] = True
    with pytest.raises(ReconstructionError, match="four torso blocks"):
        choose_path(uv, use, _blocks(), K)


def _fit_up_error_deg(tracks, camera, true_camera, positions):  # type: ignore[no-untyped-def]
    """The torso fitted to ``tracks`` and its up axis's angle from the truth, per frame."""
    observed = observed_mask(tracks)
    xy, _ = fill_gaps(tracks.xy, observed)
    fit = fit_torso(xy, observed.astype(float), camera, prior_groups(1.75), 30.0)
    truth = true_camera.to_camera(positions)
    up_true = truth[:, INDEX["neck"]] - truth[:, INDEX["hip"]]
    up_true /= np.linalg.norm(up_true, axis=-1, keepdims=True)
    return fit, np.degrees(np.arccos(np.clip(np.sum(fit.R[:, :, 1] * up_true, axis=-1), -1, 1)))


@pytest.mark.parametrize("name", ["march", "squat"])
def test_fitted_torso_follows_the_true_lean(name: str) -> None:
    # projected truth, true focal length: the torso's up axis against the truth, frame by frame
    m = procedural_motion(name, seed=1)
    cam = frontal_camera_on(m)
    tracks = simulate_tracks(m, cam, TrackSimulation(seed=0))
    cal = calibrate(tracks, prior=FocalPrior(cam.f, (1280, 720), "true", "true"), method="prior")
    fit, err = _fit_up_error_deg(tracks, cal.camera, cam, m.positions)
    # measured: march median 2.8°, max 3.9°; squat (bowing 35°) median 2.1°, max 7.5° (the
    # torso followed from frame to frame, before: 8.4° and 10°, 8.1° and 16.5°)
    assert np.median(err) < 5.0 and np.max(err) < 12.0
    assert fit.blocks.shape == fit.points.shape


def test_a_torso_whose_far_shoulder_never_shows_is_fitted() -> None:
    # Turned 20° away the far shoulder's block is hidden all clip long. The spine's three
    # blocks and the near shoulder give IPPE no pose (three on a line, tracked to 0.7 px);
    # calibration.planar_pose's fallback gives the candidates there. Before it, no frame had
    # a pose (ReconstructionError).
    m = procedural_motion("march", seed=1)
    cam = frontal_camera_on(m)
    full = simulate_tracks(m, cam, TrackSimulation(gap_rate=0.0, seed=0))
    far = INDEX["l_shoulder"]
    xy, state = full.xy.copy(), full.state.copy()
    xy[:, far], state[:, far] = np.nan, JointState.MISSING
    conf = np.where(state == JointState.MISSING, 0.0, full.confidence)
    tracks = Tracks2D(full.frames, xy, conf, state, full.image_size, full.fps)
    # the camera from the whole torso (test_calibration covers calibrating without it)
    cal = calibrate(full, prior=FocalPrior(cam.f, (1280, 720), "true", "true"), method="prior")
    assert not observed_mask(tracks)[:, far].any()
    _, err = _fit_up_error_deg(tracks, cal.camera, cam, m.positions)
    assert np.median(err) < 5.0 and np.max(err) < 12.0, (np.median(err), np.max(err))


def test_mirror_poses_reflect_the_forward_axis_across_the_line_of_sight() -> None:
    R = _facing_camera() @ Rotation.from_rotvec([0.0, np.radians(30.0), 0.0]).as_matrix()
    t = np.array([[0.2, 0.3, 4.0]])
    twin = mirror_poses(R[None], t)[0]
    sight = t[0] / np.linalg.norm(t[0])
    w, w_twin = R[:, 2], twin[:, 2]
    assert np.allclose(w + w_twin, 2.0 * (w @ sight) * sight)  # reflected across the sight
    assert np.allclose(twin.T @ twin, np.eye(3)) and np.isclose(np.linalg.det(twin), 1.0)
    assert np.allclose(mirror_poses(twin[None], t)[0], R)
    # a torso facing straight along its line of sight is its own mirror image
    facing = Rotation.align_vectors([-sight], [[0.0, 0.0, 1.0]])[0].as_matrix()
    assert np.allclose(mirror_poses(facing[None], t)[0], facing)


def _facing_deg(forward: np.ndarray) -> np.ndarray:
    """How far forward vectors (F, 3), camera frame, turn about the camera's vertical from
    facing it, degrees."""
    return np.degrees(np.arctan2(forward[:, 0], -forward[:, 2]))


@pytest.mark.parametrize("judged", [120, 50])
def test_a_torso_started_on_its_mirror_branch_ends_on_the_true_one(monkeypatch, judged) -> None:  # type: ignore[no-untyped-def]
    # A march filmed from 40° to the side, with the sewn blocks. The path is made to start
    # on the mirror branch (as the chosen path did for a boxer turning 15-37° one way, from
    # his true blocks: 40° off); the fit tried from both branches keeps the true one, on the
    # whole clip of 120 frames and where every third frame is judged first (50). Without
    # the test, the fit in least_squares' own scaling stays on the mirror branch; whitened
    # (the default), it finds its way off it here even so (0.6° off).
    # Measured: 0.6° off at the median both ways; without the test, unwhitened, 69° off.
    import tbha_core.torso as torso

    m = procedural_motion("march", seed=1)
    cam = frontal_camera_on(m, yaw_deg=40.0)
    tracks = sewn_tracks(m, cam, noise_px=0.5)
    observed = observed_mask(tracks)
    xy, _ = fill_gaps(tracks.xy, observed)
    truth = cam.to_camera(m.positions)
    forward = np.cross(
        truth[:, INDEX["l_shoulder"]] - truth[:, INDEX["r_shoulder"]],
        truth[:, INDEX["neck"]] - truth[:, INDEX["hip"]],
    )
    true_deg = _facing_deg(forward)

    def mirrored(*args, **kwargs):  # type: ignore[no-untyped-def]
        path = choose_path(*args, **kwargs)
        return replace(path, R=mirror_poses(path.R, path.t))

    monkeypatch.setattr(torso, "choose_path", mirrored)
    off = {}
    for frames in (judged, 0):
        settings = TorsoSettings(mirror_frames=frames, whitened=frames > 0)
        fit = fit_torso(xy, observed.astype(float), cam, prior_groups(1.75), m.fps, settings)
        off[frames] = np.median(
            np.abs((_facing_deg(fit.R[:, :, 2]) - true_deg + 180.0) % 360.0 - 180.0)
        )
    assert off[judged] < 3.0 and off[0] > 45.0, off


def test_torso_settings_reach_the_fit() -> None:
    s = TorsoSettings(facing=FacingSettings(pitch_deg=20.0))
    assert np.allclose(
        up_from_pitch(s.facing.pitch_deg), [0.0, -np.cos(np.radians(20)), -np.sin(np.radians(20))]
    )


def test_squat_torso_refitted_with_the_blocks_its_limbs_carry() -> None:
    """A squat's thighs reach the horizontal and take the hip-joint blocks up with them; the
    arms held forward take the shoulders'. Fitted rigidly, the torso leans too little and
    stands too far; fitted again with those blocks placed on the first pass's limbs it comes
    much closer. Blocks where the renderer sews them, projected exactly (no tracker).
    Measured (3 s squat, seed 0): 128 mm without the refit, 96 mm with it; 215 and 180
    before the prior on the pelvis's speed while the feet stand still; 237 and 153 before
    the prior on its acceleration along the line of sight, which on this projected squat
    cost the refit 27 mm while it took seven of the eight rendered squats 0.4-99 mm closer
    (pitch20-squat went 83 -> 86)."""
    from tbha_core.metrics import mpjpe_mm
    from tbha_core.reconstruction import ReconstructOptions, reconstruct

    m = procedural_motion("squat", height=1.75, duration=3.0, fps=30.0, seed=0)
    cam = frontal_camera_on(m, 4.0, height=1.2, pitch_deg=5.0)
    tracks = sewn_tracks(m, cam)
    refit = reconstruct(tracks, cam, height=1.75)
    rigid = reconstruct(tracks, cam, height=1.75, options=ReconstructOptions(torso_refit=False))
    assert refit.meta["torso_ride_share"] > 0.1
    err, err_rigid = mpjpe_mm(refit.xyz, m.positions), mpjpe_mm(rigid.xyz, m.positions)
    assert err < err_rigid - 25.0
    assert err < 110.0


def test_torso_refit_rejected_where_the_blocks_do_not_ride() -> None:
    """Projected truth whose blocks stay a fixed few centimetres in front of their joints
    (tbha_core.groundtruth) shows no riding: the refit, which would place the shoulder and
    hip-joint blocks on the squatting limbs, fits them worse and is rejected, so the result
    is the rigid fit's (measured: 1.89 -> 2.65 px, 1.40 times; without the check 29 -> 61
    mm). The rule is tested without the prior on the pelvis's speed while the feet stand
    still: with it both fits stand nearer the truth, 1.90 -> 2.41 px, only 1.27 times (the
    rendered clips' accepted refits: 0.58-1.25 times), so this refit is taken (51 mm against
    the rigid fit's 27)."""
    from tbha_core.reconstruction import ReconstructOptions, reconstruct

    m = procedural_motion("squat", height=1.75, duration=3.0, fps=30.0, seed=0)
    cam = frontal_camera_on(m)
    tracks = simulate_tracks(m, cam, TrackSimulation(seed=1))
    still = TorsoSettings(planted_sigma=0.0)
    refit = reconstruct(tracks, cam, height=1.75, options=ReconstructOptions(torso_settings=still))
    rigid = reconstruct(
        tracks,
        cam,
        height=1.75,
        options=ReconstructOptions(torso_refit=False, torso_settings=still),
    )
    assert refit.meta["torso_ride_share"] > 0.1  # the first pass predicted riding blocks
    np.testing.assert_allclose(refit.xyz, rigid.xyz, atol=1e-9, equal_nan=True)


def _torso_problem(n: int = 7, seed: int = 3, margin: float = 0.1):  # type: ignore[no-untyped-def]
    """A small torso problem away from its optimum: turned and leaning frames, blocks off,
    the translation's acceleration along the line of sight weighted differently per frame."""
    rng = np.random.default_rng(seed)
    model = torso_model(prior_groups(1.75))
    dims = np.concatenate([dims_from_model(model), [0.01, 0.0, 0.02, 0.03]])
    basis = np.stack([model_from_dims(d)[IDX] for d in np.eye(dims.size)], axis=-1)
    k = len(IDX)
    R_base = _facing_camera()
    rv = rng.normal(0.0, 0.4, (n, 3))
    t = np.column_stack([rng.normal(0, 0.2, n), rng.normal(0.3, 0.1, n), rng.normal(4, 0.3, n)])
    uv = rng.normal([CX, CY], 80.0, (n, k, 2))
    w = rng.uniform(0.5, 1.0, (n, k))
    w[rng.random((n, k)) < 0.2] = 0.0
    prob = TorsoProblem(
        uv, rng.normal(0.0, 0.05, (n, k, 3)), w, w / 2, (F, CX, CY), basis, float(dims[0]),
        dims[1:] * 1.05, np.full(dims.size - 1, 0.02), R_base, up_from_pitch(5.0),
        (0.1, 0.05, 0.1), margin, rng.uniform(0.0, 1.7, n), 900.0 / 30.0, 900.0 / 4.0,
        level_sight(t, up_from_pitch(5.0)), rng.uniform(300.0, 1800.0, n),
        np.where(np.arange(n - 1) % 3 == 1, 0.0, rng.uniform(100.0, 600.0, n - 1)),
    )  # fmt: skip
    x = np.concatenate([dims[1:], np.column_stack([rv, t]).ravel()])
    return prob, x


@pytest.mark.parametrize("margin", [0.1, 1.5])  # 1.5: the facing prior acts in every frame
def test_torso_fit_jacobian_is_the_derivative_of_its_residuals(margin: float) -> None:
    prob, x = _torso_problem(margin=margin)
    J = prob.jacobian(x).toarray()
    J_fd = approx_derivative(prob.residuals, x, method="3-point", rel_step=1e-7)
    assert J.shape == J_fd.shape == (prob.residuals(x).size, x.size)
    # measured: largest difference 2e-5 against entries up to 900
    assert np.max(np.abs(J - J_fd)) < 1e-6 * np.max(np.abs(J_fd)) + 1e-4
    face = slice(prob.n_reproj + 2 * prob.n, prob.n_reproj + 3 * prob.n)
    active = np.count_nonzero(np.any(J_fd[face] != 0, axis=1))
    assert active == (prob.n if margin > 1.0 else 1)  # measured: 1 of 7 frames at 0.1
    pairs = prob.n - 1 - len(range(1, prob.n - 1, 3))  # the feet stand still in these
    still = slice(J.shape[0] - pairs, J.shape[0])  # the last rows
    assert np.count_nonzero(J_fd[still]) == 6 * pairs  # two frames' translations
    sight = slice(still.start - (prob.n - 2), still.start)  # the rows before
    assert np.count_nonzero(J_fd[sight]) == 9 * (prob.n - 2)  # three frames' translations


def test_torso_fit_analytic_and_finite_difference_jacobians_agree() -> None:
    m = procedural_motion("squat", duration=2.0, seed=2)
    cam = frontal_camera_on(m)
    tracks = simulate_tracks(m, cam, TrackSimulation(seed=0))
    observed = observed_mask(tracks)
    xy, _ = fill_gaps(tracks.xy, observed)
    weight, groups = observed.astype(float), prior_groups(1.75)
    fits = [
        fit_torso(xy, weight, cam, groups, 30.0, TorsoSettings(jacobian=j, whitened=False))
        for j in ("analytic", "finite-difference")
    ]
    # measured: 0.02 mm apart, both 0.72 px rms
    assert np.nanmax(np.abs(fits[0].points - fits[1].points)) < 1e-3
    assert fits[0].rms_px == pytest.approx(fits[1].rms_px, rel=1e-3)
    with pytest.raises(ValueError, match="analytic"):
        fit_torso(
            xy, observed.astype(float), cam, prior_groups(1.75), 30.0, TorsoSettings(jacobian="x")
        )


def test_a_hop_frees_the_pelvis_to_move_along_the_line_of_sight() -> None:
    """The prior on the pelvis's level acceleration along the line of sight holds a squat's
    torso (its blocks ride on the limbs and leave its distance to a prior) but must let a
    forward jump push off: where half the pelvis's vertical acceleration in the image is
    more than the prior's 0.5 m/s², the prior loosens to it. Measured on rendered clips
    (max-filtered over half a second): squats' pelvis at 0.6-2.9 m/s², CMU hops' at
    12-20 m/s² (median)."""
    fps, n = 30.0, 120
    t = np.arange(n) / fps
    px_per_m = 200.0  # a 0.52 m hip-to-neck distance is 104 px
    xy = np.zeros((n, 16, 2))
    xy[:, INDEX["neck"], 1] = -0.52 * px_per_m
    squat = 0.2 * (1 - np.cos(2 * np.pi * 0.33 * t))  # metres down, at most 0.86 m/s²
    xy[:, INDEX["hip"], 1] = squat * px_per_m
    weight = np.ones((n, 16))
    w = sight_weight(xy, weight, fps, 0.52, 0.5, 0.5)
    np.testing.assert_allclose(w, fps**2 / 0.5)  # a squat: the floor everywhere
    hop = np.where((t > 2.0) & (t < 2.4), -0.5 * 9.81 * (t - 2.0) * (2.4 - t) * 4, 0.0)
    xy[:, INDEX["hip"], 1] = (squat + hop) * px_per_m
    w = sight_weight(xy, weight, fps, 0.52, 0.5, 0.5)
    sigma = fps**2 / w
    assert np.all(sigma[(t > 2.0) & (t < 2.4)] > 4.0)  # loosened through the hop
    assert np.allclose(sigma[(t < 1.5) | (t > 2.9)], 0.5)  # and only there
    assert not np.any(sight_weight(xy, weight, fps, 0.52, 0.0, 0.5))  # 0: no prior


def test_the_pelvis_distance_is_held_only_while_both_feet_stand_still() -> None:
    """The velocity along the line of sight is held between two frames only where both foot
    blocks are seen and stand still in the image (a fifth of a second either side), with
    the weight fps over its standard deviation; 0: no such prior."""
    fps, n = 30.0, 90
    xy = np.zeros((n, 16, 2))
    xy[:, INDEX["neck"], 1] = -120.0  # a 120 px spine
    xy[:, INDEX["l_foot"], 0] = 40.0
    step = np.arange(n) >= 45  # the right foot steps forward from frame 45 on
    xy[step, INDEX["r_foot"], 0] = 3.0 * (np.arange(n)[step] - 44)
    weight = np.ones((n, 16))
    weight[20, INDEX["l_foot"]] = 0.0  # hidden for a frame
    w = planted_weight(xy, weight, fps, 0.05, 0.3)
    assert w.shape == (n - 1,)
    held = np.flatnonzero(w > 0)
    np.testing.assert_allclose(w[held], fps / 0.05)
    # not within a fifth of a second (6 frames) of the frame where a foot is unseen, nor
    # from 8 frames before the step on (its speed is fitted over 13 frames and passes the
    # 1.2 px a frame 2 frames before it)
    assert held.tolist() == [*range(13), *range(27, 37)]
    xy[step, INDEX["r_foot"], 0] = 0.1 * (np.arange(n)[step] - 44)  # 3 px a second: still
    w = planted_weight(xy, weight, fps, 0.05, 0.3)
    assert np.flatnonzero(w == 0).tolist() == list(range(13, 27))
    rng = np.random.default_rng(0)  # the tracker's jitter: 0.5 px a frame does not count
    xy[:, [INDEX["r_foot"], INDEX["l_foot"]]] += rng.normal(0.0, 0.5, (n, 2, 2))
    assert np.flatnonzero(planted_weight(xy, weight, fps, 0.05, 0.3) == 0).tolist() == list(
        range(13, 27)
    )
    assert not np.any(planted_weight(xy, weight, fps, 0.0, 0.3))


def test_feet_standing_still_hold_a_squats_pelvis_distance() -> None:
    """A squat's torso blocks ride on the limbs and its lean shortens the spine in the
    image, which a rigid torso fit reads as distance (the pelvis 0.4 m farther at the bottom
    than standing, where it stands still). The feet stand still meanwhile, and so, within a
    few centimetres, does the pelvis's distance along the line of sight."""
    from tbha_core.metrics import mpjpe_mm
    from tbha_core.reconstruction import ReconstructOptions, reconstruct

    m = procedural_motion("squat", height=1.75, duration=3.0, fps=30.0, seed=0)
    cam = frontal_camera_on(m, 4.0, height=1.2, pitch_deg=5.0)
    tracks = sewn_tracks(m, cam)

    def level_distance(xyz: np.ndarray, centre: np.ndarray) -> np.ndarray:
        d = xyz[:, INDEX["hip"]] - centre
        return np.hypot(d[:, 0], d[:, 2])  # the world's Y is up

    truth = level_distance(m.positions, cam.centre)
    got: dict[float, tuple[float, float]] = {}
    for sigma in (0.0, TorsoSettings().planted_sigma):
        opts = ReconstructOptions(torso_settings=TorsoSettings(planted_sigma=sigma))
        res = reconstruct(tracks, cam, height=1.75, options=opts)
        assert res.camera is not None
        d = level_distance(res.xyz, res.camera.centre)
        got[sigma] = (float(np.ptp(d)), mpjpe_mm(res.xyz, m.positions))
    # measured: the truth's within 0.016 m; 0.26 m without the prior (128 mm), 0.08 m with
    # it (92 mm); in least_squares' own scaling (not whitened) 0.46 m (182 mm) and 0.10 m
    # (97 mm)
    assert np.ptp(truth) < 0.03
    (swing_off, err_off), (swing_on, err_on) = got[0.0], got[TorsoSettings().planted_sigma]
    assert swing_off > 0.2 and swing_on < 0.12
    assert err_on < err_off - 25.0
