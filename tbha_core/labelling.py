"""First-frame block detection and labelling by anatomy (method.md §1, §3).

In the first frame every colour is searched over the whole frame. Same-coloured blocks are
told apart by the paper's anatomical rules for an upright actor: head above neck above chest
above abdomen, arm joints above leg joints; two joints of one side-pair (if a suit gives a
colour to a left and a right joint) by the actor facing the camera (the actor's right on the
image's left). Candidates are ranked by how block-like they are: size like the other blocks,
square, and surrounded by the white suit (a poster on the wall is not).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from tbha_core.anatomy import label_body, torso_scale
from tbha_core.blocks import Block, find_blocks
from tbha_core.colour import (
    BLACK,
    WHITE_RG,
    Chroma,
    ColourModel,
    chroma,
    estimate_white,
    membership,
    membership_bgr,
)
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS, PARENT, rest_pose

#: Rest height of each joint, for ordering same-coloured joints top to bottom.
_REST_Y = {n: float(y) for n, y in zip(JOINTS, rest_pose(1.0)[:, 1], strict=True)}
_REST_X = {n: float(x) for n, x in zip(JOINTS, rest_pose(1.0)[:, 0], strict=True)}


@dataclass(frozen=True, slots=True)
class FirstFrame:
    """What the tracker found on its start frame.

    xy:          (16, 2) pixels, NaN where a joint's block was not found.
    candidates:  colour name -> every block candidate of that colour (for the GUI to offer).
    models:      colour models refined on this frame's blocks.
    gains:       (3,) the scene's white, R, G, B.
    white_level: intensity of the suit's white, 0..255.
    block_size:  typical block side in pixels.
    """

    frame: int
    xy: np.ndarray
    candidates: Mapping[str, tuple[Block, ...]]
    models: Mapping[str, ColourModel]
    gains: np.ndarray
    white_level: float
    block_size: float
    sizes: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, np.nan))

    def with_labels(self, xy: np.ndarray) -> FirstFrame:
        """The same detection with the user's labels (``(16, 2)``, NaN = not visible)."""
        arr = np.asarray(xy, dtype=float)
        if arr.shape != (N_JOINTS, 2):
            raise ValueError(f"xy: expected shape (16, 2), got {arr.shape}")
        return replace(self, xy=arr)


def suit_white_mask(c: Chroma, white_level: float, floor: float = 0.55) -> np.ndarray:
    """uint8 mask of pixels that look like the white suit (or a white wall) under the light:
    near-white chromaticity, brighter than ``floor`` times ``white_level``."""
    d = np.linalg.norm(c.rg - WHITE_RG.astype(np.float32), axis=-1)
    return ((d < 0.035) & (c.intensity > floor * white_level) & c.valid).astype(np.uint8)


def _suit_white(c: Chroma, white: np.ndarray, blocks: list[Block]) -> float | None:
    """The suit's own white: the bright end of the white ring around the likeliest blocks.

    The scene's white (:func:`estimate_white`) is dominated by walls when the actor is small
    in the frame; the suit, lit in front of them, is often much brighter (a grey-white wall
    at 0.7 of it), and telling the two apart is what rejects a coloured square on the wall.
    """
    h, w = white.shape
    levels = []
    for b in blocks:
        s = max(3, int(round(b.size * 0.8)))
        x0, y0, x1, y1 = (int(round(v)) for v in b.rect)
        sl = (slice(max(0, y0 - s), min(h, y1 + s + 1)), slice(max(0, x0 - s), min(w, x1 + s + 1)))
        ring = c.intensity[sl][white[sl] > 0]
        if ring.size >= 8:
            levels.append(float(np.percentile(ring, 90)))
    # Some of these blocks may be squares on the wall: the suit is the brighter end.
    return float(np.percentile(levels, 75)) if levels else None


def _suit_adjacency(white: np.ndarray, b: Block) -> float:
    """Share of the ring around a block that is suit-white."""
    h, w = white.shape
    s = max(3, int(round(b.size * 0.6)))
    x0, y0, x1, y1 = (int(round(v)) for v in b.rect)
    ox0, oy0, ox1, oy1 = max(0, x0 - s), max(0, y0 - s), min(w, x1 + s + 1), min(h, y1 + s + 1)
    ring = white[oy0:oy1, ox0:ox1]
    inner = white[max(0, y0) : min(h, y1 + 1), max(0, x0) : min(w, x1 + 1)]
    n_ring = ring.size - inner.size
    if n_ring <= 0:
        return 0.0
    return float(ring.sum() - inner.sum()) / n_ring


def _suit_beside(white: np.ndarray, b: Block) -> float:
    """The largest share of suit-white in the four bands beside a block (left, right, above,
    below): a block at the end of a sleeve (a hand, a foot) borders the suit on one side only,
    and its ring is mostly the room."""
    h, w = white.shape
    s = max(3, int(round(b.size * 0.6)))
    x0, y0, x1, y1 = (int(round(v)) for v in b.rect)
    cols, rows = slice(max(0, x0), min(w, x1 + 1)), slice(max(0, y0), min(h, y1 + 1))
    bands = (
        white[rows, max(0, x0 - s) : max(0, x0)],
        white[rows, min(w, x1 + 1) : min(w, x1 + 1 + s)],
        white[max(0, y0 - s) : max(0, y0), cols],
        white[min(h, y1 + 1) : min(h, y1 + 1 + s), cols],
    )
    return max((float(band.mean()) for band in bands if band.size), default=0.0)


def _score(b: Block, adjacency: float, typical: float | None) -> float:
    square = min(1.0, b.fill / 0.5) * (1.0 if b.aspect < 2.5 else 0.3)
    size = 1.0 if typical is None else float(np.exp(-0.5 * (np.log(b.size / typical) / 0.5) ** 2))
    return adjacency * square * size * np.sqrt(b.area)


#: Candidates within this factor of one size count as that size.
_SIZE_SPREAD = 1.35


def _typical_size(
    found: Mapping[str, list[tuple[Block, float]]],
) -> tuple[float | None, list[Block]]:
    """The suit's block size on this frame, and each colour's best candidate of that size.

    The suit's blocks are all one size, and every colour has one: the size that the most
    colours have a candidate near (then the most candidates) is theirs. Taking each colour's
    most block-like candidate instead, a cluttered room's posters, larger and as square,
    outweighed a far actor's blocks (a 39 px "typical" block where the suit's are 9-10 px)."""
    sizes = [b.size for lst in found.values() for b, _ in lst]
    if not sizes:
        return None, []

    def near(s: float, lst: list[tuple[Block, float]]) -> list[tuple[Block, float]]:
        return [(b, adj) for b, adj in lst if abs(np.log(b.size / s)) <= np.log(_SIZE_SPREAD)]

    def support(s: float) -> tuple[int, int]:  # (colours, candidates) near size s
        counts = [len(near(s, lst)) for lst in found.values()]
        return sum(k > 0 for k in counts), sum(counts)

    s0 = max(sizes, key=support)  # the first of the best, as the candidates come
    firsts = [
        max(c, key=lambda t: _score(t[0], t[1], None))[0]
        for lst in found.values()
        if (c := near(s0, lst))
    ]
    return float(np.median([b.size for b in firsts])), firsts


def _block_sized(b: Block, typical: float | None) -> bool:
    """A candidate the size of a block: not a speck of skin, not a poster."""
    return typical is None or 0.4 <= b.size / typical <= 2.8


#: The suit's white shades down to about this share of its lit front (the sides of limbs);
#: a grey-white wall behind the actor is usually darker.
_SUIT_FLOOR = 0.75
#: Fallback body scale when the torso blocks are not both found: the default suit's blocks are
#: about a seventh of the hip-to-neck length.
_BLOCKS_PER_TORSO = 7.0


def _own_colour(
    c: Chroma, b: Block, name: str, models: Mapping[str, ColourModel], white_level: float
) -> bool:
    """Whether a block found for colour ``name`` is nearer that colour than any other suit
    colour (a purple suit's magenta blocks pass purple's threshold too): the median
    chromaticity of its member pixels, against every model's fabric colour."""
    h, w = c.intensity.shape
    x0, y0, x1, y1 = (int(round(v)) for v in b.rect)
    sl = (slice(max(0, y0), min(h, y1 + 1)), slice(max(0, x0), min(w, x1 + 1)))
    sub = Chroma(c.rg[sl], c.intensity[sl], c.valid[sl])
    # The pixels of the rectangle that pass any suit colour's threshold, not only this one's
    # (which would be the ones leaning its way); their median colour.
    core = np.zeros(sub.valid.shape, bool)
    for m in models.values():
        if not m.dark:
            core |= membership(m, sub, white_level) >= m.min_t
    if core.sum() < 4:
        return True
    d = np.median(sub.rg[core], axis=0) - WHITE_RG
    # By hue, the direction from white: shading, blur and compression wash a fabric's colour
    # towards white (its saturation), much less round it.
    own = _angle(d, models[name].axis)
    return all(
        _angle(d, m.axis) >= own - _NEARER_DEG
        for other, m in models.items()
        if other != name and not m.dark
    )


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in degrees between two chromaticity directions."""
    return abs(float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))))


#: A block belongs to another colour when its hue is this many degrees nearer that one.
_NEARER_DEG = 5.0


def _order_same_colour(joints: tuple[str, ...], blocks: list[Block]) -> dict[str, Block]:
    """Label up to len(joints) blocks of one colour by the anatomical rules."""
    if not blocks or not joints:
        return {}
    if len(joints) == 1:
        return {joints[0]: blocks[0]}
    a, b = joints[0], joints[1]
    if len(blocks) == 1:
        # One block seen: give it to the joint whose expected height fits it best later;
        # here, by rest height the upper joint is likelier visible (the lower may be hidden).
        upper = a if _REST_Y[a] >= _REST_Y[b] else b
        return {upper: blocks[0]}
    p, q = blocks[0], blocks[1]
    if abs(_REST_Y[a] - _REST_Y[b]) > 0.05:
        upper, lower = (a, b) if _REST_Y[a] > _REST_Y[b] else (b, a)
        top, bottom = (p, q) if p.centre[1] <= q.centre[1] else (q, p)
        return {upper: top, lower: bottom}
    # Same height: a left/right pair. Actor faces the camera: actor's right is image left.
    right, left = (a, b) if _REST_X[a] < _REST_X[b] else (b, a)
    west, east = (p, q) if p.centre[0] <= q.centre[0] else (q, p)
    return {right: west, left: east}


#: Frames larger than this (pixels on the long side) are searched whole at a reduced size,
#: then each labelled block is measured again at full size: a 4K frame's whole-frame search
#: at full size took 2.5-10 s.
DETECT_MAX_SIDE = 2000


def detect_first_frame(
    image: np.ndarray,
    joints_by_colour: Mapping[str, tuple[str, ...]],
    models: Mapping[str, ColourModel],
    frame: int = 0,
) -> FirstFrame:
    """Find and label every block on one frame (BGR uint8), searching the whole frame.

    ``joints_by_colour`` maps each colour name to the joints wearing it (skeleton order);
    ``models`` the initial colour models (from the suit's nominal colours).
    """
    h, w = image.shape[:2]
    k = int(np.ceil(max(h, w) / DETECT_MAX_SIDE))
    if k <= 1:
        return _detect(image, joints_by_colour, models, frame)
    small = cv2.resize(image, (w // k, h // k), interpolation=cv2.INTER_AREA)
    ff = _detect(small, joints_by_colour, models, frame)
    return _full_size(ff, image, float(k), joints_by_colour)


def _full_size(
    ff: FirstFrame, image: np.ndarray, k: float, joints_by_colour: Mapping[str, tuple[str, ...]]
) -> FirstFrame:
    """A detection made on a frame reduced ``k`` times, in full-size pixels, each labelled
    block measured again on the full frame."""

    def up(b: Block) -> Block:
        x0, y0, x1, y1 = b.rect
        return replace(
            b,
            centre=((b.centre[0] + 0.5) * k - 0.5, (b.centre[1] + 0.5) * k - 0.5),
            rect=(x0 * k, y0 * k, (x1 + 1) * k - 1, (y1 + 1) * k - 1),
            area=b.area * k * k,
            n_pixels=int(b.n_pixels * k * k),
        )

    xy = (np.asarray(ff.xy, dtype=float) + 0.5) * k - 0.5
    sizes = np.asarray(ff.sizes, dtype=float) * k
    h, w = image.shape[:2]
    colour_of = {INDEX[j]: c for c, js in joints_by_colour.items() for j in js}
    for j in range(N_JOINTS):
        name = colour_of.get(j)
        if name is None or name not in ff.models or not np.isfinite(xy[j]).all():
            continue
        half = 1.5 * (sizes[j] if np.isfinite(sizes[j]) else ff.block_size * k)
        x0, x1 = max(0, int(xy[j, 0] - half)), min(w, int(xy[j, 0] + half) + 1)
        y0, y1 = max(0, int(xy[j, 1] - half)), min(h, int(xy[j, 1] + half) + 1)
        if x1 - x0 < 3 or y1 - y0 < 3:
            continue
        model = ff.models[name]
        weights = membership_bgr(image[y0:y1, x0:x1], model, ff.gains, ff.white_level)
        found = find_blocks(weights, model.min_t, offset=(x0, y0), shape=False, boundary=False)
        if found:
            best = min(
                found, key=lambda b: np.hypot(b.centre[0] - xy[j, 0], b.centre[1] - xy[j, 1])
            )
            xy[j], sizes[j] = best.centre, best.size
    candidates = {name: tuple(up(b) for b in cands) for name, cands in ff.candidates.items()}
    return replace(ff, xy=xy, sizes=sizes, candidates=candidates, block_size=ff.block_size * k)


def _detect(
    image: np.ndarray,
    joints_by_colour: Mapping[str, tuple[str, ...]],
    models: Mapping[str, ColourModel],
    frame: int = 0,
) -> FirstFrame:
    gains, white_level = estimate_white(image)
    c = chroma(image, gains)
    white = suit_white_mask(c, white_level)
    on_suit = white.copy()
    h, w = image.shape[:2]
    min_px = max(4, int(round(6 * (h / 720.0) ** 2)))
    found: dict[str, list[tuple[Block, float]]] = {}
    for name, joints in joints_by_colour.items():
        if name == BLACK or not joints:
            continue
        weights = membership_bgr(image, models[name], gains, white_level)
        on_suit |= (weights >= models[name].min_t).view(np.uint8)
        blocks = find_blocks(weights, models[name].min_t, min_pixels=min_px, max_blocks=20)
        blocks = [b for b in blocks if _own_colour(c, b, name, models, white_level)]
        found[name] = [(b, _suit_adjacency(white, b)) for b in blocks]
    typical, firsts = _typical_size(found)
    # Adjacency again against the suit's own white, so that a wall no longer counts as suit.
    # Candidates are kept by their adjacency to anything white, and ranked by their
    # adjacency to the suit's own white, so that a wall no longer counts as suit.
    suit_level = _suit_white(c, white, firsts)
    strict = {k: [adj for _, adj in v] for k, v in found.items()}
    if suit_level is not None:
        suit = suit_white_mask(c, suit_level, _SUIT_FLOOR)
        strict = {k: [_suit_adjacency(suit, b) for b, _ in v] for k, v in found.items()}
    xy = np.full((N_JOINTS, 2), np.nan)
    sizes = np.full(N_JOINTS, np.nan)
    candidates: dict[str, tuple[Block, ...]] = {}
    scored: dict[str, list[tuple[Block, float]]] = {}
    for name, lst in found.items():
        both = [(b, adj, st) for (b, adj), st in zip(lst, strict[name], strict=True)]
        both.sort(key=lambda t: -_score(t[0], t[2], typical))
        scored[name] = [
            (b, _score(b, st, typical))
            for b, adj, st in both
            if (adj >= 0.15 or _suit_beside(white, b) >= 0.5) and _block_sized(b, typical)
        ]
        candidates[name] = tuple(b for b, _, _ in both)
        joints = joints_by_colour[name]
        good = [b for b, _ in scored[name]]
        for joint, blk in _order_same_colour(joints, good[: len(joints)]).items():
            xy[INDEX[joint]] = blk.centre
            sizes[INDEX[joint]] = blk.size
    # The rules above give a first guess and the body's scale; the whole body then picks its
    # blocks together (tbha_core.anatomy).
    block = typical if typical is not None else 10.0 * h / 720.0
    scale = torso_scale(xy) or _BLOCKS_PER_TORSO * block
    heads = joints_by_colour.get(BLACK, ())
    chosen = label_body(joints_by_colour, scored, on_suit, scale, block, skip=heads)
    xy[:] = np.nan
    sizes[:] = np.nan
    for j, blk in chosen.items():
        xy[j], sizes[j] = blk.centre, blk.size
    size = typical if typical is not None else 10.0 * h / 720.0
    # The head: the natural black above the neck.
    _label_head(image, c, models, joints_by_colour, white_level, xy, sizes, size, candidates)
    refined = refine_models(models, c, xy, size, white_level)
    return FirstFrame(frame, xy, candidates, refined, gains, white_level, size, sizes)


def _label_head(
    image: np.ndarray,
    c: Chroma,
    models: Mapping[str, ColourModel],
    joints_by_colour: Mapping[str, tuple[str, ...]],
    white_level: float,
    xy: np.ndarray,
    sizes: np.ndarray,
    size: float,
    candidates: dict[str, tuple[Block, ...]],
) -> None:
    heads = joints_by_colour.get(BLACK, ())
    if not heads:
        return
    head = INDEX[heads[0]]
    anchor = xy[PARENT[head]] if PARENT[head] >= 0 else np.array([np.nan, np.nan])
    h, w = image.shape[:2]
    if np.all(np.isfinite(anchor)):
        reach = 6.0 * size
        x0, x1 = int(max(0, anchor[0] - reach)), int(min(w, anchor[0] + reach))
        y0, y1 = int(max(0, anchor[1] - 1.6 * reach)), int(min(h, anchor[1] + 0.2 * size))
    else:
        x0, y0, x1, y1 = 0, 0, w, h
    if x1 - x0 < 3 or y1 - y0 < 3:
        return
    sub = Chroma(c.rg[y0:y1, x0:x1], c.intensity[y0:y1, x0:x1], c.valid[y0:y1, x0:x1])
    weights = membership(models[BLACK], sub, white_level)
    blocks = find_blocks(weights, models[BLACK].min_t, offset=(x0, y0), min_pixels=6)
    blocks = [b for b in blocks if b.size < 8 * size]
    candidates[BLACK] = tuple(blocks)
    if blocks:
        if np.all(np.isfinite(anchor)):
            best = max(
                blocks,
                key=lambda b: b.area / (1.0 + np.hypot(*(np.subtract(b.centre, anchor))) / size),
            )
        else:
            best = blocks[0]
        xy[head] = best.centre
        sizes[head] = best.size


def refine_models(
    models: Mapping[str, ColourModel], c: Chroma, xy: np.ndarray, size: float, white_level: float
) -> dict[str, ColourModel]:
    """Re-estimate each colour's model from the pixels of its labelled blocks."""
    out = dict(models)
    h, w = c.intensity.shape
    by_colour: dict[str, list[np.ndarray]] = {}
    for name, model in models.items():
        if model.dark:
            continue
        by_colour[name] = []
    r = max(2, int(round(size * 0.5)))
    for name, model in models.items():
        if model.dark:
            continue
        pix: list[np.ndarray] = []
        for j in range(N_JOINTS):
            if not np.all(np.isfinite(xy[j])):
                continue
            x, y = int(round(xy[j][0])), int(round(xy[j][1]))
            x0, x1, y0, y1 = max(0, x - r), min(w, x + r + 1), max(0, y - r), min(h, y + r + 1)
            sub = Chroma(c.rg[y0:y1, x0:x1], c.intensity[y0:y1, x0:x1], c.valid[y0:y1, x0:x1])
            wts = membership(model, sub, white_level)
            core = wts >= 0.8
            if core.sum() >= 3:
                pix.append(sub.rg[core])
        if not pix:
            continue
        allp = np.concatenate(pix).astype(np.float64)
        mean = np.median(allp, axis=0)
        axis = (mean - WHITE_RG) / max(np.linalg.norm(mean - WHITE_RG), 1e-6)
        perp = (allp - mean) - np.outer((allp - mean) @ axis, axis)
        spread = float(np.clip(3.0 * 1.4826 * np.median(np.linalg.norm(perp, axis=1)), 0.02, 0.06))
        if np.linalg.norm(mean - WHITE_RG) > 0.05:
            out[name] = replace(model, mean=mean, spread=spread)
    return out
