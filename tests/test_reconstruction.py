"""3D reconstruction: the paper's pieces on exact geometry, then both methods on projected truth.

Projected truth: a known motion seen by the renderer's default frontal camera (1280x720,
3.5 m, 8 degrees down, f = 1108 px), the blocks on the body surface 3-10 cm in front of the
joints, 0.7 px noise, a few joints lost for a few frames and the blocks turned away from the
camera hidden; the camera handed to the reconstruction comes from the calibration with its
default focal prior (9 % off the truth).
MPJPE after one similarity over the clip. Thresholds are the measured values with a margin.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from scenes import frontal_camera_on, sewn_tracks
from scipy.optimize._numdiff import approx_derivative

from tbha_core.calibration import calibrate, focal_prior
from tbha_core.camera import Camera
from tbha_core.errors import Cancelled, ReconstructionError
from tbha_core.groundtruth import TrackSimulation, simulate_tracks, swing_motion
from tbha_core.keytriangle import side_lengths, solve_key_triangle
from tbha_core.metrics import mpjpe_mm
from tbha_core.motion import Motion
from tbha_core.points import PointFlag
from tbha_core.progress import CancelToken
from tbha_core.raysphere import RootCase, lengthen_to_hit, ray_sphere
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.refine import RefineSettings, _Problem
from tbha_core.render.procedural import procedural_motion
from tbha_core.skeleton import INDEX, MIRROR, N_JOINTS
from tbha_core.torso import TorsoSettings
from tbha_core.tracks import JointState, Tracks2D

log = logging.getLogger(__name__)
BVH = Path(__file__).parent / "data" / "bvh"


# --- §5 ray-sphere ------------------------------------------------------------------------


def test_ray_sphere_two_roots() -> None:
    d = np.array([0.0, 0.0, 1.0])
    sol = ray_sphere(d, np.array([0.3, 0.0, 4.0]), 0.5)
    assert int(sol.case) == RootCase.TWO
    assert sol.near == pytest.approx(3.6) and sol.far == pytest.approx(4.4)
    for s in (sol.near, sol.far):
        assert np.linalg.norm(s * d - np.array([0.3, 0.0, 4.0])) == pytest.approx(0.5)


def test_ray_sphere_one_root_when_tangent() -> None:
    sol = ray_sphere(np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 4.0]), 0.5)
    assert int(sol.case) == RootCase.ONE
    assert sol.near == pytest.approx(4.0) and sol.far == pytest.approx(4.0)


def test_ray_sphere_no_root_then_lengthen() -> None:
    d, c = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 4.0])
    sol = ray_sphere(d, c, 0.5)
    assert int(sol.case) == RootCase.NONE
    assert sol.miss == pytest.approx(0.1)
    L, sol2 = lengthen_to_hit(d, c, 0.5, step=0.01)
    assert 0.6 <= L < 0.6 * 1.011
    assert int(sol2.case) != RootCase.NONE
    assert np.linalg.norm(sol2.near * d - c) == pytest.approx(L)
    with pytest.raises(ValueError, match="misses"):
        lengthen_to_hit(d, np.array([3.0, 0.0, 4.0]), 0.5)


def test_ray_sphere_is_vectorised() -> None:
    d = np.tile([0.0, 0.0, 1.0], (3, 1))
    c = np.array([[0.3, 0, 4], [0.5, 0, 4], [0.6, 0, 4]], dtype=float)
    sol = ray_sphere(d, c, np.array([0.5, 0.5, 0.5]))
    assert sol.case.tolist() == [RootCase.TWO, RootCase.ONE, RootCase.NONE]


# --- §6 key triangle ----------------------------------------------------------------------


def test_key_triangle_recovers_a_known_triangle() -> None:
    rng = np.random.default_rng(3)
    # chest, left and right shoulder of a torso turned 35 degrees, 4 m away
    tri = np.array([[0.0, -0.35, 4.0], [-0.14, -0.5, 4.1], [0.14, -0.5, 3.9]])
    rays = tri / tri[:, 2:3]
    start = tri[:, 2] + rng.normal(0, 0.01, 3)  # last frame's depths, a little off
    sol = solve_key_triangle(rays, side_lengths(tri), start)
    assert sol.success
    assert np.allclose(sol.depths, tri[:, 2], atol=1e-6)
    assert np.allclose(sol.points, tri, atol=1e-6)


def test_key_triangle_seen_frontally_is_ambiguous() -> None:
    # method.md §9: nearly frontal, other exact solutions lie close by; the solve finds one of
    # them, with the side lengths right and the depths not
    tri = np.array([[0.0, -0.35, 4.0], [-0.17, -0.5, 4.01], [0.17, -0.5, 3.99]])
    rays = tri / tri[:, 2:3]
    sol = solve_key_triangle(rays, side_lengths(tri), tri[:, 2] + np.array([0.03, -0.03, 0.02]))
    assert np.allclose(side_lengths(sol.points), side_lengths(tri), atol=1e-6)


# --- projected truth ------------------------------------------------------------------------


def _scene(
    motion: Motion, distance: float = 3.5, seed: int = 0, sim: TrackSimulation | None = None
) -> tuple[Camera, Tracks2D, Camera]:
    cam = frontal_camera_on(motion, distance)
    tracks = simulate_tracks(motion, cam, sim or TrackSimulation(seed=seed))
    cal = calibrate(tracks, height=1.75, prior=focal_prior(1280, 720), method="prior")
    return cam, tracks, cal.camera


def _in_place(m: Motion) -> Motion:
    p = m.positions.copy()
    t = np.arange(m.n_frames)
    for axis in (0, 2):
        p[..., axis] -= np.polyval(np.polyfit(t, p[:, 0, axis], 1), t)[:, None]
    return Motion(p, m.fps, m.name)


def _both(tracks: Tracks2D, cam: Camera, truth: np.ndarray) -> tuple[float, float]:
    paper = reconstruct(tracks, cam, options=ReconstructOptions(method="paper"))
    robust = reconstruct(tracks, cam)
    return mpjpe_mm(paper.xyz, truth), mpjpe_mm(robust.xyz, truth)


@pytest.fixture(scope="module")
def march() -> Motion:
    return procedural_motion("march", seed=1)


@pytest.fixture(scope="module")
def cmu_walk() -> Motion:
    path = BVH / "walk.bvh"
    if not path.exists():
        pytest.skip("tests/data/bvh/walk.bvh is not there")
    from tbha_core.motion_io import load_motion

    return load_motion(path, fps=30.0, start_s=0.1)  # from the first step, past the T-pose


def test_procedural_march_robust_beats_paper(march: Motion) -> None:
    _, tracks, cam = _scene(march)
    paper, robust = _both(tracks, cam, march.positions)
    log.info("march: paper %.1f mm, robust %.1f mm", paper, robust)
    # measured: paper 119, robust 38.7 (over six noise seeds robust 32-39)
    assert robust <= 48.0
    assert paper >= 80.0
    assert robust < paper / 2


def test_cmu_walk_in_place_robust_within_55mm(cmu_walk: Motion) -> None:
    m = _in_place(cmu_walk)
    _, tracks, cam = _scene(m)
    paper, robust = _both(tracks, cam, m.positions)
    log.info("CMU walk in place: paper %.1f mm, robust %.1f mm", paper, robust)
    # measured: paper 130, robust 41.5
    assert robust <= 55.0
    assert paper >= 100.0


def test_cmu_walk_toward_the_camera(cmu_walk: Motion) -> None:
    # 3.3 m toward the camera from 6.7 m: the 9 % focal error the calibration leaves cannot be
    # seen in the image and stretches the path in depth, which no similarity undoes
    _, tracks, cam = _scene(cmu_walk, distance=5.0)
    paper, robust = _both(tracks, cam, cmu_walk.positions)
    log.info("CMU walk toward the camera: paper %.1f mm, robust %.1f mm", paper, robust)
    # measured: paper 257, robust 58.9
    assert robust <= 65.0
    assert paper >= 200.0


def test_exact_projections_reconstruct_closely(march: Motion) -> None:
    cam = frontal_camera_on(march)
    exact = TrackSimulation(
        noise_px=0.0, torso_offset_m=(0.0, 0.0), limb_offset_m=(0.0, 0.0), gap_rate=0.0
    )
    tracks = simulate_tracks(march, cam, exact)
    # points at the joint centres, not on the body's surface: no block models
    at_joints = ReconstructOptions(
        surface_correction=False, torso_settings=TorsoSettings(block_depth=(0.0,) * 7)
    )
    robust = reconstruct(tracks, cam, options=at_joints)  # the true camera
    # measured 23: what is left is the torso's few centimetres of depth and the bone lengths
    assert mpjpe_mm(robust.xyz, march.positions) <= 35.0


# --- the entry point's contract --------------------------------------------------------------


@pytest.fixture(scope="module")
def short_scene(march: Motion) -> tuple[Motion, Tracks2D, Camera]:
    m = Motion(march.positions[:45], march.fps, "march")
    _, tracks, cam = _scene(m, sim=TrackSimulation(gap_rate=0.0))
    return m, tracks, cam


def test_points_carry_flags_lengths_and_a_report(short_scene) -> None:  # type: ignore[no-untyped-def]
    m, tracks, cam = short_scene
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    j = INDEX["l_hand"]
    xy[10:14, j], conf[10:14, j], state[10:14, j] = np.nan, 0.0, JointState.MISSING  # short gap
    k = INDEX["r_foot"]
    xy[20:44, k], conf[20:44, k], state[20:44, k] = np.nan, 0.0, JointState.MISSING  # long gap
    t2 = Tracks2D(tracks.frames, xy, conf, state, tracks.image_size, tracks.fps)
    pts = reconstruct(t2, cam, options=ReconstructOptions(max_gap_frames=10))
    assert pts.xyz.shape == (45, 16, 3) and pts.frames.tolist() == tracks.frames.tolist()
    short = pts.flags[10:14, j]
    assert np.all(short & PointFlag.MISSING) and np.all(short & PointFlag.INTERPOLATED)
    assert np.all(np.isfinite(pts.xyz[10:14, j]))
    assert np.all(pts.flags[20:44, k] & PointFlag.MISSING)
    assert np.all(np.isnan(pts.xyz[20:44, k]))
    assert not np.any(pts.flags[:10, j] & PointFlag.MISSING)
    # the skeleton's bones: symmetric, root 0, and a plausible adult
    bl = pts.bone_lengths
    assert bl[0] == 0.0 and np.allclose(bl, bl[list(MIRROR)])
    assert 0.35 < bl[INDEX["r_knee"]] < 0.55
    for key in (
        "method",
        "bones_lengthened",
        "ambiguities",
        "refinement_cost",
        "focal_px",
        "seconds",
    ):
        assert key in pts.meta
    # world frame of the calibration: Y up
    assert np.nanmean(pts.xyz[:, INDEX["head"], 1] - pts.xyz[:, INDEX["r_foot"], 1]) > 1.0


def test_limbs_are_unknown_where_their_root_on_the_torso_is(short_scene) -> None:  # type: ignore[no-untyped-def]
    """The actor's back to the camera: only the hair seen, no torso, so no head either; an
    elbow hidden alone keeps its hand, which the skeleton's constraints still place."""
    m, tracks, cam = short_scene
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    body = [j for j in range(N_JOINTS) if j != INDEX["head"]]
    xy[22:45, body], conf[22:45, body], state[22:45, body] = np.nan, 0.0, JointState.MISSING
    e, h = INDEX["l_elbow"], INDEX["l_hand"]
    xy[0:15, e], conf[0:15, e], state[0:15, e] = np.nan, 0.0, JointState.MISSING
    t2 = Tracks2D(tracks.frames, xy, conf, state, tracks.image_size, tracks.fps)
    pts = reconstruct(t2, cam, options=ReconstructOptions(max_gap_frames=10))
    head = INDEX["head"]
    assert np.all(np.isfinite(pts.xyz[:22, head]))
    assert np.all(np.isnan(pts.xyz[22:45])), "every joint is unknown with the torso unknown"
    assert np.all(pts.flags[22:45, head] & PointFlag.MISSING)
    assert np.all(pts.confidence[22:45, head] == 0.0)
    assert np.all(np.isnan(pts.xyz[0:15, e])) and np.all(np.isfinite(pts.xyz[0:15, h]))
    assert not np.any(pts.flags[0:15, h] & PointFlag.MISSING)
    # where it is given, the hand is where the motion's hand is (one similarity per clip)
    assert mpjpe_mm(pts.xyz[:15], m.positions[:15]) < 60.0


def test_paper_method_flags_lengthened_bones(short_scene) -> None:  # type: ignore[no-untyped-def]
    m, tracks, cam = short_scene
    pts = reconstruct(tracks, cam, options=ReconstructOptions(method="paper"))
    assert pts.meta["bones_lengthened"] > 0
    assert np.count_nonzero(pts.flags & PointFlag.BONE_ADJUSTED) == pts.meta["bones_lengthened"]
    assert np.all(np.isfinite(pts.xyz))


def test_progress_and_cancel(short_scene) -> None:  # type: ignore[no-untyped-def]
    _, tracks, cam = short_scene
    seen: list[str] = []
    reconstruct(
        tracks,
        cam,
        options=ReconstructOptions(refine=False),
        progress=lambda done, total, stage: seen.append(stage),
    )
    assert any("torso" in s for s in seen) and seen[-1].endswith("done")
    token = CancelToken()
    token.cancel()
    with pytest.raises(Cancelled):
        reconstruct(tracks, cam, cancel=token)


def _never(tracks: Tracks2D, *names: str) -> Tracks2D:
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    for name in names:
        j = INDEX[name]
        xy[:, j], conf[:, j], state[:, j] = np.nan, 0.0, JointState.MISSING
    return Tracks2D(tracks.frames, xy, conf, state, tracks.image_size)


def test_a_block_never_tracked_leaves_only_its_joint_unknown(short_scene) -> None:  # type: ignore[no-untyped-def]
    m, tracks, cam = short_scene
    full = reconstruct(tracks, cam)
    for name in ("r_elbow", "head", "hip"):
        pts = reconstruct(_never(tracks, name), cam)
        assert pts.meta["never_tracked"] == [name]
        j = INDEX[name]
        others = [k for k in range(N_JOINTS) if k != j]
        assert np.all(np.isfinite(pts.xyz[:, others]))
        # the root lies on the rigid torso, known from the other six torso blocks
        assert np.all(np.isfinite(pts.xyz[:, j])) == (name == "hip")
        assert np.all(pts.flags[:, j] & PointFlag.MISSING)
        # measured (45 frames): 47 mm with every block; never tracked: the elbow 70, the
        # head 38, the hip 65 (the joints beyond a lost one are solved through a stand-in)
        assert mpjpe_mm(pts.xyz, m.positions) < mpjpe_mm(full.xyz, m.positions) + 35.0


def test_unusable_input_is_refused(short_scene) -> None:  # type: ignore[no-untyped-def]
    _, tracks, cam = short_scene
    with pytest.raises(ReconstructionError, match="r_elbow block is never tracked, nor"):
        reconstruct(_never(tracks, "r_elbow", "r_hand"), cam)
    with pytest.raises(ReconstructionError, match="height"):
        reconstruct(tracks, cam, height=175.0)
    with pytest.raises(ValueError, match="method"):
        ReconstructOptions(method="magic")


def test_surface_offsets_move_block_pixels_onto_the_joints(march: Motion) -> None:
    from tbha_core.surface import block_offsets, joint_pixels

    cam = frontal_camera_on(march)
    joints = cam.to_camera(march.positions)
    off = block_offsets(joints, 1.75, joints=None)
    depth = np.linalg.norm(off, axis=-1)
    assert 0.08 < np.median(depth[:, INDEX["chest"]]) < 0.11  # the chest block, on the front
    assert 0.02 < np.median(depth[:, INDEX["r_hand"]]) < 0.04  # the wrist's radius
    # blocks in front of the chest: toward the camera for an actor facing it
    assert np.median(off[:, INDEX["chest"], 2]) < -0.05
    blocks = joints + off
    uv = joint_pixels(cam.project_camera(blocks), blocks, off, cam)
    assert np.allclose(uv, cam.project_camera(joints), atol=1e-6)
    pts = reconstruct(
        simulate_tracks(march, cam, TrackSimulation(gap_rate=0.0)),
        cam,
        options=ReconstructOptions(surface_correction=True),
    )
    assert pts.meta["surface_passes"] == 1 and np.all(np.isfinite(pts.xyz))


def test_surface_model_places_feet_and_elbow_blocks_where_the_suit_has_them(
    march: Motion,
) -> None:
    """The foot block sits up the shin, above the instep, and the elbow's turns to the arm's
    outside as it bends: predicted from the true pose, the blocks land within a centimetre of
    where the renderer sews them (the feet were 3.5 cm off before the rise was modelled, the
    elbows up to 4 cm on a boxer's bent arms before the turn)."""
    from tbha_core.render.body import BodyShape, blocks, primitives
    from tbha_core.surface import FOOT_BLOCK_RISE, block_offsets

    shape = BodyShape(height=1.75)
    frames = range(0, march.positions.shape[0], 10)
    pred = block_offsets(march.positions[list(frames)], 1.75, joints=None)
    for i, f in enumerate(frames):
        pose = march.positions[f]
        sewn = blocks(pose, shape, primitives(pose, shape))
        for name in ("r_foot", "l_foot"):
            j = INDEX[name]
            placed = sewn[j].centre - pose[j]
            assert np.linalg.norm(pred[i, j] - placed) < 0.01, (f, name)
            shin = pose[INDEX[name.replace("foot", "knee")]] - pose[j]
            rise = float(pred[i, j] @ shin / np.linalg.norm(shin))
            assert abs(rise - FOOT_BLOCK_RISE * 1.75) < 0.005
        for name in ("r_elbow", "l_elbow"):
            j = INDEX[name]
            assert np.linalg.norm(pred[i, j] - (sewn[j].centre - pose[j])) < 0.01, (f, name)


# --- the refinement ------------------------------------------------------------------------


def test_refinement_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    n = 5
    pose = swing_motion(n).positions + np.array([0.0, -1.0, 4.0])
    uv = 640 + 1000 * pose[..., :2] / pose[..., 2:3] + rng.normal(0, 1, (n, N_JOINTS, 2))
    weight = np.ones((n, N_JOINTS))
    weight[2, 5] = 0.0
    from tbha_core.bones import group_lengths, rigid_distances, span
    from tbha_core.skeleton import bone_lengths_from_positions

    g0 = group_lengths(bone_lengths_from_positions(pose)) * 1.02
    for refine_focal in (False, True):
        prob = _Problem(
            uv,
            weight,
            1000.0,
            640.0,
            640.0,
            30.0,
            g0,
            span(g0) * 0.99,
            RefineSettings(),
            refine_focal,
        )
        x = prob.pack(pose + rng.normal(0, 0.01, pose.shape), g0, rigid_distances(pose))
        if refine_focal:
            x[-1] = 0.03
        J = prob.jacobian(x).toarray()
        cols = rng.choice(x.size, 40, replace=False)
        for c in cols:
            h = 1e-6 * max(1.0, abs(x[c]))
            xp, xm = x.copy(), x.copy()
            xp[c] += h
            xm[c] -= h
            num = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
            assert np.allclose(J[:, c], num, rtol=1e-4, atol=1e-3), f"column {c}"


def test_knee_rows_jacobian_matches_finite_differences() -> None:
    """The straighter-knee rows' derivative by every coordinate of the hip joints, knees
    and feet, against central differences (bent legs, so the rows are not at their zero)."""
    rng = np.random.default_rng(1)
    n = 4
    pose = swing_motion(n).positions + np.array([0.0, -1.0, 4.0])
    for side in "rl":  # knees bent 30-50°
        pose[:, INDEX[f"{side}_knee"], 2] -= rng.uniform(0.1, 0.2, n)
    uv = 640 + 1000 * pose[..., :2] / pose[..., 2:3]
    from tbha_core.bones import group_lengths, rigid_distances, span
    from tbha_core.skeleton import bone_lengths_from_positions

    g0 = group_lengths(bone_lengths_from_positions(pose))
    prob = _Problem(
        uv, np.ones((n, N_JOINTS)), 1000.0, 640.0, 360.0, 30.0, g0, span(g0), RefineSettings(),
        False,
    )  # fmt: skip
    x = prob.pack(pose, g0, rigid_distances(pose))
    rows = slice(prob.r_knee, prob.r_knee + 2 * n)
    knees = np.asarray(prob.residuals(x)[rows])
    assert np.min(knees) > 0.0 and np.max(knees) > 10.0  # 1 - cos over 0.05
    J = prob.jacobian(x).toarray()[rows]
    num = approx_derivative(lambda v: prob.residuals(v)[rows], x, method="3-point")
    assert np.allclose(J, num, rtol=1e-4, atol=1e-4)
    legs = [INDEX[f"{s}_{j}"] for s in "rl" for j in ("hip", "knee", "foot")]
    cols = [int(prob.col(f, j, a)) for f in range(n) for j in legs for a in range(3)]
    assert np.count_nonzero(np.any(J != 0, axis=0)) == len(cols) == n * 18
    assert not np.any(np.delete(J, cols, axis=1))  # no other unknown


def test_standing_knees_stay_straight() -> None:
    """A standing actor's straight legs, seen from the lens's 1.2 m, fit the image as well
    with the thigh tilted forward and the knee bent: the refinement's weak preference for
    straighter knees keeps them straighter. A wave (legs straight throughout) with the
    blocks where the renderer sews them, projected with 0.3 px of noise, the true camera."""
    from tbha_core.limits import POSTURE_HINGES, posture_costs
    from tbha_core.metrics import joint_errors_mm

    m = procedural_motion("wave", duration=3.0, seed=0)
    cam = frontal_camera_on(m, 4.0, height=1.2, pitch_deg=5.0)
    tracks = sewn_tracks(m, cam, noise_px=0.3)

    legs = [POSTURE_HINGES.index((f"{s}_hip", f"{s}_knee", f"{s}_foot")) for s in "rl"]

    def knee_bend(p: np.ndarray) -> np.ndarray:  # degrees, both knees of every frame
        cos = 1.0 - posture_costs(p)[:, legs]
        return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).ravel()

    assert np.max(knee_bend(m.positions)) < 1.0
    got: dict[float, tuple[float, float]] = {}
    for sigma in (0.0, RefineSettings().sigma_knee_bend):
        opts = ReconstructOptions(refine_settings=RefineSettings(sigma_knee_bend=sigma))
        pts = reconstruct(tracks, cam, height=1.75, options=opts)
        knees = np.nanmean(
            joint_errors_mm(pts.xyz, m.positions)[:, [INDEX["r_knee"], INDEX["l_knee"]]]
        )
        got[sigma] = (float(np.nanmedian(knee_bend(pts.xyz))), float(knees))
    (bend_off, knee_off), (bend_on, knee_on) = got[0.0], got[RefineSettings().sigma_knee_bend]
    # measured: 24° and 62 mm without the preference, 12° and 29 mm with it
    assert bend_off > 18.0 and bend_on < 15.0
    assert knee_on < knee_off - 20.0


def test_a_minute_of_video_reconstructs_whole(march: Motion) -> None:
    # a minute at 30 fps through every stage at once (about 6 s here; its speed is measured by
    # benchmarks/reconstruction.py against the same run's other figures, not asserted)
    m = procedural_motion("march", duration=60.0, seed=2)
    _, tracks, cam = _scene(m)
    pts = reconstruct(tracks, cam)
    log.info("1800 frames: %.1f s in all", pts.meta["seconds"])
    assert pts.n_frames == 1800 and np.all(np.isfinite(pts.xyz[~tracks.missing]))
    assert mpjpe_mm(pts.xyz, m.positions) < 50.0  # measured 38


def test_the_balance_prior_is_level_under_a_camera_looking_down() -> None:
    """Feet under the body is a level fact: seen from 20° above, a standing actor's feet are
    0.3 m farther along the camera's axis than the trunk, which the balance prior read as
    the feet thrown behind (a squat filmed from 20° above, tracked: 85.5 mm before it was
    levelled, 47.6 after). With the world's up it costs nothing; along the camera's own
    axis it did."""
    from tbha_core.limits import balance_costs

    m = procedural_motion("squat", height=1.75, duration=1.0, fps=30.0, seed=0)
    cam = frontal_camera_on(m, 3.5, height=2.2, pitch_deg=20.0)
    standing = cam.to_camera(m.positions[:1])  # frame 0 stands upright
    up = cam.R @ np.array([0.0, 1.0, 0.0])  # the world's up in the camera frame
    assert balance_costs(standing, up=up)[0, 0] == 0.0
    assert balance_costs(standing)[0, 0] > 1.0  # the camera's axis: feet 'behind'
    # a level camera's axis is level already
    cam0 = frontal_camera_on(m, 3.5, height=1.0, pitch_deg=0.0)
    level = cam0.to_camera(m.positions[:1])
    up0 = cam0.R @ np.array([0.0, 1.0, 0.0])
    assert balance_costs(level)[0, 0] == pytest.approx(balance_costs(level, up=up0)[0, 0])


@pytest.mark.parametrize("seed", range(6))
def test_the_depth_programme_finds_the_cheapest_sequence(seed: int) -> None:
    # Against every sequence of states tried in turn: unary costs plus weighted squared
    # accelerations (and the small velocity tie-break), on points about 3 m away, as the
    # limbs' candidates are.
    import itertools

    from tbha_core.ambiguity import viterbi_second_order

    rng = np.random.default_rng(seed)
    n, S, k = 6, 3, 2
    pts = 3.0 + np.cumsum(rng.normal(0, 0.02, (n, S, k, 3)), axis=0)
    unary = rng.normal(0, 1.0, (n, S))
    sigma = rng.uniform(0.01, 0.05, k)
    w = 1.0 / sigma**2

    def cost(seq: tuple[int, ...]) -> float:
        p = pts[np.arange(n), list(seq)]  # (n, k, 3)
        acc = p[2:] - 2 * p[1:-1] + p[:-2]
        vel = p[1:] - p[:-1]
        return float(
            unary[np.arange(n), list(seq)].sum()
            + (np.sum(acc**2, axis=-1) * w).sum()
            + 0.01 * (np.sum(vel**2, axis=-1) * w).sum()
        )

    best = min(itertools.product(range(S), repeat=n), key=cost)
    got = tuple(int(s) for s in viterbi_second_order(unary, pts, sigma))
    assert cost(got) == pytest.approx(cost(best), rel=1e-12)
