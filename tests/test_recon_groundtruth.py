"""Projected truth: blocks turned away from the camera are hidden, as the suit's are."""

from __future__ import annotations

from scenes import frontal_camera_on

from tbha_core.groundtruth import TrackSimulation, simulate_tracks
from tbha_core.render.procedural import procedural_motion
from tbha_core.skeleton import INDEX


def test_a_turn_hides_the_front_blocks_while_the_back_is_turned() -> None:
    m = procedural_motion("turn", seed=1)  # a full turn in 4 s
    cam = frontal_camera_on(m)
    seen = ~simulate_tracks(m, cam, TrackSimulation(gap_rate=0.0, noise_px=0.0)).missing
    p = cam.to_camera(m.positions)
    left = p[:, INDEX["l_shoulder"]] - p[:, INDEX["r_shoulder"]]
    back = left[:, 0] < -0.1  # the actor's left on the image's left: the back is turned
    front = left[:, 0] > 0.1
    assert back.sum() > 10 and front.sum() > 10
    for j in ("hip", "chest", "neck"):
        assert not seen[back, INDEX[j]].any() and seen[front, INDEX[j]].all()
    assert seen[:, INDEX["head"]].all()  # the hair is all round the head
    hidden = TrackSimulation(gap_rate=0.0, noise_px=0.0, hide_facing_away=False)
    assert not simulate_tracks(m, cam, hidden).missing.any()
