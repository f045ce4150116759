"""What the BVH tests (tests/test_bvh.py) and the BVH fuzzer (tests/test_fuzz_bvh.py) both
need: random 16-joint poses to write, and our 16 joints read back from a file we wrote."""

from __future__ import annotations

import numpy as np

from tbha_core.bvh import BvhMotion, world_pose
from tbha_core.bvh_write import WRITE_UNITS
from tbha_core.skeleton import BONES, prior_bone_lengths

#: The generic export's joints at our 16 joints, in skeleton.JOINTS order.
OUR_NAMES = (
    "Hips", "Chest", "Neck", "Head", "RightShoulder", "RightElbow", "RightWrist",
    "LeftShoulder", "LeftElbow", "LeftWrist", "RightHip", "RightKnee", "RightAnkle",
    "LeftHip", "LeftKnee", "LeftAnkle",
)  # fmt: skip


def random_poses(
    rng: np.random.Generator, n: int, height: float = 1.75
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` poses (n, 16, 3) metres with the prior bone lengths of an actor ``height`` m
    tall (returned too, (16,)), the hip anywhere near the origin and every bone pointing in
    a random direction."""
    lengths = prior_bone_lengths(height)
    p = np.zeros((n, 16, 3))
    p[:, 0] = rng.normal(size=(n, 3))
    for parent, child in BONES:
        d = rng.normal(size=(n, 3))
        p[:, child] = p[:, parent] + d / np.linalg.norm(d, axis=1, keepdims=True) * lengths[child]
    return p, lengths


def our_points(bvh: BvhMotion, units: str) -> np.ndarray:
    """Forward kinematics of a file we wrote (the generic tree), at our 16 joints, back in
    metres (F, 16, 3); the head is the middle of its joint and its End Site."""
    pose = world_pose(bvh)
    points = pose.positions[:, [bvh.index(n) for n in OUR_NAMES]]
    head_end = bvh.end_site_parents.index(bvh.index("Head"))
    points[:, 3] = 0.5 * (points[:, 3] + pose.end_sites[:, head_end])
    return points * WRITE_UNITS[units]
