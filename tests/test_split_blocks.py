"""A block touching a same-coloured thing through a thin bridge is cut from it, not merged."""

from __future__ import annotations

import cv2
import numpy as np
from synthetic2d import DEFAULT_COLOURS, FakeVideo, SimpleSuit, draw, frontal_pose

from tbha_core.blocks import split_blocks
from tbha_core.skeleton import INDEX
from tbha_core.tracking import first_frame, track

SS = 8


def _membership(rects: list[tuple[float, float, float, float]], size: int = 80) -> np.ndarray:
    """Area-averaged coverage of axis-aligned rectangles (x0, y0, x1, y1), pixel edges."""
    big = np.zeros((size * SS, size * SS), np.float32)
    for x0, y0, x1, y1 in rects:
        p0 = (int(round(x0 * SS)), int(round(y0 * SS)))
        p1 = (int(round(x1 * SS)) - 1, int(round(y1 * SS)) - 1)
        cv2.rectangle(big, p0, p1, 1.0, -1)
    return cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)


def test_a_block_bridged_to_a_larger_region_is_cut_out_at_its_own_centre() -> None:
    block = (20.0, 20.0, 29.0, 29.0)  # centre (24, 24) in pixel-centre coordinates
    bridge = (23.0, 29.0, 25.0, 32.0)  # 2 px wide, 3 px long
    poster = (15.0, 32.0, 45.0, 55.0)
    parts = split_blocks(_membership([block, bridge, poster]), 0.5, 9.0, offset=(100, 50))
    near = [b for b in parts if abs(b.area - 81) < 15]
    assert len(near) == 1 and near[0].merged
    cx, cy = near[0].centre
    assert abs(cx - 124.0) < 0.1 and abs(cy - 74.0) < 0.3
    assert any(b.area > 500 for b in parts)  # the poster is its own part


def test_a_lone_block_is_one_part_of_its_whole_area() -> None:
    w = _membership([(20.25, 20.5, 29.25, 29.5)])
    (part,) = split_blocks(w, 0.5, 9.0)
    assert part.area > 0.9 * float(w.sum())
    assert abs(part.centre[0] - 24.25) < 0.1 and abs(part.centre[1] - 24.5) < 0.1


class _ToyVideo(FakeVideo):
    """The suit video with a blue toy, the l_shoulder's colour, held against that block from
    frame 8 on: a 12-px square below it, joined to it by a 2-px bridge of its colour."""

    def frame(self, index: int) -> np.ndarray:
        img = super().frame(index).copy()
        if index >= 8:
            x, y = self.positions[index, INDEX["l_shoulder"]]
            r, g, b = DEFAULT_COLOURS["blue"]
            top = int(round(y + 4.5)) + 3
            xi = int(round(x))
            cv2.rectangle(img, (xi - 1, top - 3), (xi, top), (b, g, r), -1)
            cv2.rectangle(img, (xi - 6, top), (xi + 5, top + 11), (b, g, r), -1)
        return img


def test_a_block_touching_a_same_coloured_toy_is_tracked_at_its_own_centre() -> None:
    n = 30
    truth = np.repeat(frontal_pose()[None], n, axis=0).astype(float)
    j = INDEX["l_shoulder"]
    truth[:, j, 0] += np.linspace(0.0, 15.0, n)
    tracks = track(_ToyVideo(truth), SimpleSuit())
    err = np.linalg.norm(tracks.xy[:, j] - truth[:, j], axis=1)
    assert np.all(np.isfinite(err)) and err.max() < 1.0, err.round(2)


def _hand_against_a_door() -> tuple[np.ndarray, np.ndarray]:
    """The frontal suit with the r_hand's block at the end of a thin sleeve, in front of a dark
    door: only the side towards the elbow is suit."""
    xy = frontal_pose()
    img = draw(xy).copy()
    hand, elbow = xy[INDEX["r_hand"]], xy[INDEX["r_elbow"]]
    toward = (elbow - hand) / np.linalg.norm(elbow - hand)
    ys, xs = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    d = np.stack([xs - hand[0], ys - hand[1]], axis=-1)
    near = np.max(np.abs(d), axis=-1) <= 18
    off_block = np.max(np.abs(d), axis=-1) > 4.6
    across = np.abs(d @ np.array([-toward[1], toward[0]]))
    off_sleeve = (d @ toward < 4.6) | (across > 3.5)  # a sleeve narrower than the block
    img[near & off_block & off_sleeve] = (70, 62, 58)
    return xy, img


class _Still(FakeVideo):
    def __init__(self, xy: np.ndarray, image: np.ndarray) -> None:
        super().__init__(xy[None])
        self.image = image

    def frame(self, index: int) -> np.ndarray:
        return self.image


def test_a_hand_block_bordering_the_suit_on_one_side_only_is_labelled() -> None:
    xy, img = _hand_against_a_door()
    ff = first_frame(_Still(xy, img), SimpleSuit())
    j = INDEX["r_hand"]
    assert np.linalg.norm(ff.xy[j] - xy[j]) < 0.5, ff.xy[j]
