"""The suit wearer's 3D shape and where the blocks are sewn (method.md §1).

The body is a set of solid primitives hung on the 16 joint centres of a pose:

- round cones (a sphere swept along a segment with a linearly changing radius) for the neck,
  the shoulder yoke, upper arms, forearms, hands, thighs, shanks and feet (the foot points
  forward from the ankle);
- ellipsoids for the pelvis, abdomen and chest (wider at shoulders and hips) and the head.

Radii are fractions of the stature times the build factor. The suit is white; face and hands
are skin; the top and back of the head are black hair (the head's "block").

Block placement (a square of side ``block_size`` sewn on the surface, surface-conforming):

- torso blocks (hip, chest, neck) sit on the front of the torso at the joint's height: the
  centre is where the ray from the joint along the torso's forward direction leaves the body;
- limb blocks (shoulders, hips, elbows, hands, knees, feet) face the body's forward direction
  projected perpendicular to the limb (upper body forward for the arms, pelvis forward for
  the legs), blended towards "up" when the limb itself points forward; the centre is where
  the ray from the joint along that normal leaves the body. Shoulder: front of the shoulder on
  the upper arm; r/l hip: front of the top of the thigh; elbow: front of the elbow,
  turning to the outside of the arm (perpendicular to the bend plane) as the elbow bends, fully
  at 100 degrees, so a bent forearm does not bury it;
  hand: back of the wrist; knee: the kneecap (outside of the bend when bent); foot: the front
  of the ankle.
- each block's square is oriented by its normal and the limb (or torso) axis.

The head's block is the hair: its reported centre is the point of the head's surface under
the centroid of the hair visible in the frame, which is what a tracker of the dark blob
finds. Seen from the front the hair is a crescent, so that point may lie on the forehead;
it moves over the head as the actor turns. When no hair is in view it is the middle of the
hair (up and back from the head's centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbha_core.render.geometry import Cone, Ellipsoid, Primitive, exit_point
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS
from tbha_core.surface import ELBOW_TURN_DEG, FOOT_BLOCK_RISE

# Materials (indices into the palette built by the rasteriser).
MAT_SUIT, MAT_SKIN, MAT_HAIR, MAT_EYE, MAT_LIP = 0, 1, 2, 3, 4
MAT_BLOCK0 = 8  # MAT_BLOCK0 + joint index = that joint's block

_J = INDEX


@dataclass(frozen=True, slots=True)
class Block:
    """One block sewn on the surface (world frame, metres).

    centre on the surface, normal n (unit, outwards), axis a (unit, along the limb, in the
    block's plane), half side ``half``; drawn on the primitives named in ``hosts``.
    """

    joint: int
    centre: np.ndarray
    n: np.ndarray
    a: np.ndarray
    half: float
    hosts: tuple[str, ...]

    def moved(self, R: np.ndarray, t: np.ndarray) -> Block:
        """The same block in another frame (``R @ x + t``)."""
        return Block(self.joint, R @ self.centre + t, R @ self.n, R @ self.a, self.half, self.hosts)


@dataclass(frozen=True, slots=True)
class BodyShape:
    """Sizes of the body for an actor of ``height`` metres and girth ``build``."""

    height: float
    build: float = 1.0
    block_size: float | None = None

    @property
    def block_half(self) -> float:
        return 0.5 * (self.block_size if self.block_size is not None else 0.04 * self.height)

    def r(self, fraction: float) -> float:
        """A girth: ``fraction`` of the height times the build factor."""
        return fraction * self.height * self.build


def estimate_height(positions: np.ndarray) -> float:
    """Stature (m) from joint positions ``(F, 16, 3)``, from the legs.

    Hip joint -> knee -> ankle is 0.491 of the stature in :func:`tbha_core.skeleton.rest_pose`
    (Drillis & Contini). The legs are the most consistent chain across motion sources: BVH
    skeletons put the neck and head joints in quite different places.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, N_JOINTS, 3)

    def chain(names: tuple[str, ...]) -> np.ndarray:
        idx = [_J[n] for n in names]
        return np.sum(
            [np.linalg.norm(p[:, idx[k + 1]] - p[:, idx[k]], axis=-1) for k in range(len(idx) - 1)],
            axis=0,
        )

    legs = 0.5 * (chain(("r_hip", "r_knee", "r_foot")) + chain(("l_hip", "l_knee", "l_foot")))
    h = float(np.median(legs)) / 0.491
    if not np.isfinite(h) or h <= 0.3:
        raise ValueError("cannot estimate the actor's height: the leg bones are degenerate")
    return h


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        return np.array([0.0, 1.0, 0.0]) if fallback is None else fallback
    return v / n


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The part of ``v`` perpendicular to the unit vector ``axis``."""
    return v - float(v @ axis) * axis


@dataclass(frozen=True, slots=True)
class Frames:
    """Body directions of one pose (world, unit vectors)."""

    up_torso: np.ndarray  # hip -> neck
    fwd_upper: np.ndarray  # forward of the chest (from the shoulders)
    left_upper: np.ndarray
    fwd_pelvis: np.ndarray  # forward of the pelvis (from the hip joints)
    left_pelvis: np.ndarray
    up_head: np.ndarray
    fwd_head: np.ndarray
    up_pelvis: np.ndarray  # hip -> chest
    up_chest: np.ndarray  # chest -> neck


def body_frames(p: np.ndarray) -> Frames:
    """Forward/left/up directions of the chest, pelvis and head of pose ``p`` (16, 3)."""
    up = _unit(p[_J["neck"]] - p[_J["hip"]])
    up_c = _unit(p[_J["neck"]] - p[_J["chest"]], up)
    left_u = _unit(_perp(p[_J["l_shoulder"]] - p[_J["r_shoulder"]], up_c), np.array([1.0, 0, 0]))
    fwd_u = _unit(np.cross(left_u, up_c))
    up_p = _unit(p[_J["chest"]] - p[_J["hip"]], up)
    left_p = _unit(_perp(p[_J["l_hip"]] - p[_J["r_hip"]], up_p), left_u)
    fwd_p = _unit(np.cross(left_p, up_p))
    up_h = _unit(p[_J["head"]] - p[_J["neck"]], up)
    fwd_h = _unit(_perp(fwd_u, up_h), fwd_u)
    return Frames(up, fwd_u, left_u, fwd_p, left_p, up_h, fwd_h, up_p, up_c)


def _orthonormal(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rows (x', y', z') with y' = y, x' = x made perpendicular, z' = x' cross y'."""
    y = _unit(y)
    x = _unit(_perp(x, y), np.array([1.0, 0, 0]))
    return np.stack([x, y, np.cross(x, y)])


def _ellipsoid(
    c: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    radii: tuple[float, float, float],
    material: int,
    name: str,
) -> Ellipsoid:
    """Ellipsoid with axes (x, y, x cross y) re-orthogonalised around y."""
    y = _unit(y)
    x = _unit(_perp(x, y), np.array([1.0, 0, 0]))
    z = np.cross(x, y)
    return Ellipsoid(c, np.stack([x, y, z]), np.array(radii, dtype=float), material, name)


def primitives(p: np.ndarray, shape: BodyShape) -> list[Primitive]:
    """The solid pieces of the body in pose ``p`` (16, 3), world metres."""
    H, r = shape.height, shape.r
    fr = body_frames(p)
    J = {n: p[i] for i, n in enumerate(JOINTS)}
    prims: list[Primitive] = []
    add = prims.append

    # Torso: pelvis -> waist -> chest, round cones with an elliptical cross-section (depth
    # ``kd`` of the width) and flattened ends, plus the shoulder yoke.
    lower = np.stack([fr.left_pelvis, fr.up_pelvis, fr.fwd_pelvis])
    upper = np.stack([fr.left_upper, fr.up_chest, fr.fwd_upper])
    mid = _orthonormal(0.5 * (fr.left_pelvis + fr.left_upper), fr.up_torso)
    waist = J["hip"] + 0.52 * (J["chest"] - J["hip"])
    kd = np.array([1.0, 0.6, 0.66])
    add(
        Cone(
            J["hip"] - fr.up_pelvis * 0.012 * H,
            waist,
            r(0.097),
            r(0.077),
            MAT_SUIT,
            "pelvis",
            lower,
            kd * [1.0, 0.75, 1.0],
        )
    )
    add(Cone(waist, J["chest"], r(0.077), r(0.085), MAT_SUIT, "abdomen", mid, kd))
    add(
        Cone(
            J["chest"],
            J["chest"] + 0.55 * (J["neck"] - J["chest"]),
            r(0.085),
            r(0.088),
            MAT_SUIT,
            "chest",
            upper,
            kd,
        )
    )
    sh_in = 0.55
    add(
        Cone(
            J["r_shoulder"] + sh_in * (J["neck"] - J["r_shoulder"]) - fr.up_torso * 0.01 * H,
            J["r_shoulder"],
            r(0.036),
            r(0.032),
            MAT_SUIT,
            "r_yoke",
        )
    )
    add(
        Cone(
            J["l_shoulder"] + sh_in * (J["neck"] - J["l_shoulder"]) - fr.up_torso * 0.01 * H,
            J["l_shoulder"],
            r(0.036),
            r(0.032),
            MAT_SUIT,
            "l_yoke",
        )
    )
    # Neck and head.
    add(
        Cone(
            J["neck"] - fr.up_torso * 0.02 * H,
            J["neck"] + 0.55 * (J["head"] - J["neck"]),
            r(0.031),
            r(0.029),
            MAT_SUIT,
            "neck",
        )
    )
    add(
        _ellipsoid(
            J["head"] + fr.fwd_head * 0.004 * H,
            np.cross(fr.up_head, fr.fwd_head),
            fr.up_head,
            (0.047 * H, 0.063 * H, 0.056 * H),
            MAT_SKIN,
            "head",
        )
    )

    for s in ("r", "l"):
        sh, el, wr = J[f"{s}_shoulder"], J[f"{s}_elbow"], J[f"{s}_hand"]
        add(Cone(sh, el, r(0.030), r(0.0235), MAT_SUIT, f"{s}_upper_arm"))
        add(Cone(el, wr, r(0.0225), r(0.0165), MAT_SUIT, f"{s}_forearm"))
        d = _unit(wr - el)
        add(Cone(wr + d * 0.012 * H, wr + d * 0.075 * H, r(0.017), r(0.014), MAT_SKIN, f"{s}_hand"))

        hp, kn, an = J[f"{s}_hip"], J[f"{s}_knee"], J[f"{s}_foot"]
        add(Cone(hp, kn, r(0.050), r(0.034), MAT_SUIT, f"{s}_thigh"))
        add(Cone(kn, an, r(0.032), r(0.019), MAT_SUIT, f"{s}_shank"))
        shank_up = _unit(kn - an)
        fwd = _unit(_perp(fr.fwd_pelvis, shank_up), fr.fwd_pelvis)
        heel = an - shank_up * 0.018 * H - fwd * 0.014 * H
        toe = an + fwd * 0.100 * H - shank_up * 0.026 * H
        side = _unit(np.cross(shank_up, fwd))
        foot_frame = np.stack([side, shank_up, np.cross(side, shank_up)])
        add(
            Cone(
                heel,
                toe,
                r(0.019),
                r(0.016),
                MAT_SUIT,
                f"{s}_foot",
                foot_frame,
                np.array([1.2, 0.75, 1.0]),
            )
        )
    return prims


# Block hosts: the primitives a block is drawn on, and (first entries up to PLACE_ON) the ones
# whose surface its centre is placed on.
_HOSTS: dict[str, tuple[str, ...]] = {
    "hip": ("pelvis", "abdomen"),
    "chest": ("chest", "abdomen"),
    "neck": ("neck", "chest", "r_yoke", "l_yoke"),
    "head": ("head",),
}
_PLACE_ON: dict[str, int] = {"hip": 2, "chest": 2, "neck": 2, "head": 1}
for _s in ("r", "l"):
    _HOSTS[f"{_s}_shoulder"] = (f"{_s}_upper_arm", f"{_s}_yoke", "chest")
    _HOSTS[f"{_s}_elbow"] = (f"{_s}_upper_arm", f"{_s}_forearm")
    _HOSTS[f"{_s}_hand"] = (f"{_s}_forearm", f"{_s}_hand")
    _HOSTS[f"{_s}_hip"] = (f"{_s}_thigh", "pelvis")
    _HOSTS[f"{_s}_knee"] = (f"{_s}_thigh", f"{_s}_shank")
    _HOSTS[f"{_s}_foot"] = (f"{_s}_shank", f"{_s}_foot")
    _PLACE_ON.update(
        {
            f"{_s}_shoulder": 3,
            f"{_s}_elbow": 2,
            f"{_s}_hand": 2,
            f"{_s}_hip": 2,
            f"{_s}_knee": 2,
            f"{_s}_foot": 1,
        }
    )


def hosts_of(joint: str) -> tuple[str, ...]:
    return _HOSTS[joint]


def _limb_normal(axis: np.ndarray, fwd: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Forward projected perpendicular to the limb, blended to "up" when the limb points forward."""
    f = _perp(fwd, axis)
    w = max(0.0, 0.6 - float(np.linalg.norm(f)))
    return _unit(f + 2.0 * w * _perp(up, axis), _unit(_perp(up, axis)))


def _surface(
    origin: np.ndarray, d: np.ndarray, hosts: list[Primitive]
) -> tuple[np.ndarray, np.ndarray]:
    """Where the ray from ``origin`` along ``d`` leaves the union of ``hosts``: (point, normal)."""
    best: tuple[float, np.ndarray] | None = None
    for prim in hosts:
        hit = exit_point(origin, d, prim)
        if hit is not None and (best is None or hit[0] > best[0]):
            best = hit
    if best is None:
        return origin.copy(), d
    return origin + best[0] * d, best[1]


def blocks(p: np.ndarray, shape: BodyShape, prims: list[Primitive]) -> list[Block]:
    """The 15 joint blocks and the hair (head) of pose ``p``, in joint order, world metres."""
    fr = body_frames(p)
    by_name = {q.name: q for q in prims}
    J = {n: p[i] for i, n in enumerate(JOINTS)}
    out: list[Block] = []
    half = shape.block_half
    for j, name in enumerate(JOINTS):
        hosts = _HOSTS[name]
        if name == "head":
            head = by_name["head"]
            centre = head.c if isinstance(head, Ellipsoid) else J["head"]
            d = _unit(fr.up_head * 0.75 - fr.fwd_head * 0.66)
            c, n = _surface(centre, d, [head])
            out.append(Block(j, c, n, _unit(_perp(fr.fwd_head, n)), half, hosts))
            continue
        if name in ("hip", "chest", "neck"):
            n = fr.fwd_pelvis if name == "hip" else fr.fwd_upper
            axis = fr.up_torso
        else:
            side, part = name.split("_")
            if part == "shoulder":
                axis = _unit(J[f"{side}_elbow"] - J[name])
                n = _limb_normal(axis, fr.fwd_upper, fr.up_torso)
            elif part == "hip":
                axis = _unit(J[f"{side}_knee"] - J[name])
                n = _limb_normal(axis, fr.fwd_pelvis, fr.up_torso)
            elif part == "hand":
                axis = _unit(J[name] - J[f"{side}_elbow"])
                n = _limb_normal(axis, fr.fwd_upper, fr.up_torso)
            elif part == "foot":
                axis = _unit(J[f"{side}_knee"] - J[name])
                n = _limb_normal(axis, fr.fwd_pelvis, fr.up_torso)
            elif part == "elbow":
                upper = _unit(J[name] - J[f"{side}_shoulder"])
                lower = _unit(J[f"{side}_hand"] - J[name])
                axis = _unit(upper + lower, upper)
                n0 = _limb_normal(axis, fr.fwd_upper, fr.up_torso)
                # As the elbow bends, the block turns from the front towards the outside of the
                # arm (perpendicular to the bend plane), so the bent forearm does not bury it.
                cross = np.cross(upper, lower)
                angle = float(np.arctan2(np.linalg.norm(cross), float(upper @ lower)))
                outward = fr.left_upper if side == "l" else -fr.left_upper
                lateral = _unit(_perp(cross, axis), _unit(_perp(outward, axis)))
                if float(lateral @ outward) < 0:
                    lateral = -lateral
                w = min(1.0, angle / np.radians(ELBOW_TURN_DEG))
                n = _unit((1.0 - w) * n0 + w * lateral, n0)
            else:  # knee: the kneecap
                upper = _unit(J[name] - J[f"{side}_hip"])
                lower = _unit(J[f"{side}_foot"] - J[name])
                axis = _unit(upper + lower, upper)
                n0 = _limb_normal(axis, fr.fwd_pelvis, fr.up_torso)
                outside = _perp(upper - lower, axis)  # away from the bend
                bend = float(np.linalg.norm(np.cross(upper, lower)))
                w = min(1.0, bend / 0.26)  # fully the bend's outside beyond ~15 degrees
                n = _unit((1 - w) * n0 + w * _unit(outside, n0))
                if float(n @ n0) < 0:  # a knee bent forwards: keep the front
                    n = n0
        origin = J[name]
        if name not in ("hip", "chest", "neck"):
            n = _unit(_perp(n, axis), n)
        if name.endswith("foot"):
            origin = origin + axis * FOOT_BLOCK_RISE * shape.height
        c, normal = _surface(origin, n, [by_name[h] for h in hosts[: _PLACE_ON[name]]])
        a = _unit(_perp(axis, normal), _unit(np.cross(normal, fr.left_upper)))
        out.append(Block(j, c, normal, a, half, hosts))
    return out
