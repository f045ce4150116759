"""The room's colours and the body's layout: what a lost block may not be re-found on."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic2d import RoomVideo, SimpleSuit, draw, frontal_pose

from tbha_core import tracker as tracker_module
from tbha_core.blocks import Block, find_blocks
from tbha_core.colour import membership_bgr
from tbha_core.room import Room
from tbha_core.skeleton import INDEX
from tbha_core.tracker import Tracker, initial_models
from tbha_core.tracking import TrackerOptions, first_frame, track

PURPLE = SimpleSuit().colours["purple"]


def _joint_error(pos: np.ndarray, props: list, hidden: dict, joint: str) -> np.ndarray:
    tracks = track(RoomVideo(pos, props, hidden=hidden), SimpleSuit())
    j = INDEX[joint]
    return np.linalg.norm(tracks.xy[:, j] - pos[:, j], axis=1)


def _drifting(n: int, speed: float) -> np.ndarray:
    base = frontal_pose()
    pos = np.repeat(base[None], n, axis=0).astype(float)
    pos[:, :, 0] += speed * np.arange(n)[:, None]
    return pos


def test_the_room_is_the_start_frames_colour_away_from_the_blocks() -> None:
    xy = frontal_pose()
    img = draw(xy)
    hand = xy[INDEX["l_hand"]]
    # a purple poster beside the left hand, its near edge 15 px from the hand's block
    x0, y0 = int(hand[0]) + 20, int(hand[1]) - 30
    img[y0 : y0 + 60, x0 : x0 + 30] = PURPLE[::-1]
    models = initial_models(SimpleSuit())
    room = Room(img, models, np.ones(3), 235.0, xy, np.full(len(xy), 9.0), 9.0)

    def block_at(frame: np.ndarray, x: float, y: float):  # type: ignore[no-untyped-def]
        w = membership_bgr(frame, models["purple"], np.ones(3), 235.0)
        (blk,) = [
            b
            for b in find_blocks(w, models["purple"].min_t, shape=False, boundary=False)
            if abs(b.centre[0] - x) < 10 and abs(b.centre[1] - y) < 10
        ]
        return blk

    assert not room.shows("purple", block_at(img, *hand))  # the labelled block
    # a block-sized piece of the poster, the rest of it hidden by something white
    piece = img.copy()
    piece[y0 + 10 : y0 + 60, x0 : x0 + 30] = 235
    assert room.shows("purple", block_at(piece, x0 + 15, y0 + 5))
    # the hand, moved to where the room showed no purple
    moved = xy.copy()
    moved[INDEX["l_hand"]] += (0.0, 40.0)
    assert not room.shows("purple", block_at(draw(moved), *moved[INDEX["l_hand"]]))
    # a colour the start frame showed nowhere off the suit
    assert room.share("orange", block_at(img, *hand)) == 0.0


def test_a_lost_hand_is_not_re_found_on_a_piece_of_a_poster(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A purple poster hangs beside the left hand, seen whole on the start frame. The actor
    # moves right and the hand (purple) is hidden on frames 5-19; the arm covers the poster
    # but for a block-sized piece, within the lost hand's reach. It is the room: the hand
    # stays missing until it shows again, and then it is found where it is.
    pos = _drifting(40, 3.0)
    hand = pos[0, INDEX["l_hand"]]
    x0, y0 = hand[0] - 40, hand[1] - 30
    props = [(x0, y0, x0 + 20, y0 + 60, PURPLE, 0)]
    hidden = {i: ("l_hand",) for i in range(5, 20)}
    err = _joint_error(pos, props, hidden, "l_hand")
    assert np.nanmax(err) < 1.0, err.round(1)
    assert np.all(np.isnan(err[5:20])) and np.all(np.isfinite(err[21:])), err.round(1)
    # the same clip with no room seen: the hand holds the piece
    monkeypatch.setattr(tracker_module.Tracker, "see_room", lambda self, image: None)
    assert np.nanmax(_joint_error(pos, props, hidden, "l_hand")) > 50.0


@pytest.mark.parametrize(
    "joint, colour, hidden, offset, rule",
    [
        # the hip and its two hip joints hidden; a red square uncovered beside the chest,
        # above it: re-found there the hip would fold the spine
        ("hip", "red", ("hip", "r_hip", "l_hip"), (-35, 20), "_spine_straight"),
        # the left shoulder hidden; a blue square uncovered beside the torso half way down,
        # where only its hip joint's block could be
        ("l_shoulder", "blue", ("l_shoulder",), (35, 60), "_on_its_side"),
        # and with the hip, chest and neck hidden too (the back turned): no torso axis, but
        # the square lies farther from the head than a shoulder can
        ("l_shoulder", "blue", ("l_shoulder", "hip", "chest", "neck"), (35, 60), "_near_the_head"),
    ],
)
def test_a_lost_torso_block_is_not_re_found_against_the_torsos_layout(
    monkeypatch: pytest.MonkeyPatch,
    joint: str,
    colour: str,
    hidden: tuple[str, ...],
    offset: tuple[int, int],
    rule: str,
) -> None:
    pos = _drifting(30, 2.0)
    neck = pos[0, INDEX["neck"]]
    x0, y0 = int(neck[0]) + offset[0], int(neck[1]) + offset[1]
    # not there on the start frame, so not the room's: only the layout tells it apart
    props = [(x0, y0, x0 + 9, y0 + 9, SimpleSuit().colours[colour], 3)]
    gone = {i: hidden for i in range(5, 20)}
    err = _joint_error(pos, props, gone, joint)
    assert np.nanmax(err) < 1.0, err.round(1)
    assert np.all(np.isfinite(err[21:])), err.round(1)
    monkeypatch.setattr(tracker_module.Tracker, rule, lambda self, *args: True)
    assert np.nanmax(_joint_error(pos, props, gone, joint)) > 50.0


def test_a_joint_lost_a_moment_ago_is_re_found_on_the_room_only_where_it_was_expected() -> None:
    # A knee's block, lost for four frames, came back in front of a cushion of its colour:
    # on the room, but where the knee was expected. A block there is taken; one as much on
    # the room five block sides away, or for a joint lost for long, is not.
    xy = frontal_pose()
    img = draw(xy)
    hand = xy[INDEX["l_hand"]]
    x0, y0 = int(hand[0]) + 20, int(hand[1]) - 40
    img[y0 : y0 + 80, x0 : x0 + 80] = PURPLE[::-1]  # the cushion
    video = RoomVideo(xy[None], [(x0, y0, x0 + 80, y0 + 80, PURPLE, 0)])
    first = first_frame(video, SimpleSuit())
    tracker = Tracker(SimpleSuit(), first, TrackerOptions(), (640, 480))
    tracker.see_room(img)
    j = INDEX["l_hand"]
    side = float(tracker.size[j])

    def block(x: float, y: float) -> Block:
        h = side / 2
        return Block((x, y), (x - h, y - h, x + h, y + h), side**2, int(side**2), 1.0, 1.0)

    pred = np.array(first.xy, dtype=float)
    expected = (x0 + 10.0, y0 + 40.0)
    pred[j] = expected
    window = (0, 0, 640, 480)
    # a block's side from where it was expected, and five
    here = block(expected[0] + side, expected[1])
    away = block(expected[0] + 5 * side, expected[1])
    assert tracker.room is not None and tracker.room.shows("purple", here)
    assert tracker.room.shows("purple", away)
    xy_now = np.full_like(pred, np.nan)
    xy_now[INDEX["l_elbow"]] = first.xy[INDEX["l_elbow"]]

    def taken(blk: Block, lost: int) -> bool:
        tracker.lost[j] = lost
        return bool(tracker._assign("purple", (j,), pred, [window], [blk], xy_now))

    assert taken(here, 4)
    assert not taken(away, 4)
    assert not taken(here, 20)
