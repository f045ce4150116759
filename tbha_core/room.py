"""The room's own colours (ours): where the start frame shows a suit colour off the suit.

A room holds things of the suit's colours: posters, cushions, toys. A thing the size of a
block is listed by the tracker on the start frame and never taken (``Tracker.static``). A
larger one is no block while it is whole. But as the actor moves in front of it, the body cuts
it into pieces, and a piece between an arm and the chest is block-sized and alone. A hand
lost for a frame or two was re-found on such a piece of an orange poster, and held it for
the rest of the clip, while the real hand, seen whole, was 150-220 px away.

:class:`Room` keeps, for each colour, the start frame's pixels of that colour away from the
labelled blocks (the camera is taken to stand still, as the static list takes it). A
candidate most of whose area lies on them is the room showing through, not a block coming
back into view: the tracker does not re-find a lost joint on one, unless the joint was lost
a moment ago and the candidate is where it was expected. Where a block is cut out of a larger
region of its colour, the room's pixels are left out first (an elbow's block and the poster
behind it seen as one region had put the elbow 16 px off for a whole clip).

What it cannot do: a block that passes in front of a poster of its colour is still followed
where the suit's white cuts it out, but one merged with the poster there is missing until it
leaves it, its pixels being the poster's as the start frame saw them. Things the start frame
did not show (the actor stood in front of them) are not the room's. Measured on the rendered
cases in ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from tbha_core.blocks import Block
from tbha_core.colour import ColourModel, membership_bgr

#: A candidate is the room where this share of its area is on the room's pixels.
ROOM_SHARE = 0.5
#: A thing of this many blocks' areas or less, where a joint the start frame left unlabelled
#: may be, is left out: it may be that joint's block (a kick's hand, seen but not labelled,
#: was not found again for 50 frames).
LARGER = 2.0
#: The room is seen at this fraction of the frame's side, each colour when first asked for
#: (the whole frame's memberships of nine colours took 119 ms at 720p, 280 ms at 1080p).
SCALE = 4


class Room:
    """Each colour's things on the start frame ``image`` (BGR), away from the blocks at
    ``xy`` (16, 2; NaN: not labelled), each left out as a square of about its block's side in
    ``sizes``. ``unlabelled`` holds, for each colour, the rectangles (x0, y0, x1, y1) where a
    joint of that colour not labelled may be; a thing of about a block's size (of side
    ``block``, pixels; see :data:`LARGER`) there is left out too."""

    def __init__(
        self,
        image: np.ndarray,
        models: Mapping[str, ColourModel],
        gains: np.ndarray,
        white_level: float,
        xy: np.ndarray,
        sizes: np.ndarray,
        block: float,
        unlabelled: Mapping[str, list[tuple[int, int, int, int]]] | None = None,
    ):
        f = SCALE
        self.size = (image.shape[1], image.shape[0])
        h, w = image.shape[0] // f, image.shape[1] // f
        # each cell the mean of f x f pixels
        self._small = cv2.resize(image[: h * f, : w * f], (w, h), interpolation=cv2.INTER_AREA)
        self._models, self._gains, self._white = models, gains, white_level
        sides = np.where(np.isfinite(sizes), sizes, block)
        labelled = [
            (float(x), float(y), float(s))
            for (x, y), s in zip(np.asarray(xy, dtype=float), sides, strict=True)
            if np.isfinite(x) and np.isfinite(y)
        ]
        # each labelled block is left out as a square a little wider than its side ...
        self._keep = np.ones((h, w), np.uint8)
        for x, y, s in labelled:
            r = 0.6 * s + 1.0
            x0, x1 = max(0, int((x - r) / f)), int((x + r) / f) + 1
            y0, y1 = max(0, int((y - r) / f)), int((y + r) / f) + 1
            self._keep[y0:y1, x0:x1] = 0
        # ... and a thing of about a block's size within a block's side of it, or where a
        # joint not labelled may be, is left out whole: the rest of that block's blur, or
        # the block itself
        self._spare = {c: list(rects) for c, rects in (unlabelled or {}).items()}
        self._near = [(x - s - 2, y - s - 2, x + s + 3, y + s + 3) for x, y, s in labelled]
        self._least = LARGER * block**2 / f**2
        self._masks: dict[str, np.ndarray | None] = {}

    def mask(self, colour: str) -> np.ndarray | None:
        """The colour's room pixels, a uint8 image of the frame's size (1: the room), or None
        where the start frame showed none of that colour off the suit."""
        if colour in self._masks:
            return self._masks[colour]
        f = SCALE
        model = self._models[colour]
        weights = membership_bgr(self._small, model, self._gains, self._white)
        small = (weights >= model.min_t).view(np.uint8) & self._keep
        n, labels, stats, centres = cv2.connectedComponentsWithStats(small, connectivity=8)
        lut = np.ones(n, np.uint8)
        lut[0] = 0
        rects = self._near + self._spare.get(colour, [])
        for k in np.flatnonzero(stats[:, cv2.CC_STAT_AREA] <= self._least):
            cx, cy = (centres[k] + 0.5) * f
            if any(x0 <= cx < x1 and y0 <= cy < y1 for x0, y0, x1, y1 in rects):
                lut[k] = 0
        grown = cv2.dilate(lut[labels], np.ones((3, 3), np.uint8))
        out: np.ndarray | None = None
        if grown.any():
            w, h = self.size
            out = np.zeros((h, w), np.uint8)
            sh, sw = grown.shape
            out[: sh * f, : sw * f] = cv2.resize(
                grown, (sw * f, sh * f), interpolation=cv2.INTER_NEAREST
            )
        self._masks[colour] = out
        return out

    def share(self, colour: str, blk: Block) -> float:
        """How much of ``blk``'s area (a ``colour`` candidate) the room's pixels cover."""
        mask = self.mask(colour)
        if mask is None:
            return 0.0
        x0, y0, x1, y1 = (int(round(v)) for v in blk.rect)
        on = int(np.count_nonzero(mask[max(0, y0) : y1 + 1, max(0, x0) : x1 + 1]))
        return on / max(blk.area, 1.0)

    def shows(self, colour: str, blk: Block) -> bool:
        """Whether ``blk`` is the room showing through (see the module's note)."""
        return self.share(colour, blk) >= ROOM_SHARE
