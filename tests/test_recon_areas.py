"""The blocks' areas in the image as evidence for the depth roots.

The tracker measures each block's area (:attr:`Tracks2D.area`); the surface model predicts it
for a pose (:func:`tbha_core.surface.block_areas`): near blocks look bigger, turned ones
smaller. The depth programme scores its root combinations by it
(:class:`tbha_core.ambiguity.AreaEvidence`). Checked here: the prediction's geometry on
exact poses, the areas' way through the tracks (swaps, sessions, the tracker), and a rendered
clip filmed from the side, where the cue tells an arm raised sideways from its mirror image.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tbha_core.metrics import mpjpe_mm
from tbha_core.reconstruction import reconstruct
from tbha_core.render import procedural_motion, render_clip
from tbha_core.render.body import estimate_height
from tbha_core.render.scene import CameraSettings
from tbha_core.session_file import tracks_from_dict, tracks_to_dict
from tbha_core.skeleton import INDEX, N_JOINTS, rest_pose
from tbha_core.suit import default_suit
from tbha_core.surface import SEEN_SHIFT, SURFACE_DEPTH, block_areas, block_offsets, seen_offsets
from tbha_core.swaps import repair_swaps
from tbha_core.tracking import first_frame, track
from tbha_core.tracks import JointState, Tracks2D
from tbha_core.video import open_video

F = 1000.0
SIDE = 0.07


def _camera_pose(
    turn_deg: float = 0.0, about: str = "chest", distance: float = 4.0, front_m: float = 0.0
) -> np.ndarray:
    """The rest pose (1.75 m, arms out) in the camera frame, facing the camera ``distance``
    m away, turned ``turn_deg`` about the vertical ``front_m`` in front of joint ``about``."""
    p = rest_pose(1.75)
    c = p[INDEX[about]] + [0.0, 0.0, front_m]
    p = Rotation.from_euler("y", turn_deg, degrees=True).apply(p - c) + c
    # world (Y up, facing +Z) to camera (y down, looking along +z at the actor's front)
    return np.column_stack([p[:, 0], 1.2 - p[:, 1], distance - p[:, 2]])[None]


def test_a_flat_block_shrinks_with_distance_squared_and_the_cosine_of_its_turn() -> None:
    j = INDEX["chest"]
    depth = SURFACE_DEPTH["chest"] * 1.75  # the block sits this far in front of the joint
    near = block_areas(_camera_pose(), 1.75, F, SIDE)[0, j]
    far = block_areas(_camera_pose(distance=8.0), 1.75, F, SIDE)[0, j]
    # turned about the block itself, so that only its facing changes
    turned = block_areas(_camera_pose(60.0, front_m=depth), 1.75, F, SIDE)[0, j]
    away = block_areas(_camera_pose(180.0), 1.75, F, SIDE)[0, j]
    z = 4.0 - depth
    assert near == pytest.approx(SIDE**2 * F**2 / z**2, rel=0.01)
    assert near / far == pytest.approx(((8.0 - depth) / z) ** 2, rel=0.01)
    assert turned / near == pytest.approx(np.cos(np.radians(60.0)), rel=0.01)
    assert away == 0.0


def test_a_wrapped_block_is_seen_nearer_its_limbs_middle_as_it_turns() -> None:
    # the foot's block on the vertical shin, the body turned about the shin's own axis and
    # seen from far off (the line of sight the same for every point): its seen part's
    # centroid lies r·sin θ·(1 − cos a) from its centre, toward the shin's middle
    j = INDEX["r_foot"]
    r = SURFACE_DEPTH["foot"] * 1.75
    a = 0.5 * SIDE / r
    for turn in (0.0, 20.0, 35.0):
        pose = _camera_pose(turn, "r_foot", distance=400.0)
        centre = block_offsets(pose, 1.75)[0, j]
        seen = seen_offsets(pose, 1.75, SIDE)[0, j]
        shift = np.linalg.norm(seen - centre)
        assert shift == pytest.approx(r * np.sin(np.radians(turn)) * (1 - np.cos(a)), abs=1e-5)
        # across the image (x; the shin is vertical): nearer the joint's column
        assert abs(seen[0]) <= abs(centre[0]) + 1e-5
    # nothing moves but the hands' and feet's blocks
    pose = _camera_pose(35.0, "r_knee", distance=4.0)
    moved = np.linalg.norm(seen_offsets(pose, 1.75, SIDE) - block_offsets(pose, 1.75), axis=-1)
    assert set(np.flatnonzero(moved[0] > 1e-9)) <= {INDEX[n] for n in SEEN_SHIFT}


def test_a_limb_block_wraps_round_its_limb_and_still_shows_edge_on() -> None:
    # the knee's block (the kneecap) on a straight vertical leg turns with the body about
    # the shin's own axis: across the leg it shows the part of its arc facing the camera
    j = INDEX["r_knee"]
    a = 0.5 * SIDE / (SURFACE_DEPTH["knee"] * 1.75)  # half the block's arc, radians
    front = block_areas(_camera_pose(0.0, "r_knee"), 1.75, F, SIDE)[0, j]
    edge = block_areas(_camera_pose(90.0, "r_knee"), 1.75, F, SIDE)[0, j]
    back = block_areas(_camera_pose(180.0, "r_knee"), 1.75, F, SIDE)[0, j]
    # the flat-block rule would give nothing edge-on
    z = 4.0 - SURFACE_DEPTH["knee"] * 1.75
    assert front == pytest.approx(
        SIDE * 2 * np.sin(a) * SURFACE_DEPTH["knee"] * 1.75 * F**2 / z**2, rel=0.02
    )
    assert edge / front == pytest.approx((1 - np.cos(a)) / (2 * np.sin(a)), rel=0.05)
    assert back == 0.0


def _tracks(n: int = 4) -> Tracks2D:
    rng = np.random.default_rng(0)
    xy = rng.uniform(100, 600, (n, N_JOINTS, 2))
    state = np.full((n, N_JOINTS), JointState.TRACKED, dtype=np.uint8)
    state[1, 3] = JointState.INTERPOLATED
    state[2, 5] = JointState.CORRECTED
    area = rng.uniform(50, 400, (n, N_JOINTS))
    return Tracks2D(np.arange(n), xy, np.ones((n, N_JOINTS)), state, (1280, 720), 30.0, area=area)


def test_areas_travel_with_the_tracks() -> None:
    t = _tracks()
    with pytest.raises(ValueError, match="area"):
        Tracks2D(t.frames, t.xy, t.confidence, t.state, area=np.zeros((4, 3)))
    # only where the tracker measured the block: not filled in, not set by hand
    got = t.tracked_area()
    assert got is not None and np.isnan(got[1, 3]) and np.isnan(got[2, 5])
    assert got[0, 0] == t.area[0, 0]  # type: ignore[index]
    assert replace(t, area=None).tracked_area() is None
    # a session keeps them (to 0.1 px); one written without them reads as unknown
    d = tracks_to_dict(t)
    back = tracks_from_dict(d)
    assert back.area is not None and np.allclose(back.area, t.area, atol=0.05)
    del d["area"]
    assert tracks_from_dict(d).area is None
    # a corrected click on a joint keeps the rest of the row's areas
    fixed = t.with_joint(3, "r_hand", (10.0, 20.0), JointState.CORRECTED)
    assert fixed.area is not None and np.isnan(fixed.tracked_area()[3, INDEX["r_hand"]])  # type: ignore[index]


def test_an_undone_identity_swap_swaps_the_areas_too() -> None:
    n = 40
    xy = np.zeros((n, N_JOINTS, 2))
    xy[:, :, 0] = np.arange(N_JOINTS) * 40.0 + 100
    xy[:, :, 1] = 300.0
    a, b = INDEX["r_hand"], INDEX["l_foot"]
    area = np.tile(np.arange(N_JOINTS, dtype=float) * 10.0 + 100, (n, 1))
    xy[10:20, [a, b]] = xy[10:20, [b, a]]
    area[10:20, [a, b]] = area[10:20, [b, a]]
    state = np.full((n, N_JOINTS), JointState.TRACKED, dtype=np.uint8)
    t = Tracks2D(np.arange(n), xy, np.ones((n, N_JOINTS)), state, (1280, 720), area=area)
    fixed, found = repair_swaps(t, [(a, b)])
    if not found:
        pytest.skip("the swap finder kept this synthetic swap (it needs the body's layout)")
    assert fixed.area is not None
    assert np.allclose(fixed.area[:, a], 100 + 10.0 * a) and np.allclose(
        fixed.area[:, b], 100 + 10.0 * b
    )


@pytest.fixture(scope="module")
def side_view_wave(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    from tbha_core.demo import demo_settings

    settings = demo_settings(seed=11)
    settings = replace(
        settings,
        camera=CameraSettings.frontal(
            distance=4.0, height=1.2, pitch_deg=5.0, hfov_deg=62.0, yaw_deg=60.0
        ),
    )
    motion = procedural_motion("wave", height=1.75, duration=2.0, fps=30.0)
    video = tmp_path_factory.mktemp("yaw60") / "wave.mp4"
    truth = render_clip(motion, video, settings)
    with open_video(video) as v:
        tracks = track(v, default_suit(), labels=first_frame(v, default_suit()))
    return tracks, truth


def test_the_tracker_measures_each_block_s_area(side_view_wave) -> None:  # type: ignore[no-untyped-def]
    tracks, _ = side_view_wave
    area = tracks.tracked_area()
    assert area is not None
    tracked = tracks.state[1:] == JointState.TRACKED
    assert np.all(np.isfinite(area[1:][tracked]))
    # 7 cm blocks 4 m away through a 1065 px lens: about 300 px² frontal, less turned
    # (measured: median 168 px² from 60° aside)
    assert 100.0 < float(np.median(area[1:][tracked])) < 450.0


def test_block_areas_tell_a_raised_arm_from_its_mirror_in_a_side_view(side_view_wave) -> None:  # type: ignore[no-untyped-def]
    tracks, truth = side_view_wave
    h = estimate_height(truth.joints3d)
    want = truth.joints3d[tracks.frames]
    with_area = mpjpe_mm(reconstruct(tracks, truth.camera, height=h).xyz, want)
    without = mpjpe_mm(reconstruct(replace(tracks, area=None), truth.camera, height=h).xyz, want)
    # measured: 2 s of the suite's wave seen from 60°, true camera: 40 mm with the areas,
    # 152 mm without (the raised right arm comes out raised forwards)
    assert with_area < 0.5 * without and with_area < 70.0
