"""The reach of an arm whose elbow is long unseen (tbha_core.refine: reach prior, bent start)."""

from __future__ import annotations

import dataclasses

import numpy as np
from scenes import frontal_camera_on

from tbha_core.bones import group_lengths, rigid_distances, span
from tbha_core.groundtruth import TrackSimulation, simulate_tracks, swing_motion
from tbha_core.metrics import joint_errors_mm, mpjpe_mm
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.refine import RefineSettings, _bent, _Problem, unseen_runs
from tbha_core.render.procedural import procedural_motion
from tbha_core.skeleton import INDEX, N_JOINTS, bone_lengths_from_positions
from tbha_core.tracks import JointState

R_ELBOW, L_ELBOW = INDEX["r_elbow"], INDEX["l_elbow"]
HANDS = [INDEX["r_hand"], INDEX["l_hand"]]


def test_unseen_runs_marks_only_long_gaps_of_the_elbows() -> None:
    observed = np.ones((100, N_JOINTS), dtype=bool)
    observed[5:41, R_ELBOW] = False  # 36 frames
    observed[50:61, R_ELBOW] = False  # 11 frames
    observed[:, L_ELBOW] = False  # never seen
    observed[:, INDEX["r_knee"]] = False  # not an elbow
    runs = unseen_runs(observed, 30)
    assert runs.shape == (100, 2)
    assert np.array_equal(np.flatnonzero(runs[:, 0]), np.arange(5, 41))
    assert runs[:, 1].all()
    assert not unseen_runs(observed, 37)[:, 0].any()


def _problem(n: int = 5, reach: np.ndarray | None = None):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    pose = swing_motion(n).positions + np.array([0.0, -1.0, 4.0])
    uv = 640 + 1000 * pose[..., :2] / pose[..., 2:3] + rng.normal(0, 1, (n, N_JOINTS, 2))
    weight = np.ones((n, N_JOINTS))
    weight[:, R_ELBOW] = 0.0
    g0 = group_lengths(bone_lengths_from_positions(pose))
    prob = _Problem(
        uv, weight, 1000.0, 640.0, 360.0, 30.0, g0, span(g0), RefineSettings(), False, reach
    )
    return prob, pose, g0, rng


def test_reach_rows_jacobian_matches_finite_differences() -> None:
    reach = np.zeros((5, 2), dtype=bool)
    reach[:, 0] = True
    reach[2:4, 1] = True
    prob, pose, g0, rng = _problem(reach=reach)
    assert prob.reach_f.size == 7
    x = prob.pack(pose + rng.normal(0, 0.01, pose.shape), g0, rigid_distances(pose))
    J = prob.jacobian(x).toarray()
    rows = slice(prob.r_reach, prob.r_reach + prob.reach_f.size)
    cols = np.flatnonzero(np.any(J[rows] != 0, axis=0))
    assert cols.size == 7 * 6  # the shoulder and the hand of each held arm-frame
    for c in cols:
        h = 1e-6 * max(1.0, abs(x[c]))
        xp, xm = x.copy(), x.copy()
        xp[c] += h
        xm[c] -= h
        num = (prob.residuals(xp)[rows] - prob.residuals(xm)[rows]) / (2 * h)
        assert np.allclose(J[rows, c], num, rtol=1e-4, atol=1e-4), f"column {c}"


def test_bent_start_keeps_the_bones_and_the_hands_line_of_sight() -> None:
    reach = np.zeros((5, 2), dtype=bool)
    reach[:, 0] = True
    prob, pose, g0, _ = _problem(reach=reach)
    s, e, h = INDEX["r_shoulder"], R_ELBOW, INDEX["r_hand"]
    group = {j: g0[k] for j, k in ((e, 4), (h, 5))}
    # the arm stretched toward the camera (as the depth roots leave an unseen elbow's)
    toward = np.array([0.05, 0.08, -1.0]) / np.linalg.norm([0.05, 0.08, -1.0])
    straight = pose.copy()
    straight[:, e] = straight[:, s] + group[e] * toward
    straight[:, h] = straight[:, e] + group[h] * toward
    out = _bent(straight, prob)
    assert np.allclose(np.linalg.norm(out[:, e] - out[:, s], axis=-1), group[e], atol=1e-9)
    assert np.allclose(np.linalg.norm(out[:, h] - out[:, e], axis=-1), group[h], atol=1e-9)
    assert np.allclose(np.linalg.norm(out[:, h] - out[:, s], axis=-1), prob.reach_d[:5])
    ray_in = straight[:, h] / np.linalg.norm(straight[:, h], axis=-1, keepdims=True)
    ray_out = out[:, h] / np.linalg.norm(out[:, h], axis=-1, keepdims=True)
    assert np.allclose(ray_in, ray_out)  # the hand still projects where it was seen
    assert np.all(out[:, e, 1] > out[:, s, 1] - 1e-9)  # the elbow hangs below the line
    others = [j for j in range(N_JOINTS) if j not in (e, h)]
    assert np.array_equal(out[:, others], straight[:, others])


def test_never_seen_elbows_give_bent_arms_not_straight_ones() -> None:
    # A guard held through a punch clip, both elbows' blocks never tracked: without the
    # reach prior the hands' depth came out as an arm stretched toward the camera.
    m = procedural_motion("punch", duration=3.0, seed=1)
    cam = frontal_camera_on(m)
    tracks = simulate_tracks(m, cam, TrackSimulation(seed=1))
    xy, state = tracks.xy.copy(), tracks.state.copy()
    xy[:, [R_ELBOW, L_ELBOW]] = np.nan
    state[:, [R_ELBOW, L_ELBOW]] = JointState.MISSING
    tracks = dataclasses.replace(tracks, xy=xy, state=state)
    result = {}
    for label, rs in (("with", RefineSettings()), ("without", RefineSettings(sigma_reach_m=0.0))):
        pts = reconstruct(tracks, cam, options=ReconstructOptions(refine_settings=rs))
        hands = float(np.nanmean(joint_errors_mm(pts.xyz, m.positions)[:, HANDS]))
        result[label] = (mpjpe_mm(pts.xyz, m.positions), hands)
    # measured: with 47.9 mm (hands 150), without 78.6 mm (hands 228)
    assert result["with"][1] < 0.8 * result["without"][1]
    assert result["with"][0] < 0.75 * result["without"][0]
    assert result["with"][0] < 60.0
