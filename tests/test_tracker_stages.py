"""The tracker's two-stage search (tbha_core.tracker): which blocks the small windows settle,
and how far a small window reaches."""

from __future__ import annotations

import numpy as np
from synthetic2d import FakeVideo, SimpleSuit, frontal_pose, moving_positions

from tbha_core.blocks import Block
from tbha_core.skeleton import INDEX
from tbha_core.tracker import Tracker
from tbha_core.tracking import TrackerOptions, first_frame, track
from tbha_core.tracks import JointState


def _tracker(video: FakeVideo) -> Tracker:
    suit = SimpleSuit()
    labels = first_frame(video, suit)
    tk = Tracker(suit, labels, TrackerOptions(), (video.width, video.height))
    tk.seed({j: tuple(p) for j, p in enumerate(labels.xy) if np.isfinite(p).all()})
    return tk


def _block(x: float, y: float, half: float = 5.0) -> Block:
    return Block(
        centre=(x, y),
        rect=(x - half, y - half, x + half, y + half),
        area=(2 * half) ** 2,
        n_pixels=int((2 * half) ** 2),
        fill=1.0,
        aspect=1.0,
    )


def test_a_block_found_whole_is_not_searched_again_while_its_partner_is_lost() -> None:
    # The right hand (orange) is hidden for ten frames; its partner the right foot (orange)
    # sits whole in its small window, so only the hand is searched in a full window.
    truth = moving_positions(20)
    hidden = {i: ("r_hand",) for i in range(5, 15)}
    video = FakeVideo(truth, hidden=hidden)
    tk = _tracker(video)
    hand, foot = INDEX["r_hand"], INDEX["r_foot"]
    wide: list[list[tuple[int, int, int, int]]] = []
    search = tk._search

    def spy(image, rects, pred):  # type: ignore[no-untyped-def]
        if tk._stage == 2:
            wide.append(list(rects.get("orange", ())))
        tk._stage = 2
        return search(image, rects, pred)

    tk._search = spy  # type: ignore[method-assign]
    for i in range(1, 15):
        tk._stage = 1  # type: ignore[attr-defined]
        wide.clear()
        xy, _ = tk.step(video.frame(i))
        assert np.linalg.norm(xy[foot] - truth[i, foot]) < 1.0
        if i >= 6:  # the hand lost: the foot settled in its small window, the hand alone wide
            assert not np.isfinite(xy[hand]).any()
            fx, fy = truth[i, foot]
            searched = [r for rs in wide for r in rs]
            assert searched, "the lost hand was not searched for"
            assert not any(x0 <= fx < x1 and y0 <= fy < y1 for x0, y0, x1, y1 in searched)


def test_settled_ignores_parts_cut_by_the_window_border_but_not_a_second_block() -> None:
    tk = _tracker(FakeVideo(moving_positions(2)))
    tk.size[:] = 10.0
    a, b = INDEX["r_hand"], INDEX["r_foot"]
    near: list[tuple[int, int, int, int] | None] = [None] * len(tk.size)
    near[a], near[b] = (100, 100, 140, 140), (300, 300, 340, 340)
    own, other = _block(120, 120), _block(320, 320)
    # a poster's edge reaching into the hand's window: cut by the window's left border
    edge = Block((103.0, 120.0), (100.0, 110.0, 106.0, 130.0), 120.0, 120, 1.0, 3.0)
    assert tk._settled([a, b], near, [own, other, edge]) == {a: own, b: other}
    # a second whole block in the hand's window: the assignment must decide
    second = _block(128, 130, half=4.0)
    assert tk._settled([a, b], near, [own, second, other]) == {b: other}
    # one block inside both joints' windows: neither takes it
    near[b] = (110, 110, 150, 150)
    assert tk._settled([a, b], near, [own]) == {}
    # the partner lost (no small window): the hand still takes its own block
    near[b] = None
    assert tk._settled([a], near, [own]) == {a: own}


def test_a_small_window_reaches_as_far_as_the_block_is_mispredicted() -> None:
    # Two hands at the same speed: the right one moves steadily (the prediction is right),
    # the left one zig-zags (the prediction is off by twice its speed every frame). The
    # zig-zagging hand's small window grows; the steady one's stays close round its block.
    n = 16
    truth = np.repeat(frontal_pose()[None], n, axis=0).astype(float)
    t = np.arange(n)
    r, left = INDEX["r_hand"], INDEX["l_hand"]
    truth[:, r, 0] += 6.0 * t
    truth[:, left, 1] += 6.0 * (t % 2)
    video = FakeVideo(truth)
    tracks = track(video, SimpleSuit())
    assert np.all(tracks.state[:, [r, left]] == JointState.TRACKED)
    assert np.nanmax(np.linalg.norm(tracks.xy[:, [r, left]] - truth[:, [r, left]], axis=2)) < 1.0
    tk = _tracker(video)
    for i in range(1, n):
        tk.step(video.frame(i))
    wins = tk._near_windows(tk.pos + tk.vel)
    steady, zigzag = wins[r], wins[left]
    assert steady is not None and zigzag is not None
    side = float(tk.size[r])
    assert steady[2] - steady[0] < side + 2 * 9  # the block and its ring, plus ~4-5 px a side
    assert (zigzag[3] - zigzag[1]) - (steady[3] - steady[1]) > 8


def test_blocks_hidden_together_come_back_through_one_shared_coarse_shrink() -> None:
    # Five blocks of five colours hidden at once for 20 frames (a turn): their wide windows
    # overlap, the frame is shrunk once for all of them, and each block is taken back at
    # most _RESTING_EVERY - 1 frames after it shows again, where it is.
    from tbha_core.tracker import _RESTING_EVERY

    names = ("r_elbow", "l_elbow", "r_knee", "l_knee", "l_hand")
    truth = moving_positions(40)
    hidden = {i: names for i in range(5, 25)}
    video = FakeVideo(truth, hidden=hidden)
    tk = _tracker(video)
    shared: list[int] = []
    shrunk = tk._shrunk

    def spy(image, rects):  # type: ignore[no-untyped-def]
        out = shrunk(image, rects)
        shared.append(len(out))
        return out

    tk._shrunk = spy  # type: ignore[method-assign]
    xy = np.array([tk.step(video.frame(i))[0] for i in range(1, 40)])
    assert max(shared) >= 1, "the wide windows were never shrunk together"
    back = 25 + _RESTING_EVERY - 1
    for name in names:
        j = INDEX[name]
        assert not np.isfinite(xy[4:24, j]).any()  # frames 5..24: hidden
        err = np.linalg.norm(xy[back - 1 :, j] - truth[back:, j], axis=1)
        assert np.all(err < 1.0), (name, err)
