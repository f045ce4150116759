"""Bones do not stretch: the tether that drops a block held by a thing in the room."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic2d import RoomVideo, SimpleSuit, frontal_pose, swing_arms

from tbha_core import tracker as tracker_module
from tbha_core.skeleton import INDEX, N_JOINTS
from tbha_core.tether import BoneTether, left_behind
from tbha_core.tracking import track

BLOCK = 9.0
_NONE = np.zeros(N_JOINTS, dtype=bool)


def _run(frames: np.ndarray, still_from: dict[int, int] | None = None) -> list[tuple[int, int]]:
    """Feed ``frames`` (F, 16, 2) to a tether as the tracker does; (frame, joint) dropped."""
    tether = BoneTether(frames[0], BLOCK)
    still_from = still_from or {}
    out = []
    for f in range(1, len(frames)):
        xy = frames[f].copy()
        still = np.array([f >= still_from.get(j, 10**9) + 3 for j in range(N_JOINTS)])
        still = left_behind(xy, frames[max(0, f - 3)], still, BLOCK)
        for j in tether.overreach(xy, _NONE, still):
            out.append((f, j))
            xy[j] = np.nan
        tether.learn(xy)
    return out


def _moving_body(n: int, drift: float, grow: float = 0.0) -> np.ndarray:
    """Frontal pose drifting right, arms swinging wide, growing by ``grow`` a frame (walking
    toward the camera)."""
    base = frontal_pose()
    t = np.arange(n)
    centre = base[INDEX["hip"]]
    out = centre + (base[None] - centre) * (1.0 + grow * t)[:, None, None]
    out[:, :, 0] += drift * t[:, None]
    swing_arms(out, across=14.0, up=18.0, period=4.0)
    return out


@pytest.mark.parametrize("drift,grow", [(0.0, 0.0), (6.0, 0.0), (2.0, 0.01)])
def test_a_body_moving_on_its_own_stretches_no_bone(drift: float, grow: float) -> None:
    assert _run(_moving_body(60, drift, grow)) == []


def test_a_hand_left_behind_by_the_body_is_dropped_once_its_forearm_would_stretch() -> None:
    frames = _moving_body(40, 6.0)
    j, elbow = INDEX["l_hand"], INDEX["l_elbow"]
    frames[10:, j] = frames[10, j]  # the track stays on a square in the room from frame 10
    dropped = _run(frames, still_from={j: 10})
    assert dropped and {k for _, k in dropped} == {j}
    first = dropped[0][0]
    forearm = np.linalg.norm(frames[:, j] - frames[:, elbow], axis=1)
    # not before the forearm reaches 1.4 times its longest length before, plus a block and a
    # half; and soon after (the learned length grows by 5 % a frame at most meanwhile)
    limit = 1.4 * forearm[:10].max() + 1.5 * BLOCK
    assert limit < forearm[first] < 1.3 * limit, (forearm[first], limit)


def test_a_block_re_found_beyond_reach_is_dropped_not_its_steady_neighbours() -> None:
    xy = frontal_pose()
    tether = BoneTether(xy, BLOCK)
    far = xy.copy()
    e = INDEX["r_elbow"]
    far[e] += (-150.0, 40.0)  # a magenta cushion across the room
    reacquired = _NONE.copy()
    reacquired[e] = True
    assert tether.overreach(far, reacquired, _NONE) == [e]
    # without that flag the joint breaking two bones goes, not the shoulder or the hand
    assert tether.overreach(far, _NONE, _NONE) == [e]


def test_a_still_block_counts_as_left_behind_only_when_the_body_moved() -> None:
    xy = frontal_pose()
    still = np.ones(N_JOINTS, dtype=bool)
    assert not left_behind(xy, xy, still, BLOCK).any()  # a boxer's guard, the body still
    moved = xy.copy()
    moved[INDEX["hip"]] += (2 * BLOCK, 0.0)
    assert left_behind(moved, xy, still, BLOCK).all()


def test_a_lost_hand_does_not_keep_a_square_in_the_room(monkeypatch: pytest.MonkeyPatch) -> None:
    # A purple square hangs behind the chest, hidden on the start frame. The actor moves to
    # the right and the left hand (purple) is hidden on frames 5-19; searched round its
    # elbow, the hand finds the square, uncovered by then. Its forearm would be nearly twice
    # as long as it was: the block is dropped, its place is a thing in the room, and the
    # hand is found again where it reappears.
    n = 40
    base = frontal_pose()
    pos = np.repeat(base[None], n, axis=0).astype(float)
    pos[:, :, 0] += 3.0 * np.arange(n)[:, None]
    chest = base[INDEX["chest"]]
    x0, y0 = round(chest[0] - 4.5), round(chest[1] + 25 - 4.5)
    props = [(x0, y0, x0 + 9, y0 + 9, SimpleSuit().colours["purple"], 0)]
    hidden = {i: ("l_hand",) for i in range(5, 20)}
    j = INDEX["l_hand"]

    def hand_error() -> np.ndarray:
        tracks = track(RoomVideo(pos, props, hidden=hidden), SimpleSuit())
        return np.linalg.norm(tracks.xy[:, j] - pos[:, j], axis=1)

    err = hand_error()
    assert np.nanmax(err) < 1.0, err.round(1)
    assert np.all(np.isnan(err[5:20])) and np.all(np.isfinite(err[22:])), err.round(1)
    # the same clip without the tether: the hand holds the square
    monkeypatch.setattr(
        tracker_module.Tracker, "_drop_overreach", lambda self, xy, conf: self.tether.learn(xy)
    )
    assert np.nanmax(hand_error()) > 100.0
