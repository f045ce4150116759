"""Blocks on the body's surface, not at the joint centres (ours).

The suit's blocks are sewn on the body's surface: the chest block sits some 10 cm in front of
the chest's joint centre, the knee block on the kneecap, the head "block" is the hair on top
of the head. The tracker finds the blocks, so every image point is off its joint by the
body's girth there, in a direction that turns with the body and the limbs; distances between
blocks are then not bone lengths. Given a reconstruction, each block's offset is predicted
from the pose (depth from anthropometric girths scaled by the actor's height; direction: the
body's front made perpendicular to the limb, the head's up for the hair) and the image points
are moved to where the joint centres would project, for the reconstruction to run again.

Measured on rendered clips with the real tracker (MPJPE): with all offsets predicted from
the true pose this takes a CMU walk from 69 to 39 mm; predicted from the reconstruction
itself, 69 to 46 mm, but a wave from 42 to 79 mm, whose straight standing legs flip depth
under the moved points. Correcting only the limbs' blocks beyond the shoulders and hip
joints (:data:`LIMB_BLOCKS`; the torso fit models the trunk's blocks itself) takes the walk
from 72 to 57 mm and leaves the wave at 35 mm, the march 34 -> 44 mm, jumping jacks
29 -> 34 mm: even on average, but it brings the walk within 60 mm
(``ReconstructOptions.surface_correction``, on by default). The head's hair, corrected too
(:data:`HEAD_UP`), takes the head's own error on rendered clips from 98 to 57 mm (CMU walk)
and 57 to 20 mm (wave). The foot block sits up the shin (:data:`FOOT_BLOCK_RISE`) and the
elbow's turns outward as the arm bends (:data:`ELBOW_TURN_DEG`): predicted from the true pose,
the feet blocks then project 1.3 px from the rendered ones instead of 8 (walk), the elbows
0.4-0.7 px instead of 3-11 (walk, boxing); the suite's 3D mean moved 67.7 -> 67.5 mm.

The same model predicts each block's area in the image (:func:`block_areas`), which the
depth programme weighs against the tracker's measurement (:mod:`tbha_core.ambiguity`), and
where the tracker finds a hand's or foot's block turned from the camera: the centroid of its
seen part (:func:`seen_offsets`), 1-3 px nearer the limb's middle than its centre. Moving
the image points by that too took the 38 rendered cases' 3D from 60.2 to 60.0 mm.
"""

from __future__ import annotations

import numpy as np

from tbha_core.camera import Camera
from tbha_core.limits import chest_forward, pelvis_forward
from tbha_core.skeleton import INDEX, JOINTS

#: Depth of each block in front of its joint centre, as a fraction of stature: the half-depth
#: of the trunk at the pelvis, chest and neck, the limb's radius elsewhere, the skull's for the
#: head (the hair on top).
SURFACE_DEPTH: dict[str, float] = {
    "hip": 0.055,
    "chest": 0.055,
    "neck": 0.035,
    "head": 0.055,
    "shoulder": 0.028,
    "elbow": 0.022,
    "hand": 0.016,
    "hip_joint": 0.045,
    "knee": 0.030,
    "foot": 0.025,
}

#: The side of the suit's square blocks, as a fraction of stature (7 cm on a 1.75 m actor).
BLOCK_SIDE = 0.04

#: The foot block sits this far (fraction of stature) up the shin from the ankle joint, just
#: above the instep, where the shin leaves the foot (the suit's placement; the renderer's too).
FOOT_BLOCK_RISE = 0.02

#: Each limb joint's segment axis, averaged over the listed (from, to) pairs of its side.
_AXES: dict[str, tuple[tuple[str, str], ...]] = {
    "shoulder": (("shoulder", "elbow"),),
    "elbow": (("shoulder", "elbow"), ("elbow", "hand")),
    "hand": (("elbow", "hand"),),
    "hip": (("hip", "knee"),),
    "knee": (("hip", "knee"), ("knee", "foot")),
    "foot": (("knee", "foot"),),
}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + 1e-12)


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


#: The head's "block" is the centroid of the hair in view, on the head's surface: measured on
#: rendered clips about 5 cm up the neck-head line and 9 cm toward the camera from the head's
#: centre; its direction is taken as this much up for one toward the camera.
HEAD_UP = 0.6

#: The blocks corrected by default: the head's and those on the limbs beyond the shoulders
#: and hip joints.
#: Their offsets turn with the limbs and break the bone lengths most; the trunk's blocks
#: barely matter (all of them sit a similar depth toward a camera the actor faces) and their
#: predicted direction is the least sure.
LIMB_BLOCKS: tuple[str, ...] = (
    "head",
    "r_elbow",
    "l_elbow",
    "r_hand",
    "l_hand",
    "r_knee",
    "l_knee",
    "r_foot",
    "l_foot",
)


#: The elbow's block turns from the front of the arm to its outside (perpendicular to the bend
#: plane) as the elbow bends, fully at this angle, so that the bent forearm does not bury it.
ELBOW_TURN_DEG = 100.0


def _elbow_turn(p: np.ndarray, side: str, axis: np.ndarray, front: np.ndarray) -> np.ndarray:
    """(F, 3) the elbow block's direction: ``front`` turned toward the arm's outside by the
    elbow's bend (see :data:`ELBOW_TURN_DEG`)."""
    upper = _unit(p[:, INDEX[f"{side}_elbow"]] - p[:, INDEX[f"{side}_shoulder"]])
    lower = _unit(p[:, INDEX[f"{side}_hand"]] - p[:, INDEX[f"{side}_elbow"]])
    cross = np.cross(upper, lower)
    bend = np.arctan2(np.linalg.norm(cross, axis=-1), np.sum(upper * lower, axis=-1))
    outward = p[:, INDEX["l_shoulder"]] - p[:, INDEX["r_shoulder"]]
    if side == "r":
        outward = -outward
    lateral = _perp(cross, axis)
    flat = np.linalg.norm(lateral, axis=-1, keepdims=True) < 1e-6  # a straight arm: no plane
    lateral = _unit(np.where(flat, _perp(outward, axis), lateral))
    # the outside of the arm; where the bend's plane holds the shoulders' line (a wave's
    # forearm raised beside the head) both sides are as far out, and the block is taken on
    # the front, where the suit shows it: a block on the back is not seen to be measured
    out_score = np.sum(lateral * _unit(outward), axis=-1, keepdims=True)
    out_score = out_score + 0.3 * np.sum(lateral * front, axis=-1, keepdims=True)
    lateral *= np.where(out_score < 0, -1.0, 1.0)
    w = np.minimum(1.0, bend / np.radians(ELBOW_TURN_DEG))[:, None]
    turned = (1.0 - w) * front + w * lateral
    ok = np.linalg.norm(turned, axis=-1, keepdims=True) > 1e-9
    return _unit(np.where(ok, _perp(turned, axis), front))


def block_offsets(
    points: np.ndarray, height: float, joints: tuple[str, ...] | None = LIMB_BLOCKS
) -> np.ndarray:
    """Predicted block-minus-joint vectors (F, 16, 3), metres, of poses ``points`` (F, 16, 3)
    in any frame (the camera's for the head, whose hair in view turns toward it); zero for
    joints not in ``joints`` (None: all)."""
    return _surface(points, height, joints)[0]


#: The blocks whose seen centroid is modelled (:func:`seen_offsets`): on the rendered clips it
#: brought the hands' and feet's image points nearer their joints (yaw 30°: hands 3.3 -> 1.0
#: px, feet 5.3 -> 3.7 px, median), but not the elbows' (a block on a bent joint, not round a
#: limb: unchanged or worse) nor the knees' (yaw 60°: 0.3 -> 2.5 px).
SEEN_SHIFT = ("r_hand", "l_hand", "r_foot", "l_foot")


def seen_offsets(
    points: np.ndarray, height: float, side: float, joints: tuple[str, ...] | None = LIMB_BLOCKS
) -> np.ndarray:
    """:func:`block_offsets` to where the tracker finds each limb block: the centroid of the
    part of it that is seen, for camera-frame poses ``points`` and blocks of ``side`` metres.

    A block sewn round a limb of radius r and turned from the line of sight shows the part of
    its arc that faces the camera, and the parts nearer the line of sight show larger: its
    seen centroid lies toward the limb's middle in the image, r·sin θ·(1 − cos a) from its
    centre's image for a turn θ and half-arc a, 1-3 px at 720p for a limb seen from 30°
    (the rendered clips' hands and feet). Only the blocks in :data:`SEEN_SHIFT` move; the
    others keep their offsets.
    """
    off, normal, axis = _surface(points, height, joints)
    b = np.asarray(points, dtype=float) + off
    view = -b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-9)  # to the camera
    u = _unit(view - np.sum(view * axis, axis=-1, keepdims=True) * axis)  # across, to camera
    w = np.cross(axis, u)  # across the limb, in the image
    centre = np.arctan2(np.sum(normal * w, axis=-1), np.sum(normal * u, axis=-1))
    r = np.array([_limb_radius(name) for name in JOINTS]) * height
    half = 0.5 * side / np.where(r > 0, r, 1.0)
    hi = np.minimum(centre + half, 0.5 * np.pi)
    lo = np.maximum(centre - half, -0.5 * np.pi)
    shift = np.where(hi > lo, r * (0.5 * (np.sin(hi) + np.sin(lo)) - np.sin(centre)), 0.0)
    use = np.isin(np.array(JOINTS), [j for j in SEEN_SHIFT if joints is None or j in joints])
    limb = (r > 0) & (np.linalg.norm(axis, axis=-1) > 0.5)
    return off + np.where((use & limb)[..., None], shift[..., None] * w, 0.0)


def block_areas(points: np.ndarray, height: float, f: float, side: float) -> np.ndarray:
    """(F, 16) each block's predicted area in the image, pixels, of camera-frame poses
    ``points``, for square blocks of ``side`` metres: turned by its normal
    (:func:`block_offsets`' directions) and seen at its distance.

    A block's image grows with the inverse square of its distance and shrinks as it turns
    away, so its measured area tells a limb raised toward the camera from one raised away,
    the two depth roots that look alike (the head's hair is not a square: its entry is
    meaningless). The trunk's blocks are taken as flat (the visible share is the cosine of
    the turn); a limb's is sewn round the limb (radius r, the surface depth): along the limb
    it is foreshortened by the limb's slant to the line of sight, across it shows the part
    of its arc (angle ``side / r``) that faces the camera, so that a block turned edge-on
    still shows a third of itself (a wrist's at 90°) and one turned fully away none.

    The blocks turn up smoothly here as a limb points forward (``_surface``'s ``smooth``),
    as the rendered suit's do, while :func:`block_offsets` keeps the switch: the smooth turn
    in the offsets too moved the suite's 3D by nothing and took a minute-long squat on
    projected truth from 49 to 95 mm; in the areas it took the 38 rendered cases from 66.2 to
    65.1 mm (the squat from 20° above 140 -> 120 mm).
    """
    off, normal, axis = _surface(points, height, None, smooth=True)
    b = np.asarray(points, dtype=float) + off
    dist = np.linalg.norm(b, axis=-1, keepdims=True)
    view = -b / np.maximum(dist, 1e-9)  # toward the camera
    flat = np.maximum(0.0, np.sum(normal * view, axis=-1)) * side * side
    # limbs: the view split along the limb's axis and across it
    along = np.sum(view * axis, axis=-1, keepdims=True)
    across = view - along * axis
    slant = np.linalg.norm(across, axis=-1)  # sine of the view's angle to the axis
    theta = np.arccos(
        np.clip(np.sum(normal * across, axis=-1) / np.maximum(slant, 1e-9), -1.0, 1.0)
    )
    r = np.array([_limb_radius(name) for name in JOINTS]) * height
    half = 0.5 * side / np.where(r > 0, r, 1.0)  # half the block's arc, radians
    hi = np.minimum(half, theta + 0.5 * np.pi) - theta  # the arc's part facing the camera
    lo = np.maximum(-half, theta - 0.5 * np.pi) - theta
    chord = np.where(hi > lo, r * (np.sin(hi) - np.sin(lo)), 0.0)
    wrapped = side * slant * chord
    area = np.where(r > 0, wrapped, flat)
    z = np.maximum(b[..., 2], 1e-3)
    return area * f * f * dist[..., 0] / z**3


def _limb_radius(name: str) -> float:
    """The limb's radius (fraction of stature) a limb block is sewn round; 0 on the trunk."""
    if "_" not in name:
        return 0.0
    part = name.split("_")[1]
    return SURFACE_DEPTH["hip_joint" if part == "hip" else part]


def _surface(
    points: np.ndarray, height: float, joints: tuple[str, ...] | None, smooth: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Block offsets (F, 16, 3) (zero outside ``joints``), every block's unit normal, and the
    limb blocks' limb axes (zero on the trunk).

    A limb block faces the body's front made perpendicular to the limb, and up when the limb
    itself points forward: switched there (< 0.3 of the front left), or with ``smooth``
    blended in as the limb turns forward (from 0.6), as the suit's blocks turn.
    """
    p = np.asarray(points, dtype=float)
    up = _unit(p[:, INDEX["neck"]] - p[:, INDEX["hip"]])
    fwd = {"upper": _unit(chest_forward(p)), "pelvis": _unit(pelvis_forward(p))}
    out = np.zeros_like(p)
    normals = np.zeros_like(p)
    axes = np.zeros_like(p)
    for j, name in enumerate(JOINTS):
        if name in ("hip", "chest", "neck"):
            n = fwd["pelvis"] if name == "hip" else fwd["upper"]
            depth = SURFACE_DEPTH[name]
        elif name == "head":
            # the hair in view: the top of the head turned toward the camera (camera frame)
            n = _unit(HEAD_UP * _unit(p[:, j] - p[:, INDEX["neck"]]) - _unit(p[:, j]))
            depth = SURFACE_DEPTH[name]
        else:
            side, part = name.split("_")
            axis = np.zeros_like(p[:, j])
            for a, b in _AXES[part]:
                axis += _unit(p[:, INDEX[f"{side}_{b}"]] - p[:, INDEX[f"{side}_{a}"]])
            axis = _unit(axis)
            front = fwd["upper"] if part in ("shoulder", "elbow", "hand") else fwd["pelvis"]
            n = _perp(front, axis)
            if smooth:
                w = np.maximum(0.0, 0.6 - np.linalg.norm(n, axis=-1, keepdims=True))
                n = _unit(n + 2.0 * w * _perp(up, axis))
            else:
                pointing = np.linalg.norm(n, axis=-1, keepdims=True) < 0.3  # limb points forward
                n = _unit(np.where(pointing, _perp(up, axis), n))
            if part == "elbow":
                n = _elbow_turn(p, side, axis, n)
            depth = SURFACE_DEPTH["hip_joint" if part == "hip" else part]
            axes[:, j] = axis
        normals[:, j] = n
        if name.endswith("foot"):  # up the shin (axis: knee to foot) before the surface
            n = n * depth - axis * FOOT_BLOCK_RISE
            depth = 1.0
        if joints is None or name in joints:
            out[:, j] = depth * height * n
    return out, normals, axes


def joint_pixels(
    uv: np.ndarray, points: np.ndarray, offsets: np.ndarray, camera: Camera
) -> np.ndarray:
    """Image points (F, 16, 2) moved from the blocks to the joint centres.

    ``points`` (F, 16, 3): the reconstruction (camera frame), which sits on the blocks;
    ``offsets`` from :func:`block_offsets`. Points where the move is undefined stay.
    """
    moved = camera.project_camera(points - offsets) - camera.project_camera(points)
    out = np.array(uv, dtype=float) + moved
    keep = ~np.all(np.isfinite(out), axis=-1)
    out[keep] = np.asarray(uv, dtype=float)[keep]
    return out
