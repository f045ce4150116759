"""The block tracker on exact 2D synthetic frames (tests/synthetic2d.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synthetic2d import FakeVideo, SimpleSuit, draw, frontal_pose, moving_positions

from tbha_core.blocks import find_blocks
from tbha_core.colour import (
    chroma,
    estimate_white,
    linear_forms,
    membership,
    membership_windows,
    models_from_colours,
    sample_colour,
)
from tbha_core.skeleton import INDEX, JOINTS
from tbha_core.tracking import TrackerOptions, fill_gaps, first_frame, retrack, track
from tbha_core.tracks import JointState


def _square(cx: float, cy: float, side: float = 9.0, size: int = 48) -> np.ndarray:
    big = np.zeros((size * 8, size * 8), np.float32)
    x0, y0 = int(round((cx + 0.5 - side / 2) * 8)), int(round((cy + 0.5 - side / 2) * 8))
    cv2.rectangle(big, (x0, y0), (x0 + int(side * 8) - 1, y0 + int(side * 8) - 1), 1.0, -1)
    return cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("cx,cy", [(20.0, 20.0), (20.25, 21.75), (23.5, 19.25)])
def test_block_centre_is_sub_pixel(cx: float, cy: float) -> None:
    (b,) = find_blocks(_square(cx, cy), 0.5)
    assert abs(b.centre[0] - cx) < 0.05 and abs(b.centre[1] - cy) < 0.05
    # the paper's rectangle centre is only pixel-accurate
    assert abs(b.rect_centre[0] - cx) <= 1.0 and abs(b.rect_centre[1] - cy) <= 1.0
    assert 0.8 < b.fill <= 1.0 and b.aspect < 1.3


def test_membership_separates_fabric_suit_and_dark() -> None:
    models = models_from_colours(SimpleSuit().colours)
    img = np.zeros((1, 4, 3), np.uint8)
    img[0, 0] = (40, 35, 215)  # red fabric (BGR)
    img[0, 1] = (235, 235, 235)  # suit white
    img[0, 2] = (5, 5, 5)  # too dark for chromaticity
    img[0, 3] = (100, 100, 230)  # half red, half white: the blur band
    w = membership(models["red"], chroma(img), white_level=235)
    assert w[0, 0] > 0.95 and w[0, 1] < 0.05 and w[0, 2] == 0.0
    assert 0.2 < w[0, 3] < 0.8
    dark = membership(models["black"], chroma(img), white_level=235)
    assert dark[0, 2] == 1.0 and dark[0, 1] == 0.0


def test_batched_window_memberships_equal_the_plain_model() -> None:
    """membership_windows (the tracker's batch of small windows, each with its own colour)
    gives what the per-pixel chromaticity model gives on each window."""
    models = models_from_colours(SimpleSuit().colours)
    img = draw(frontal_pose())
    gains, level = estimate_white(img)
    jobs = [
        ((300, 200, 340, 236), "red"),
        ((0, 0, 17, 9), "green"),
        ((310, 190, 365, 260), "blue"),  # overlaps the first, another colour
        ((600, 400, 640, 480), "yellow"),  # at the image's corner
    ]
    got = membership_windows(img, [(r, linear_forms(models[c], gains)) for r, c in jobs])
    for ((x0, y0, x1, y1), c), w in zip(jobs, got, strict=True):
        want = membership(models[c], chroma(img[y0:y1, x0:x1], gains), level)
        assert w.shape == (y1 - y0, x1 - x0)
        np.testing.assert_allclose(w, want, atol=2e-5)
    assert got[0].max() > 0.9  # the chest's red block is in the first window


def test_white_balance_cancels_a_tungsten_cast() -> None:
    img = draw(frontal_pose())
    cast = np.clip(img * np.array([0.6, 0.85, 1.0]), 0, 255).astype(np.uint8)  # BGR gains
    gains, level = estimate_white(cast)
    c = chroma(cast, gains)
    suit_px = c.rg[240, 320 - 12]  # on the white body beside the blocks
    assert np.allclose(suit_px, [1 / 3, 1 / 3], atol=0.02)
    assert gains[0] > gains[2]  # red gain above blue under tungsten


def test_sample_colour_from_a_click() -> None:
    xy = frontal_pose()
    img = draw(xy)
    x, y = xy[INDEX["chest"]]
    m = sample_colour(img, x, y, "yellow")
    assert np.linalg.norm(m.mean - np.array([230, 200, 30])[:2] / 460) < 0.03
    with pytest.raises(ValueError, match="white suit"):
        sample_colour(img, x + 15, y + 15, "oops", radius=2)


def test_first_frame_labels_every_joint_by_anatomy() -> None:
    xy = frontal_pose()
    video = FakeVideo(xy[None])
    ff = first_frame(video, SimpleSuit())
    err = np.linalg.norm(ff.xy - xy, axis=1)
    # the head is the hair's blob, drawn as a disc centred on the head point
    assert np.all(err < 0.25), dict(zip(JOINTS, err.round(2), strict=True))


def test_track_follows_moving_blocks_sub_pixel() -> None:
    truth = moving_positions(30)
    tracks = track(FakeVideo(truth, noise=2.0), SimpleSuit())
    assert tracks.n_frames == 30
    assert np.all(tracks.state == JointState.TRACKED)
    err = np.linalg.norm(tracks.xy - truth, axis=2)
    assert np.median(err) < 0.2 and err.max() < 1.0


def test_hidden_block_is_missing_then_reacquired_and_gap_filled() -> None:
    truth = moving_positions(30)
    hidden = {i: ("r_hand",) for i in range(10, 14)}
    video = FakeVideo(truth, hidden=hidden)
    tracks = track(video, SimpleSuit())
    j = INDEX["r_hand"]
    assert np.all(tracks.state[10:14, j] == JointState.MISSING)
    assert np.all(np.isnan(tracks.xy[10:14, j])) and np.all(tracks.confidence[10:14, j] == 0)
    assert np.all(tracks.state[14:, j] == JointState.TRACKED)
    assert np.linalg.norm(tracks.xy[14:, j] - truth[14:, j], axis=1).max() < 1.0
    filled = fill_gaps(tracks, 4)
    assert np.all(filled.state[10:14, j] == JointState.INTERPOLATED)
    assert np.linalg.norm(filled.xy[10:14, j] - truth[10:14, j], axis=1).max() < 6.0
    assert np.all(fill_gaps(tracks, 3).state[10:14, j] == JointState.MISSING)


def test_long_hidden_block_is_taken_back_within_its_resting_period() -> None:
    # Hidden for 20 frames, the hand is looked for on one frame in _RESTING_EVERY only (the
    # widest search of all); it must still come back at most _RESTING_EVERY - 1 frames late,
    # and its same-coloured partner (the right foot) must be tracked on every frame meanwhile.
    from tbha_core.tracker import _RESTING, _RESTING_EVERY

    truth = moving_positions(40)
    hidden = {i: ("r_hand",) for i in range(5, 25)}
    tracks = track(FakeVideo(truth, hidden=hidden), SimpleSuit())
    j, foot = INDEX["r_hand"], INDEX["r_foot"]
    assert 20 > _RESTING + _RESTING_EVERY
    back = 25 + _RESTING_EVERY - 1
    assert np.all(tracks.state[back:, j] == JointState.TRACKED)
    assert np.linalg.norm(tracks.xy[back:, j] - truth[back:, j], axis=1).max() < 1.0
    assert np.all(tracks.state[:, foot] == JointState.TRACKED)
    assert np.linalg.norm(tracks.xy[:, foot] - truth[:, foot], axis=1).max() < 1.0


def test_same_coloured_blocks_crossing_keep_their_identity() -> None:
    # r_hand (orange) sweeps down past r_foot (orange)'s column while the foot moves up.
    n = 40
    base = frontal_pose()
    truth = np.repeat(base[None], n, axis=0).astype(float)
    hand, foot = INDEX["r_hand"], INDEX["r_foot"]
    t = np.linspace(0, 1, n)
    truth[:, hand] = np.stack([250 - 0 * t, 230 + 120 * t], axis=1)
    truth[:, foot] = np.stack([280 - 60 * t, 390 - 30 * t], axis=1)
    tracks = track(FakeVideo(truth), SimpleSuit())
    err_h = np.linalg.norm(tracks.xy[:, hand] - truth[:, hand], axis=1)
    err_f = np.linalg.norm(tracks.xy[:, foot] - truth[:, foot], axis=1)
    ok = tracks.state[:, hand] == JointState.TRACKED
    assert np.all(err_h[ok] < 1.5) and np.nanmax(err_f) < 1.5


def test_corrections_are_kept_and_retrack_rejoins() -> None:
    truth = moving_positions(30)
    video = FakeVideo(truth)
    suit = SimpleSuit()
    tracks = track(video, suit)
    j = INDEX["l_elbow"]
    # The user drags the elbow 6 px off on frame 12 (as if the tracker had been wrong there).
    fixed = tuple(truth[12, j] + (6.0, 0.0))
    new = retrack(video, suit, tracks, 12, {12: {j: fixed}})
    assert new.state[12, j] == JointState.CORRECTED
    assert np.allclose(new.xy[12, j], fixed)
    assert np.array_equal(new.xy[:12], tracks.xy[:12], equal_nan=True)
    # after the correction the tracker finds the real block again
    assert np.linalg.norm(new.xy[13:, j] - truth[13:, j], axis=1).max() < 1.0
    # given the clip's own detection (what the GUI holds), no frame is searched whole again,
    # and the result is as good
    quick = retrack(video, suit, tracks, 12, {12: {j: fixed}}, first=first_frame(video, suit))
    assert np.allclose(quick.xy[12, j], fixed)
    assert np.linalg.norm(quick.xy[13:, j] - truth[13:, j], axis=1).max() < 1.0


def test_paper_method_runs_and_is_pixel_accurate_on_easy_frames() -> None:
    truth = moving_positions(10)
    tracks = track(FakeVideo(truth), SimpleSuit(), options=TrackerOptions(method="paper"))
    err = np.linalg.norm(tracks.xy - truth, axis=2)
    assert np.nanmedian(err) < 1.0


def test_cancel_keeps_partial_tracks() -> None:
    from tbha_core.errors import Cancelled
    from tbha_core.progress import CancelToken

    token = CancelToken()

    def progress(done: int, total: int, stage: str) -> None:
        if done >= 10:
            token.cancel()

    with pytest.raises(Cancelled) as info:
        track(FakeVideo(moving_positions(40)), SimpleSuit(), progress=progress, cancel=token)
    partial = info.value.partial  # type: ignore[attr-defined]
    assert 10 <= partial.n_frames < 40


def test_a_large_frame_is_labelled_as_its_reduced_copy_then_measured_at_full_size() -> None:
    # 4K-sized frame (the synthetic pose drawn at 2x of 1920x1080 = 3840x2160): the whole-
    # frame search runs on a reduced copy, the labels come back in full-size pixels.
    from tbha_core import labelling

    small = frontal_pose(1920, 1080)
    video_small = FakeVideo(small[None], width=1920, height=1080)
    big_xy = (small + 0.5) * 2 - 0.5
    video_big = FakeVideo(big_xy[None], width=3840, height=2160)
    suit = SimpleSuit()
    ff = first_frame(video_big, suit)
    assert max(3840, 2160) > labelling.DETECT_MAX_SIDE
    err = np.linalg.norm(ff.xy - big_xy, axis=1)
    ref = np.linalg.norm(first_frame(video_small, suit).xy - small, axis=1)
    assert np.array_equal(np.isnan(err), np.isnan(ref)) and np.nanmax(err) < 0.6
    for blocks in ff.candidates.values():  # candidates in full-size pixels too
        for b in blocks:
            assert 0 <= b.centre[0] < 3840 and 0 <= b.centre[1] < 2160


def test_same_coloured_joints_lost_together_get_their_own_blocks_back() -> None:
    # A boxer's guard hides the chest, the neck, the right shoulder and the right hip joint
    # (both green) together; the hip joint's block comes back first, with the others still
    # hidden. Both lost joints are then searched round the same ancestor (the hip), so only
    # where each was last seen tells them apart: the block must go back to the hip joint, not
    # to the shoulder for as long as the shoulder stays hidden.
    truth = moving_positions(40)
    hidden = {i: ("chest", "neck", "r_shoulder", "r_hip") for i in range(5, 20)}
    hidden.update({i: ("chest", "neck", "r_shoulder") for i in range(20, 32)})
    tracks = track(FakeVideo(truth, hidden=hidden), SimpleSuit())
    hip, shoulder = INDEX["r_hip"], INDEX["r_shoulder"]
    back = slice(22, 32)
    assert np.all(tracks.state[back, shoulder] == JointState.MISSING)
    assert np.all(tracks.state[back, hip] == JointState.TRACKED)
    assert np.linalg.norm(tracks.xy[back, hip] - truth[back, hip], axis=1).max() < 1.0


class _FringedVideo(FakeVideo):
    """Frames where a few orange pixels sit on the red neck block's edge, as where a small red
    block meets the skin of the chin in a far, low-resolution shot."""

    def frame(self, index: int) -> np.ndarray:
        img = super().frame(index).copy()
        x, y = (int(round(v)) for v in self.positions[index, INDEX["neck"]])
        img[y - 1 : y + 2, x - 4 : x - 1] = (25, 120, 240)  # BGR orange
        return img


def test_a_lost_block_does_not_take_another_colours_fringe() -> None:
    # The right hand (orange) rests by the chin and is hidden for ten frames: the orange
    # pixels on the neck block's edge lie in its window, but they are the red block's, not a
    # block of their own, so the hand stays missing until it shows again.
    pose = frontal_pose()
    neck = pose[INDEX["neck"]]
    pose[INDEX["r_hand"]] = neck + (-16.0, 4.0)
    pose[INDEX["r_elbow"]] = neck + (-45.0, 50.0)
    truth = np.repeat(pose[None], 30, axis=0)
    hidden = {i: ("r_hand",) for i in range(5, 15)}
    video = _FringedVideo(truth, hidden=hidden)
    tracks = track(video, SimpleSuit())
    hand = INDEX["r_hand"]
    assert np.all(tracks.state[5:15, hand] == JointState.MISSING)
    assert np.all(tracks.state[16:, hand] == JointState.TRACKED)
    # back on its own block; the fringe, 7.5 px beside it, is merged into the hand's region
    # and pulls its centroid by 1.4 px, before it hides as after (0.1 px without the fringe)
    assert np.linalg.norm(tracks.xy[16:, hand] - truth[16:, hand], axis=1).max() < 2.0
    assert np.linalg.norm(tracks.xy[:5, hand] - truth[:5, hand], axis=1).max() < 2.0
    assert np.linalg.norm(tracks.xy[:, INDEX["neck"]] - neck, axis=1).max() < 2.0


class _EdgeOnHipVideo(FakeVideo):
    """Frames where the left hip joint's block (9 px) is seen at a slant, 3 x 6 px (a quarter of
    its area), as a hip-joint block turned 70-75° from the camera, from frame ``edge_from``;
    hidden before."""

    edge_from = 10

    def frame(self, index: int) -> np.ndarray:
        if index in self._cache:
            return self._cache[index]
        img = draw(self.positions[index], self.width, self.height, hidden=("l_hip",))
        if index >= self.edge_from:
            x, y = (int(round(v)) for v in self.positions[index, INDEX["l_hip"]])
            img[y - 3 : y + 3, x - 1 : x + 2] = (200, 80, 35)  # BGR blue, 3 x 6 px
        self._cache[index] = img
        return img


def test_a_block_seen_edge_on_is_taken_back() -> None:
    # A block never seen whole has the suit's typical size; turned nearly edge-on it shows a
    # quarter of that area or less, which the re-acquisition's area check must not mistake
    # for a sliver of something else: a square seen at a slant keeps its long side.
    truth = np.repeat(frontal_pose()[None], 20, axis=0)
    tracks = track(_EdgeOnHipVideo(truth), SimpleSuit())
    j = INDEX["l_hip"]
    assert np.all(tracks.state[:10, j] == JointState.MISSING)
    assert np.all(tracks.state[12:, j] == JointState.TRACKED)
    assert np.linalg.norm(tracks.xy[12:, j] - truth[12:, j], axis=1).max() < 1.5


class _Still(FakeVideo):
    """One given frame."""

    def __init__(self, img: np.ndarray) -> None:
        super().__init__(np.zeros((1, len(JOINTS), 2)), width=img.shape[1], height=img.shape[0])
        self._cache[0] = img


def test_a_far_actor_in_a_room_of_posters_is_labelled() -> None:
    # The actor is far (5 px blocks); square posters of five suit colours, in white frames,
    # hang on the wall, five times the blocks' size. The suit's block size is the one that
    # most colours share, so the posters do not set it and every block is labelled.
    xy = frontal_pose(640, 240)
    xy[:, 1] += 200.0
    img = draw(xy, block=5.0)
    colours = SimpleSuit().colours
    for k, name in enumerate(("red", "yellow", "blue", "cyan", "purple")):
        x0, y0 = 40 + 120 * k, 40
        img[y0 - 5 : y0 + 31, x0 - 5 : x0 + 31] = (235, 235, 235)
        r, g, b = colours[name]
        img[y0 : y0 + 26, x0 : x0 + 26] = (b, g, r)
    ff = first_frame(_Still(img), SimpleSuit())
    err = np.linalg.norm(ff.xy - xy, axis=1)
    body = [j for j in range(len(JOINTS)) if JOINTS[j] != "head"]
    assert np.all(err[body] < 1.5), dict(zip(JOINTS, err.round(1), strict=True))
    assert ff.block_size < 8.0
