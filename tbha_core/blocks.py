"""Finding colour blocks in a region of a frame (method.md §3).

The two levels of the paper, merged:

1. region level: pixels whose soft membership in the colour's model (``colour.membership``)
   passes the model's threshold, split into connected components;
2. boundary level: the Roberts cross operator on the membership image outlines the block,
   catching the blur band where block meets suit that the region level misses;
3. their union is the block's region; histograms of the X and Y coordinates of its boundary
   points give the block's rectangle (the two farthest-apart peaks on each axis).

The rectangle's centre is the paper's joint position (``Block.rect_centre``). Ours,
``Block.centre``, is the membership-weighted centroid of the merged region: it uses every
partly-covered edge pixel and is sub-pixel accurate; the benchmark prints both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

_ROBERTS_1 = np.array([[1.0, 0.0], [0.0, -1.0]], dtype=np.float32)
_ROBERTS_2 = np.array([[0.0, 1.0], [-1.0, 0.0]], dtype=np.float32)
_KERNEL3 = np.ones((3, 3), np.uint8)


@dataclass(frozen=True, slots=True)
class Block:
    """One candidate block, in full-frame pixel coordinates.

    centre:      (x, y) membership-weighted centroid of the merged region (ours).
    rect:        (x0, y0, x1, y1) the paper's rectangle from boundary histograms.
    area:        summed membership (≈ the block's visible area in pixels).
    n_pixels:    pixels in the binary component.
    fill:        n_pixels / bounding-box area (1 for an axis-aligned square, 0.5 for a diamond).
    aspect:      long side / short side of the component's rotated bounding box.
    merged:      the block was cut out of a larger region of its colour (a same-coloured
                 thing behind it); its centre is less certain.
    """

    centre: tuple[float, float]
    rect: tuple[float, float, float, float]
    area: float
    n_pixels: int
    fill: float
    aspect: float
    merged: bool = False

    @property
    def rect_centre(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.rect
        return (0.5 * (x0 + x1), 0.5 * (y0 + y1))

    @property
    def size(self) -> float:
        """Side of a square of the same area, pixels."""
        return math.sqrt(max(self.area, 1.0))


def roberts_edges(weights: np.ndarray) -> np.ndarray:
    """Roberts cross gradient magnitude of a float32 image."""
    g1 = cv2.filter2D(
        weights, cv2.CV_32F, _ROBERTS_1, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE
    )
    g2 = cv2.filter2D(
        weights, cv2.CV_32F, _ROBERTS_2, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE
    )
    return np.sqrt(g1 * g1 + g2 * g2)


def _histogram_span(coords: np.ndarray, lo: int, hi: int) -> tuple[float, float]:
    """The two farthest-apart peaks of a coordinate histogram (one bin per pixel)."""
    if coords.size == 0:
        return float(lo), float(hi)
    hist = np.bincount(coords - lo, minlength=hi - lo + 1).astype(np.float64)
    peaks = np.nonzero(hist >= 0.3 * hist.max())[0]
    return float(lo + peaks[0]), float(lo + peaks[-1])


def _rectangle(region: np.ndarray, ox: int, oy: int) -> tuple[float, float, float, float]:
    """Paper's rectangle of a binary region (uint8) whose top-left is at (ox, oy)."""
    # Outside the box is not region: a region reaching the box's edge has its boundary there.
    inner = cv2.erode(region, _KERNEL3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    boundary = cv2.subtract(region, inner)
    ys, xs = np.nonzero(boundary)
    if xs.size == 0:
        ys, xs = np.nonzero(region)
    if xs.size == 0:
        return (float(ox), float(oy), float(ox), float(oy))
    x0, x1 = _histogram_span(xs, int(xs.min()), int(xs.max()))
    y0, y1 = _histogram_span(ys, int(ys.min()), int(ys.max()))
    return (x0 + ox, y0 + oy, x1 + ox, y1 + oy)


def find_blocks(
    weights: np.ndarray,
    min_t: float,
    offset: tuple[int, int] = (0, 0),
    min_pixels: int = 4,
    max_blocks: int = 12,
    shape: bool = True,
    boundary: bool = True,
) -> list[Block]:
    """Candidate blocks in a membership image (float32, values in [0, 1]).

    ``offset`` is the (x, y) of the image's top-left pixel in the frame. Components smaller
    than ``min_pixels`` are noise. At most ``max_blocks`` of the largest are returned.
    ``shape=False`` skips the rotated-rectangle aspect (``aspect`` is then the bounding box's);
    ``boundary=False`` skips the Roberts/histogram rectangle (``rect`` is then the grown
    component's box). The tracker's per-frame fast path turns both off: its centre, the
    soft-membership centroid over the grown region, already takes in the blur band that the
    boundary level exists to recover.
    """
    mask = (weights >= min_t).view(np.uint8)
    count = cv2.countNonZero(mask)
    if count < min_pixels:
        return []
    bbox = cv2.boundingRect(mask)
    single = count >= 0.45 * bbox[2] * bbox[3]
    if single and not shape and not boundary:
        return _compact_block(weights, mask, tuple(bbox), count, offset)  # type: ignore[arg-type]
    if single:
        # One compact blob (the usual case in a tracking window): no labelling pass needed.
        n, labels = 2, mask
        stats = np.array([[0, 0, 0, 0, 0], [*bbox, count]], dtype=np.int64)
    else:
        n, cc_labels, cc_stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        labels, stats = np.asarray(cc_labels, np.int32), np.asarray(cc_stats, np.int64)
    if n <= 1:
        return []
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = (np.argsort(-areas)[:max_blocks] + 1).tolist()
    rows = stats.tolist()
    h, w = weights.shape
    ox, oy = offset
    # where a component's grown ring may reach: the background and the component itself
    # (other components are kept out of it)
    free = (labels == 0).view(np.uint8) if n > 2 else None
    out: list[Block] = []
    for k in order:
        bx, by, bw, bh, npx = rows[k]
        if npx < min_pixels:
            break
        # Work in the component's box grown by 2 px, to catch its soft edge.
        x0, y0 = max(0, bx - 2), max(0, by - 2)
        x1, y1 = min(w, bx + bw + 2), min(h, by + bh + 2)
        lab = labels[y0:y1, x0:x1]
        comp = lab if single else (lab == k).view(np.uint8)
        grown = cv2.dilate(comp, _KERNEL3, iterations=2)
        if free is not None:
            np.bitwise_and(grown, free[y0:y1, x0:x1] | comp, out=grown)
        wsub = weights[y0:y1, x0:x1] * grown
        m = cv2.moments(wsub)
        if m["m00"] <= 0:
            continue
        cx = m["m10"] / m["m00"] + x0 + ox
        cy = m["m01"] / m["m00"] + y0 + oy
        if boundary:
            # Boundary level: Roberts cross on the membership, kept where it borders the region.
            edge = (roberts_edges(weights[y0:y1, x0:x1]) > 0.25).view(np.uint8) & np.asarray(grown)
            rect = _rectangle((comp | edge) * 255, x0 + ox, y0 + oy)
        else:
            rect = (float(x0 + ox), float(y0 + oy), float(x1 - 1 + ox), float(y1 - 1 + oy))
        if shape:
            pts = cv2.findNonZero(comp)
            (_, _), (rw, rh), _ = cv2.minAreaRect(pts)
            aspect = float(max(rw, rh) / max(min(rw, rh), 1.0))
        else:
            aspect = float(max(bw, bh) / max(min(bw, bh), 1))
        out.append(
            Block(
                centre=(float(cx), float(cy)),
                rect=rect,
                area=float(m["m00"]),
                n_pixels=npx,
                fill=npx / float(bw * bh),
                aspect=aspect,
            )
        )
    return out


def _compact_block(
    weights: np.ndarray,
    mask: np.ndarray,
    bbox: tuple[int, int, int, int],
    n_pixels: int,
    offset: tuple[int, int],
) -> list[Block]:
    """:func:`find_blocks` for one compact blob without the shape and boundary levels: the
    tracker's per-frame case, kept to a handful of calls (it runs ~16 times a frame)."""
    bx, by, bw, bh = bbox
    h, w = weights.shape
    x0, y0 = max(0, bx - 2), max(0, by - 2)
    x1, y1 = min(w, bx + bw + 2), min(h, by + bh + 2)
    grown = cv2.dilate(mask[y0:y1, x0:x1], _KERNEL3, iterations=2)
    m = cv2.moments(weights[y0:y1, x0:x1] * grown)
    m00 = m["m00"]
    if m00 <= 0:
        return []
    ox, oy = offset
    return [
        Block(
            centre=(m["m10"] / m00 + x0 + ox, m["m01"] / m00 + y0 + oy),
            rect=(float(x0 + ox), float(y0 + oy), float(x1 - 1 + ox), float(y1 - 1 + oy)),
            area=float(m00),
            n_pixels=n_pixels,
            fill=n_pixels / float(bw * bh),
            aspect=float(max(bw, bh) / max(min(bw, bh), 1)),
        )
    ]


def local_block(
    weights: np.ndarray,
    min_t: float,
    centre: tuple[float, float],
    half: float,
    offset: tuple[int, int] = (0, 0),
) -> Block | None:
    """The block-sized part of a larger region around an expected centre (frame pixels): the
    membership-weighted centroid of the square of half-side ``half`` there."""
    ox, oy = offset
    h, w = weights.shape
    x0, x1 = (
        max(0, int(round(centre[0] - ox - half))),
        min(w, int(round(centre[0] - ox + half)) + 1),
    )
    y0, y1 = (
        max(0, int(round(centre[1] - oy - half))),
        min(h, int(round(centre[1] - oy + half)) + 1),
    )
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    sub = weights[y0:y1, x0:x1]
    sub = sub * (sub >= min_t)
    m = cv2.moments(sub)
    if m["m00"] <= 0:
        return None
    n = int(np.count_nonzero(sub))
    return Block(
        centre=(m["m10"] / m["m00"] + x0 + ox, m["m01"] / m["m00"] + y0 + oy),
        rect=(float(x0 + ox), float(y0 + oy), float(x1 - 1 + ox), float(y1 - 1 + oy)),
        area=float(m["m00"]),
        n_pixels=n,
        fill=n / float((x1 - x0) * (y1 - y0)),
        aspect=1.0,
        merged=True,
    )


def split_blocks(
    weights: np.ndarray,
    min_t: float,
    side: float,
    offset: tuple[int, int] = (0, 0),
    min_pixels: int = 4,
) -> list[Block]:
    """The parts of a region larger than a block that an opening of about a quarter of a
    block's ``side`` cuts apart: a block that touches a same-coloured thing behind it (a
    poster's edge) through a thin bridge of blur. Each part's centre is the membership-weighted
    centroid of its opened core grown by one pixel; parts are ``merged``."""
    mask = (weights >= min_t).view(np.uint8)
    d = max(3, int(round(side / 4.0)) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))
    opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    h, w = weights.shape
    ox, oy = offset
    out: list[Block] = []
    for k in range(1, n):
        npx = int(stats[k, cv2.CC_STAT_AREA])
        if npx < min_pixels:
            continue
        bx, by, bw, bh = (int(v) for v in stats[k, :4])
        x0, y0 = max(0, bx - 1), max(0, by - 1)
        x1, y1 = min(w, bx + bw + 1), min(h, by + bh + 1)
        core = cv2.dilate((labels[y0:y1, x0:x1] == k).view(np.uint8), _KERNEL3)
        m = cv2.moments(weights[y0:y1, x0:x1] * core)
        if m["m00"] <= 0:
            continue
        out.append(
            Block(
                centre=(m["m10"] / m["m00"] + x0 + ox, m["m01"] / m["m00"] + y0 + oy),
                rect=(float(x0 + ox), float(y0 + oy), float(x1 - 1 + ox), float(y1 - 1 + oy)),
                area=float(m["m00"]),
                n_pixels=npx,
                fill=npx / float(bw * bh),
                aspect=float(max(bw, bh) / max(min(bw, bh), 1)),
                merged=True,
            )
        )
    return out
