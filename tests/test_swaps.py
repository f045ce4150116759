"""Identity swaps between same-coloured blocks, undone over the clip (tbha_core.swaps).

Tracker-like tracks of known motion (tbha_core.groundtruth: blocks on the body's surface,
0.7 px noise, short gaps, blocks turned away hidden) seen by the renderer's frontal camera;
the default suit's pairs (a hand with its foot, an elbow with its knee, a shoulder with its
hip, the hip with the neck) are exchanged over known runs of frames.
"""

from __future__ import annotations

import numpy as np
import pytest
from scenes import frontal_camera_on

from tbha_core.groundtruth import TrackSimulation, simulate_tracks
from tbha_core.render import procedural_motion
from tbha_core.skeleton import INDEX
from tbha_core.suit import default_suit
from tbha_core.swaps import Swap, repair_swaps, suit_pairs
from tbha_core.tracks import JointState, Tracks2D

PAIRS = suit_pairs(default_suit())


def _tracks(motion: str, seed: int = 0) -> Tracks2D:
    m = procedural_motion(motion, seed=seed)
    cam = frontal_camera_on(m)
    return simulate_tracks(m, cam, TrackSimulation(seed=seed))


def _exchanged(t: Tracks2D, a: int, b: int, rows: slice) -> Tracks2D:
    xy, conf, state = t.xy.copy(), t.confidence.copy(), t.state.copy()
    for arr in (xy, conf, state):
        arr[rows, [a, b]] = arr[rows, [b, a]]
    return Tracks2D(t.frames, xy, conf, state, t.image_size, t.fps)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(
        np.array_equal(np.isnan(a), np.isnan(b)) and np.allclose(a[~np.isnan(a)], b[~np.isnan(b)])
    )


def test_the_default_suit_has_seven_pairs() -> None:
    names = {(a, b) for a, b in PAIRS}
    assert len(PAIRS) == 7
    assert (INDEX["r_hand"], INDEX["r_foot"]) in names and (INDEX["hip"], INDEX["neck"]) in names


@pytest.mark.parametrize("motion", ["march", "jacks", "wave"])
def test_clean_tracks_are_left_alone(motion: str) -> None:
    t = _tracks(motion)
    out, undone = repair_swaps(t, PAIRS)
    assert undone == []
    assert out is t


@pytest.mark.parametrize(
    "pair,length", [(("r_hand", "r_foot"), 12), (("l_elbow", "l_knee"), 25), (("hip", "neck"), 6)]
)
def test_an_exchanged_run_is_put_back(pair: tuple[str, str], length: int) -> None:
    t = _tracks("march", seed=2)
    a, b = INDEX[pair[0]], INDEX[pair[1]]
    swapped = _exchanged(t, a, b, slice(40, 40 + length))
    out, undone = repair_swaps(swapped, PAIRS)
    # put back exactly, and nothing else moved: a hand and a foot exchanged is not read as
    # the elbow and the knee exchanged, though that too moves the hand's bone
    assert undone == [Swap(a, b, 40, 40 + length - 1)]
    assert _same(out.xy, t.xy)
    assert np.array_equal(out.state, t.state) and np.allclose(out.confidence, t.confidence)


def test_two_pairs_exchanged_at_once() -> None:
    t = _tracks("jacks", seed=1)
    hands = (INDEX["l_hand"], INDEX["l_foot"])
    knees = (INDEX["r_elbow"], INDEX["r_knee"])
    swapped = _exchanged(_exchanged(t, *hands, slice(10, 30)), *knees, slice(50, 70))
    out, undone = repair_swaps(swapped, PAIRS)
    assert sorted((s.a, s.first) for s in undone) == sorted([(hands[0], 10), (knees[0], 50)])
    assert _same(out.xy, t.xy)


def test_a_users_correction_is_never_exchanged() -> None:
    t = _tracks("march", seed=2)
    a, b = INDEX["r_hand"], INDEX["r_foot"]
    swapped = _exchanged(t, a, b, slice(40, 60))
    state = swapped.state.copy()
    state[50, a] = JointState.CORRECTED  # the user says the exchanged position is the hand
    marked = Tracks2D(swapped.frames, swapped.xy, swapped.confidence, state, t.image_size, t.fps)
    out, undone = repair_swaps(marked, PAIRS)
    assert all(not (s.first <= 50 <= s.last) for s in undone)
    assert np.array_equal(out.xy[50], swapped.xy[50])


def test_no_pairs_or_no_frames_change_nothing() -> None:
    t = _tracks("march")
    assert repair_swaps(t, []) == (t, [])
    empty = Tracks2D(
        np.zeros(0, np.int64), np.zeros((0, 16, 2)), np.zeros((0, 16)), np.zeros((0, 16), np.uint8)
    )
    assert repair_swaps(empty, PAIRS) == (empty, [])
