"""Joint limits: the anatomical rules that resolve the depth ambiguity (method.md §5).

Each rule is a smooth *violation* in [0, ~1]: 0 for a possible pose, growing as the pose
becomes impossible. They are vectorised over leading axes and used both to score the two
ray–sphere roots (:mod:`tbha_core.ambiguity`) and as penalties of the whole-clip refinement
(:mod:`tbha_core.refine`).

- Knees do not bend forward: with thigh ``a`` (hip → knee), shin ``b`` (knee → foot) and the
  pelvis' left axis ``x`` (right hip → left hip), a real knee has ``(a × b)·x >= 0``.
- Elbows do not hyperextend, and a hanging forearm does not point backwards: with upper arm
  ``a``, forearm ``b`` and the shoulders' left axis ``x``, ``(a × b)·x <= 0`` (weighted by how
  far the upper arm hangs down; a raised arm can turn its bend anywhere).
- Hips and shoulders do not extend far: the thigh points backwards (against the pelvis'
  forward axis) by at most about 35°, the upper arm (against the shoulders') by about 55°.
- Knees and elbows do not fold back completely (at most about 150°).
"""

from __future__ import annotations

import numpy as np

from tbha_core.skeleton import INDEX

_EPS = 1e-9


def _unit(v: np.ndarray) -> np.ndarray:
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + _EPS)


def hinge_violation(
    proximal: np.ndarray,
    middle: np.ndarray,
    distal: np.ndarray,
    left: np.ndarray,
    sign: float,
    margin: float,
) -> np.ndarray:
    """``max(0, sign·sin θ − margin)`` where ``sin θ = ((a × b)/|a||b|)·x̂`` for the hinge.

    ``sign`` is -1 for knees (allowed: ``sin θ >= 0``), +1 for elbows (allowed ``<= 0``).
    """
    a = _unit(middle - proximal)
    b = _unit(distal - middle)
    s = np.sum(np.cross(a, b) * _unit(left), axis=-1)
    return np.maximum(0.0, sign * s - margin)


def extension_violation(
    proximal: np.ndarray, distal: np.ndarray, forward: np.ndarray, max_back_sin: float
) -> np.ndarray:
    """``max(0, −â·f̂ − max_back_sin)``: the bone points backwards more than allowed."""
    a = _unit(distal - proximal)
    return np.maximum(0.0, -np.sum(a * _unit(forward), axis=-1) - max_back_sin)


#: (name, proximal, middle, distal, left-axis (right joint, left joint), sign, margin)
HINGES: tuple[tuple[str, str, str, str, tuple[str, str], float, float], ...] = (
    ("r_knee", "r_hip", "r_knee", "r_foot", ("r_hip", "l_hip"), -1.0, 0.15),
    ("l_knee", "l_hip", "l_knee", "l_foot", ("r_hip", "l_hip"), -1.0, 0.15),
    ("r_elbow", "r_shoulder", "r_elbow", "r_hand", ("r_shoulder", "l_shoulder"), 1.0, 0.05),
    ("l_elbow", "l_shoulder", "l_elbow", "l_hand", ("r_shoulder", "l_shoulder"), 1.0, 0.05),
)
#: Hip and shoulder extension: (name, proximal, distal, largest backward angle in degrees),
#: against the pelvis' or the shoulders' forward axis.
EXTENSIONS: tuple[tuple[str, str, str, float], ...] = (
    ("r_thigh", "r_hip", "r_knee", 35.0),
    ("l_thigh", "l_hip", "l_knee", 35.0),
    ("r_upper_arm", "r_shoulder", "r_elbow", 55.0),
    ("l_upper_arm", "l_shoulder", "l_elbow", 55.0),
)
#: Largest flexion of a hinge (degrees): the forearm and the shin do not fold back fully.
MAX_FLEXION: dict[str, float] = {
    "r_knee": 155.0,
    "l_knee": 155.0,
    "r_elbow": 150.0,
    "l_elbow": 150.0,
}


def pelvis_forward(p: np.ndarray) -> np.ndarray:
    """Forward axis (..., 3) of the pelvis: left axis × up (hip → chest), any frame."""
    left = p[..., INDEX["l_hip"], :] - p[..., INDEX["r_hip"], :]
    up = p[..., INDEX["chest"], :] - p[..., INDEX["hip"], :]
    return np.cross(left, up)


def chest_forward(p: np.ndarray) -> np.ndarray:
    """Forward axis (..., 3) of the upper torso: shoulders' left axis × up (chest → neck)."""
    left = p[..., INDEX["l_shoulder"], :] - p[..., INDEX["r_shoulder"], :]
    up = p[..., INDEX["neck"], :] - p[..., INDEX["chest"], :]
    return np.cross(left, up)


def flexion_violation(
    proximal: np.ndarray, middle: np.ndarray, distal: np.ndarray, max_deg: float
) -> np.ndarray:
    """``max(0, cos(max) − â·b̂)``: the hinge folds further than ``max_deg``."""
    a = _unit(middle - proximal)
    b = _unit(distal - middle)
    return np.maximum(0.0, float(np.cos(np.radians(max_deg))) - np.sum(a * b, axis=-1))


def limit_violations(p: np.ndarray) -> np.ndarray:
    """All limit violations (..., N_LIMITS) of poses ``p`` (..., 16, 3)."""
    out = []
    for name, prox, mid, dist, (rj, lj), sign, margin in HINGES:
        left = p[..., INDEX[lj], :] - p[..., INDEX[rj], :]
        P, M, D = p[..., INDEX[prox], :], p[..., INDEX[mid], :], p[..., INDEX[dist], :]
        hinge = hinge_violation(P, M, D, left, sign, margin)
        if name.endswith("elbow"):
            # the elbow's bend direction is fixed only while the upper arm hangs: raised, the
            # arm's own rotation can point the bend anywhere
            up = _unit(p[..., INDEX["neck"], :] - p[..., INDEX["chest"], :])
            hinge = hinge * np.clip(-np.sum(_unit(M - P) * up, axis=-1), 0.0, 1.0)
        out.append(hinge)
        out.append(flexion_violation(P, M, D, MAX_FLEXION[name]))
    fwd = {"hip": pelvis_forward(p), "shoulder": chest_forward(p)}
    for _, prox, dist, max_deg in EXTENSIONS:
        out.append(
            extension_violation(
                p[..., INDEX[prox], :],
                p[..., INDEX[dist], :],
                fwd[prox.split("_")[1]],
                float(np.sin(np.radians(max_deg))),
            )
        )
    return np.stack(out, axis=-1)


#: Joints each violation depends on, in the order of :func:`limit_violations`.
_TORSO_OF = {
    "hip": ("l_hip", "r_hip", "chest", "hip"),
    "shoulder": ("l_shoulder", "r_shoulder", "neck", "chest"),
}
LIMIT_JOINTS: tuple[tuple[int, ...], ...] = tuple(
    js
    for _, prox, mid, dist, (rj, lj), _, _ in HINGES
    for js in (
        tuple(dict.fromkeys(INDEX[n] for n in (prox, mid, dist, rj, lj))),
        tuple(dict.fromkeys(INDEX[n] for n in (prox, mid, dist))),
    )
) + tuple(
    tuple(dict.fromkeys(INDEX[n] for n in (prox, dist) + _TORSO_OF[prox.split("_")[1]]))
    for _, prox, dist, _ in EXTENSIONS
)
N_LIMITS = len(LIMIT_JOINTS)


#: Hinges of the posture prior: (proximal, middle, distal).
POSTURE_HINGES: tuple[tuple[str, str, str], ...] = (
    ("chest", "neck", "head"),
    ("r_hip", "r_knee", "r_foot"),
    ("l_hip", "l_knee", "l_foot"),
    ("r_shoulder", "r_elbow", "r_hand"),
    ("l_shoulder", "l_elbow", "l_hand"),
)


def posture_costs(p: np.ndarray) -> np.ndarray:
    """A weak preference (..., 5) for a head in line with the upper spine and for straighter
    knees and elbows: ``1 − cos`` of each bend.

    Not a limit (a bent knee is perfectly possible) but a tie-break between the two depth
    roots when nothing else tells them apart: of two poses that fit the image equally well,
    the less folded one is the more common.
    """
    out = []
    for prox, mid, dist in POSTURE_HINGES:
        a = _unit(p[..., INDEX[mid], :] - p[..., INDEX[prox], :])
        b = _unit(p[..., INDEX[dist], :] - p[..., INDEX[mid], :])
        out.append(1.0 - np.sum(a * b, axis=-1))
    return np.stack(out, axis=-1)


def balance_costs(
    p: np.ndarray, tolerance_m: float = 0.15, up: np.ndarray | None = None
) -> np.ndarray:
    """A weak preference (..., 1) for feet below the body: the squared level depth distance
    (metres beyond ``tolerance_m``, in units of it) of the feet's midpoint from the trunk's
    centre of mass (pelvis, chest and neck weighted 0.5, 0.3, 0.2).

    A person standing, walking or squatting keeps the feet under the body; legs thrown behind
    while the torso leans forward would topple. Depth is along the camera's axis made level:
    with its component along the world's ``up`` (camera frame; None: the camera's own -Y)
    removed, so that a camera looking down, which sees the feet farther than the trunk by
    the sine of its pitch times the leg's length, does not count that as the feet behind.
    """
    axis = np.array([0.0, 0.0, 1.0])
    if up is not None:
        u = np.asarray(up, dtype=float) / np.linalg.norm(up)
        axis = axis - axis @ u * u
        axis /= np.linalg.norm(axis)
    com = (
        0.5 * p[..., INDEX["hip"], :]
        + 0.3 * p[..., INDEX["chest"], :]
        + 0.2 * p[..., INDEX["neck"], :]
    ) @ axis
    feet = 0.5 * (p[..., INDEX["r_foot"], :] + p[..., INDEX["l_foot"], :]) @ axis
    return (np.maximum(0.0, np.abs(feet - com) - tolerance_m) / tolerance_m)[..., None] ** 2
