"""BVH reader and forward kinematics (tbha_core.bvh) on real files and synthetic quirks."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from bvh_helpers import OUR_NAMES, our_points, random_poses
from scipy.spatial.transform import Rotation

from tbha_core.bvh import BvhMotion, forward_kinematics, read_bvh, rest_pose, world_pose
from tbha_core.errors import BvhError

DATA = Path(__file__).parent / "data" / "bvh"
SHARED = Path(__file__).parents[2] / "shared" / "bvh"
GPL = SHARED / "qavimator-gpl2"
REPO_FILES = sorted(DATA.glob("*.bvh"))
GPL_FILES = ["TPose.bvh", "SLMale.bvh", "Relaxed.bvh"]

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Left Up Leg
  {
    OFFSET 1 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 1 0 0 0 0 0 0 0
0 1 0 90 0 0 0 0 0
"""


def gpl_file(name: str) -> Path:
    path = GPL / name
    if not path.exists():
        pytest.skip(f"{path} not present (GPL test input, never copied into the repo)")
    return path


@pytest.mark.parametrize("path", REPO_FILES, ids=lambda p: p.name)
def test_every_repo_file_reads_and_moves(path: Path) -> None:
    bvh = read_bvh(path)
    assert bvh.n_frames >= 2 and bvh.n_joints >= 4
    assert bvh.n_channels == sum(len(c) for c in bvh.channels)
    p = forward_kinematics(bvh)
    assert p.shape == (bvh.n_frames, bvh.n_joints, 3)
    assert np.all(np.isfinite(p))
    assert np.ptp(p, axis=0).max() > 0  # something moves


@pytest.mark.parametrize("name", GPL_FILES)
def test_gpl_poser_files_read(name: str) -> None:
    bvh = read_bvh(gpl_file(name))
    assert bvh.names[0] == "hip"
    orders = {"".join(c[0] for c in ch if c.endswith("rotation")) for ch in bvh.channels}
    assert len(orders) >= 3  # several rotation orders in one file
    assert np.all(np.isfinite(forward_kinematics(bvh)))


def test_known_counts_and_frame_time() -> None:
    walk = read_bvh(DATA / "walk.bvh")
    assert (walk.n_joints, walk.n_frames, walk.n_channels) == (31, 344, 96)
    assert walk.frame_time == pytest.approx(0.0083333)
    sin = read_bvh(DATA / "sinusoidal.bvh")
    assert sin.frame_time == 0.016666666666666666
    assert sin.names == ("base", "child1", "child2", "child3")
    assert sin.channels[3] == ("Xrotation", "Yrotation", "Zrotation")  # leaf JOINT, no End Site
    assert sin.end_site_parents == ()


def test_mixed_rotation_orders_are_kept_per_joint() -> None:
    bvh = read_bvh(DATA / "131_01.bvh")
    assert bvh.channels[bvh.index("LeftCollar")] == ("Zrotation", "Yrotation", "Xrotation")
    assert bvh.channels[bvh.index("LeftShoulder")] == ("Zrotation", "Xrotation", "Yrotation")


def test_fk_matches_hand_computation_on_sinusoidal() -> None:
    # frame 0: base at (-3, 6, 5); child1 +(0,5,0); child2 +(-5,0,0) rotated Xrot -90;
    # child3's offset (0,3,0) turned by Rx(-90) is (0,0,-3).
    p = forward_kinematics(read_bvh(DATA / "sinusoidal.bvh"), 0)[0]
    np.testing.assert_allclose(p, [[-3, 6, 5], [-3, 11, 5], [-8, 11, 5], [-8, 11, 2]], atol=1e-12)


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX", "YZX", "XZY", "YXZ"])
def test_rotation_order_is_intrinsic_in_channel_order(order: str) -> None:
    angles = {"X": 30.0, "Y": -50.0, "Z": 70.0}
    names = " ".join(f"{a}rotation" for a in order)
    values = " ".join(str(angles[a]) for a in order)
    text = (
        "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n"
        f"CHANNELS 6 Xposition Yposition Zposition {names}\n"
        "JOINT c\n{\nOFFSET 1 2 3\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
        "End Site\n{\nOFFSET 0 0 0\n}\n}\n}\n"
        f"MOTION\nFrames: 1\nFrame Time: 0.5\n0 0 0 {values} 0 0 0\n"
    )
    matrix = np.eye(3)
    for axis in order:  # intrinsic: R = R_first @ R_second @ R_third
        matrix = matrix @ Rotation.from_euler(axis.lower(), angles[axis], degrees=True).as_matrix()
    p = forward_kinematics(read_bvh(text))[0]
    np.testing.assert_allclose(p[1], matrix @ [1.0, 2.0, 3.0], atol=1e-12)


def test_position_channels_replace_the_offset_of_any_joint() -> None:
    text = SMALL.replace(
        "OFFSET 1 -1 0\n    CHANNELS 3 Zrotation",
        "OFFSET 1 -1 0\n    CHANNELS 6 Xposition Yposition Zposition Zrotation",
    )
    text = text.replace("0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 4 5 6 0 0 0")
    text = text.replace("0 1 0 0 0 0 0 0 0\n", "0 1 0 0 0 0 1 -1 0 0 0 0\n")
    bvh = read_bvh(text)
    assert bvh.names == ("Hips", "Left Up Leg")  # spaces in a name
    pose = world_pose(bvh)
    np.testing.assert_allclose(pose.positions[0], [[0, 1, 0], [1, 0, 0]], atol=1e-12)
    # frame 1: root turned 90 deg about Z, so the child's (4, 5, 6) becomes (-5, 4, 6)
    np.testing.assert_allclose(pose.positions[1, 1], [-5, 5, 6], atol=1e-12)
    np.testing.assert_allclose(pose.end_sites[1, 0], [-5 + 2, 5, 6], atol=1e-12)


def test_rest_pose_uses_offsets_only() -> None:
    bvh = read_bvh(DATA / "Boxing_Toes.bvh")
    rest = rest_pose(bvh)
    np.testing.assert_allclose(
        rest.positions[0, bvh.index("LeftAnkle")], [12, -85.654297, 0], atol=1e-5
    )


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_line_ends_do_not_matter(newline: str) -> None:
    base = read_bvh(SMALL)
    other = read_bvh(SMALL.replace("\n", newline).replace("  ", "\t"))
    assert other.names == base.names
    np.testing.assert_array_equal(other.motion, base.motion)


def test_brace_on_the_name_line_and_lower_case_keywords() -> None:
    text = SMALL.replace("ROOT Hips\n{", "ROOT Hips {").replace("End Site", "end site")
    text = text.replace("Xrotation Yrotation\n  JOINT", "xrotation YROTATION\n  JOINT")
    bvh = read_bvh(text)
    assert bvh.names[0] == "Hips"
    assert bvh.channels[0][-2:] == ("Xrotation", "Yrotation")


def test_header_frame_count_mismatch_warns_and_uses_the_data(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with caplog.at_level(logging.WARNING, logger="tbha_core.bvh"):
        bvh = read_bvh(SMALL.replace("Frames: 2", "Frames: 5"))
    assert bvh.n_frames == 2
    assert "header says 5 frames" in caplog.text


def test_boxing_file_has_one_frame_more_than_its_header(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="tbha_core.bvh"):
        bvh = read_bvh(DATA / "Boxing_Toes.bvh")
    assert bvh.n_frames == 3070
    assert "3069" in caplog.text


def _line_of(text: str, needle: str) -> int:
    return next(i + 1 for i, line in enumerate(text.splitlines()) if needle in line)


MALFORMED = [
    # (description, old, new, the line the error must name: a marker found in the new text)
    ("missing brace", "ROOT Hips\n{", "ROOT Hips\n", "OFFSET 0 0 0"),
    ("bad number", "OFFSET 1 -1 0", "OFFSET 1 abc 0", "OFFSET 1 abc 0"),
    ("short offset", "OFFSET 1 -1 0\n    CHANNELS", "OFFSET 1 -1\n    CHANNELS", "CHANNELS 3"),
    (
        "bad channel",
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 3 Zrotation Xrotation Wrotation",
        "Wrotation",
    ),
    (
        "channel twice",
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 3 Zrotation Zrotation Yrotation",
        "Zrotation Zrotation",
    ),
    ("bad channel count", "CHANNELS 3 Zrotation", "CHANNELS three Zrotation", "three"),
    ("too many channels", "CHANNELS 3 Zrotation", "CHANNELS 9 Zrotation", "CHANNELS 9"),
    ("short data line", "0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 0 0", "0 1 0 90 0 0 0 0"),
    ("long data line", "0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 0 0 0 7", "0 1 0 90 0 0 0 0 0 7"),
    ("bad value", "0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 0 0 x", "0 1 0 90 0 0 0 0 x"),
    ("nan value", "0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 0 0 nan", "nan"),
    ("bad frames", "Frames: 2", "Frames: two", "Frames: two"),
    ("bad frame time", "Frame Time: 0.1", "Frame Time: fast", "Frame Time: fast"),
    # found by fuzzing (test_fuzz_bvh.py): a huge count crashed, extreme times overflowed
    ("huge frames", "Frames: 2", "Frames: -9223372036854775809", "Frames: -92"),
    ("frame time 1e-320", "Frame Time: 0.1", "Frame Time: 1e-320", "Frame Time: 1e-320"),
    ("frame time 1e308", "Frame Time: 0.1", "Frame Time: 1e308", "Frame Time: 1e308"),
    ("huge offset", "OFFSET 1 -1 0", "OFFSET 1e300 -1 0", "OFFSET 1e300"),
    ("huge value", "0 1 0 90 0 0 0 0 0", "0 1 0 90 0 0 0 0 1e300", "1e300"),
    ("unknown keyword", "    End Site", "    Bone Site", "Bone Site"),
    ("not HIERARCHY", "HIERARCHY", "HIERARCH", "HIERARCH"),
    ("no joint name", "JOINT Left Up Leg", "JOINT", "JOINT"),
    ("stray brace", "}\nMOTION", "}\n}\nMOTION", "MOTION"),
    ("second offset", "OFFSET 1 -1 0", "OFFSET 1 -1 0\n    OFFSET 1 1 1", "OFFSET 1 1 1"),
]


@pytest.mark.parametrize("what, old, new, marker", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_input_names_the_line(what: str, old: str, new: str, marker: str) -> None:
    assert old in SMALL
    text = SMALL.replace(old, new, 1)
    expected = _line_of(text, marker)
    if what == "stray brace":
        expected -= 1  # the extra '}' itself
    with pytest.raises(BvhError, match=rf"line {expected}\b"):
        read_bvh(text)


def test_truncated_hierarchy_and_missing_motion() -> None:
    with pytest.raises(BvhError, match=r"line \d+: expected '}' closing joint 'Left Up Leg'"):
        read_bvh(SMALL.split("    End Site")[0] + "MOTION\nFrames: 0\nFrame Time: 0.1\n")
    with pytest.raises(BvhError, match=r"line 16: expected a MOTION section"):
        read_bvh(SMALL.split("MOTION")[0])
    with pytest.raises(BvhError, match=r"line 17: expected 'Frames"):
        read_bvh(SMALL.split("Frames")[0])


def test_unreadable_path_is_a_bvh_error(tmp_path: Path) -> None:
    with pytest.raises(BvhError, match="cannot read"):
        read_bvh(tmp_path / "missing.bvh")
    with pytest.raises(BvhError, match="cannot read"):
        read_bvh(tmp_path)


def test_a_skeleton_without_channels_takes_its_frame_count_from_the_header() -> None:
    bare = SMALL.replace(
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n", ""
    )
    bare = bare.replace("    CHANNELS 3 Zrotation Xrotation Yrotation\n", "")
    bare = bare.split("MOTION")[0] + "MOTION\nFrames: 4\nFrame Time: 0.1\n"
    assert read_bvh(bare).n_frames == 4 and read_bvh(bare).n_channels == 0
    with pytest.raises(BvhError, match=r"line 15: Frames: 1000000000000 for a skeleton without"):
        read_bvh(bare.replace("Frames: 4", "Frames: 1000000000000"))


# Random corruption of real files (tens of thousands of inputs) is in test_fuzz_bvh.py.


def test_data_model_checks_shapes() -> None:
    good = read_bvh(SMALL)
    fields = {f: getattr(good, f) for f in BvhMotion.__dataclass_fields__}
    with pytest.raises(ValueError, match="offsets"):
        BvhMotion(**{**fields, "offsets": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="motion"):
        BvhMotion(**{**fields, "motion": np.zeros((2, 4))})
    with pytest.raises(ValueError, match="parent"):
        BvhMotion(**{**fields, "parents": (-1, 1)})
    with pytest.raises(ValueError, match="frame_time"):
        BvhMotion(**{**fields, "frame_time": 0.0})
    assert good.motion.flags.writeable is False


def test_frames_argument_selects_rows() -> None:
    bvh = read_bvh(DATA / "walk.bvh")
    all_frames = forward_kinematics(bvh)
    np.testing.assert_allclose(forward_kinematics(bvh, 7), all_frames[7:8], atol=1e-12)
    np.testing.assert_allclose(
        forward_kinematics(bvh, slice(10, 20)), all_frames[10:20], atol=1e-12
    )
    np.testing.assert_allclose(
        forward_kinematics(bvh, np.array([3, 1])), all_frames[[3, 1]], atol=1e-12
    )


def test_bone_lengths_are_rigid_under_fk() -> None:
    bvh = read_bvh(DATA / "131_02.bvh")
    p = forward_kinematics(bvh)
    for j, parent in enumerate(bvh.parents):
        if parent >= 0 and not any(c.endswith("position") for c in bvh.channels[j]):
            lengths = np.linalg.norm(p[:, j] - p[:, parent], axis=1)
            np.testing.assert_allclose(lengths, np.linalg.norm(bvh.offsets[j]), atol=1e-9)


# --------------------------------------------------------------------------- writer


@pytest.fixture(scope="module")
def walk_points() -> tuple[np.ndarray, np.ndarray, float]:
    """Real CMU motion as our 16 joints, rebuilt with fixed bone lengths."""
    from tbha_core.bvh_write import fit_bone_lengths
    from tbha_core.motion_io import load_motion
    from tbha_core.skeleton import bone_lengths_from_positions

    motion = load_motion(DATA / "walk.bvh")
    lengths = bone_lengths_from_positions(motion.positions)
    return fit_bone_lengths(motion.positions, lengths), lengths, motion.fps


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX"])
@pytest.mark.parametrize("units", ["cm", "m", "in"])
def test_written_cmu_walk_reproduces_the_points(
    tmp_path: Path, walk_points: tuple[np.ndarray, np.ndarray, float], order: str, units: str
) -> None:
    from tbha_core.bvh_write import write_bvh

    points, lengths, fps = walk_points
    path = tmp_path / "walk.bvh"
    write_bvh(path, points, lengths, fps, units=units, rotation_order=order)
    back = read_bvh(path)
    assert back.channels[0] == ("Xposition", "Yposition", "Zposition") + tuple(
        f"{a}rotation" for a in order
    )
    assert back.frame_time == pytest.approx(1 / fps)
    error = np.linalg.norm(our_points(back, units) - points, axis=-1)
    assert error.max() < 1e-5  # 0.01 mm in every frame


@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX", "YZX"])
def test_random_poses_round_trip(tmp_path: Path, order: str) -> None:
    from tbha_core.bvh_write import write_bvh

    points, lengths = random_poses(np.random.default_rng(len(order) + ord(order[0])), 300, 1.8)
    write_bvh(tmp_path / "r.bvh", points, lengths, 30.0, rotation_order=order)
    back = read_bvh(tmp_path / "r.bvh")
    assert np.abs(our_points(back, "cm") - points).max() < 1e-5


def test_in_memory_build_is_exact() -> None:
    from tbha_core.bvh_write import build_bvh

    points, lengths = random_poses(np.random.default_rng(11), 200, 1.8)
    bvh = build_bvh(points, lengths, 25.0, units="m")
    assert np.abs(our_points(bvh, "m") - points).max() < 1e-12


def test_units_scale_offsets_and_root_position(
    walk_points: tuple[np.ndarray, np.ndarray, float],
) -> None:
    from tbha_core.bvh_write import build_bvh

    points, lengths, fps = walk_points
    m = build_bvh(points[:20], lengths, fps, units="m")
    cm = build_bvh(points[:20], lengths, fps, units="cm")
    inch = build_bvh(points[:20], lengths, fps, units="in")
    np.testing.assert_allclose(cm.offsets, m.offsets * 100, atol=1e-9)
    np.testing.assert_allclose(inch.offsets, m.offsets / 0.0254, atol=1e-9)
    np.testing.assert_allclose(cm.motion[:, :3], points[:20, 0] * 100, atol=1e-9)
    np.testing.assert_allclose(cm.motion[:, 3:], m.motion[:, 3:], atol=1e-9)  # angles unchanged


def test_export_skeleton_layout() -> None:
    from tbha_core.bvh_write import build_bvh

    points, lengths = random_poses(np.random.default_rng(5), 3, 1.8)
    bvh = build_bvh(points, lengths, 30.0, units="m")
    assert set(OUR_NAMES) <= set(bvh.names)
    assert all(len(c) == 3 for c in bvh.channels[1:]) and len(bvh.channels[0]) == 6
    ends = {bvh.names[p] for p in bvh.end_site_parents}
    assert ends == {"Head", "RightWrist", "LeftWrist", "RightAnkle", "LeftAnkle"}
    off = {n: bvh.offsets[bvh.index(n)] for n in bvh.names}
    for helper in ("RightHipJoint", "LeftHipJoint", "RightCollar", "LeftCollar"):
        np.testing.assert_array_equal(off[helper], 0.0)
    assert bvh.names[bvh.parents[bvh.index("RightHip")]] == "RightHipJoint"
    assert bvh.names[bvh.parents[bvh.index("LeftCollar")]] == "Neck"
    # T-pose, Y up, facing +Z: left is +X, arms along X, legs down, spine up
    assert off["LeftElbow"][0] == pytest.approx(lengths[8]) and off["RightElbow"][0] < 0
    assert off["LeftShoulder"][0] > 0 > off["RightShoulder"][0]
    assert off["LeftHip"][0] > 0 > off["RightHip"][0]
    np.testing.assert_allclose(off["LeftKnee"], [0, -lengths[14], 0])
    np.testing.assert_allclose(off["Chest"], [0, lengths[1], 0])
    rest = rest_pose(bvh).positions[0]
    assert rest[bvh.index("Head"), 1] > rest[bvh.index("Neck"), 1] > rest[0, 1]


def test_a_spinning_actor_has_continuous_angles() -> None:
    from tbha_core.bvh_write import build_bvh
    from tbha_core.skeleton import prior_bone_lengths
    from tbha_core.skeleton import rest_pose as body_rest

    turns = Rotation.from_euler("y", np.linspace(0, 3 * 360, 361)[:, None], degrees=True)  # 3 turns
    rest = body_rest(1.75)
    points = np.stack([r.apply(rest) for r in turns])
    for order in ("ZXY", "XYZ", "ZYX"):
        bvh = build_bvh(points, prior_bone_lengths(1.75), 30.0, rotation_order=order)
        steps = np.abs(np.diff(bvh.motion[:, 3:], axis=0))
        assert steps.max() < 10.0
        yaw = bvh.motion[:, 3 + order.index("Y")]
        assert np.ptp(yaw) == pytest.approx(1080.0, abs=1e-6)


def test_cmu_hop_and_turn_has_no_euler_jump() -> None:
    from tbha_core.bvh_write import build_bvh, fit_bone_lengths
    from tbha_core.motion_io import load_motion
    from tbha_core.skeleton import bone_lengths_from_positions

    motion = load_motion(DATA / "01_01.bvh")
    lengths = bone_lengths_from_positions(motion.positions)
    points = fit_bone_lengths(motion.positions, lengths)
    bvh = build_bvh(points, lengths, motion.fps)
    steps = np.abs(np.diff(bvh.motion[:, 3:], axis=0))
    assert steps.max() < 180.0
    assert np.percentile(steps[1:].max(axis=1), 99) < 10.0  # frame 0 is the T-pose
    yaw = bvh.motion[:, 5]  # ZXY: the root's Yrotation, where the actor's turn shows
    assert np.ptp(yaw) > 150


def test_non_rigid_input_keeps_bone_lengths_and_directions(
    caplog: pytest.LogCaptureFixture,
) -> None:
    from tbha_core.bvh_write import build_bvh, fit_bone_lengths

    points, lengths = random_poses(np.random.default_rng(2), 50, 1.8)
    noisy = points + np.random.default_rng(0).normal(scale=0.01, size=points.shape)
    with caplog.at_level(logging.WARNING, logger="tbha_core.bvh_write"):
        bvh = build_bvh(noisy, lengths, 30.0, units="m")
    assert "differ from the bone lengths" in caplog.text
    np.testing.assert_allclose(our_points(bvh, "m"), fit_bone_lengths(noisy, lengths), atol=1e-12)


def test_missing_joints_hold_the_last_known_rotation() -> None:
    from tbha_core.bvh_write import build_bvh

    points, lengths = random_poses(np.random.default_rng(9), 40, 1.8)
    holed = points.copy()
    holed[10:15, 6] = np.nan  # right hand unknown: the elbow keeps its rotation
    holed[:3, 0] = np.nan  # hip unknown at the start: first known position
    bvh = build_bvh(holed, lengths, 30.0, units="m")
    assert np.all(np.isfinite(bvh.motion))
    elbow = bvh.channel_start[bvh.index("RightElbow")]
    np.testing.assert_allclose(
        bvh.motion[10:15, elbow : elbow + 3],
        np.repeat(bvh.motion[9:10, elbow : elbow + 3], 5, axis=0),
    )
    np.testing.assert_allclose(bvh.motion[:3, :3], np.repeat(points[3:4, 0], 3, axis=0))
    fk = our_points(bvh, "m")
    good = np.ones(40, dtype=bool)
    good[:3] = good[10:15] = False
    np.testing.assert_allclose(fk[good], points[good], atol=1e-9)


def test_write_errors(tmp_path: Path) -> None:
    from tbha_core.bvh_write import build_bvh, write_bvh
    from tbha_core.errors import InputError, OutputError

    points, lengths = random_poses(np.random.default_rng(1), 2, 1.8)
    with pytest.raises(InputError, match="units"):
        build_bvh(points, lengths, 30.0, units="km")
    with pytest.raises(InputError, match="rotation_order"):
        build_bvh(points, lengths, 30.0, rotation_order="XXY")
    with pytest.raises(InputError, match="fps"):
        build_bvh(points, lengths, 0.0)
    with pytest.raises(ValueError, match="points"):
        build_bvh(points[:, :15], lengths, 30.0)
    with pytest.raises(InputError, match="hip"):
        build_bvh(np.full_like(points, np.nan), lengths, 30.0)
    with pytest.raises(OutputError):
        write_bvh(tmp_path / "no" / "such" / "folder.bvh", points, lengths, 30.0)
    target = tmp_path / "keep.bvh"
    target.write_text("old")
    with pytest.raises(InputError):
        write_bvh(target, points, lengths, 30.0, units="km")
    assert target.read_text() == "old"


def test_our_export_loads_back_as_the_same_motion(
    tmp_path: Path,
    walk_points: tuple[np.ndarray, np.ndarray, float],
) -> None:
    from tbha_core.bvh_write import write_bvh
    from tbha_core.motion_io import load_motion

    points, lengths, fps = walk_points
    write_bvh(tmp_path / "ours.bvh", points, lengths, fps)
    back = load_motion(tmp_path / "ours.bvh")
    assert back.fps == fps
    shift = back.positions - points  # the same, up to where the floor is put
    np.testing.assert_allclose(shift[..., [0, 2]], 0.0, atol=1e-5)
    assert np.ptp(shift[..., 1]) < 1e-5
