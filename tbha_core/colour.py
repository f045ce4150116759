"""The colour model of method.md §2: normalised (r, g) chromaticity, one model per fabric.

Brightness is dropped: ``r = R / (R + G + B)``, ``g = G / (R + G + B)``. The white suit sits
near (1/3, 1/3); a block's pixels lie near its fabric's chromaticity, and a pixel that mixes
block and suit (the blur band at a block's edge) lies on the line between the two. Each model
therefore measures a pixel by

* ``t``: how far it lies from white toward the fabric (1 = pure fabric, 0 = white), and
* ``d``: its distance across that line, in units of the model's spread,

and gives it the membership ``clip(t, 0, 1)`` where ``d`` is small. That soft membership is
what lets block centres come out with sub-pixel accuracy.

Very dark pixels carry no reliable chromaticity and are never members of a fabric colour;
clipped highlights look white and so are not members either (a highlight makes a hole in a
block's region, which the boundary level and the soft centroid tolerate). The head's natural
black is found by low intensity instead (relative to the suit's white, so a dim room works
too).

Chromaticities are taken after dividing by the scene's white (``gains``), estimated from the
brightest near-white pixels, so a colour cast (tungsten light) does not move the models.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import cv2
import numpy as np

WHITE_RG = np.array([1.0 / 3.0, 1.0 / 3.0])
#: Below this intensity (0..255 mean of R, G, B) a pixel's chromaticity is noise.
MIN_INTENSITY = 18.0
#: A pixel with two or three channels at or above this is a clipped highlight: its
#: chromaticity has been pushed toward white, so it is never a fabric member anyway (t ≈ 0)
#: and is left out where colours are sampled. One clipped channel is only a bright, saturated
#: fabric (a lit red block has R at 255) and keeps a usable chromaticity.
CLIP_LEVEL = 250.0
BLACK = "black"
_ONES = np.ones((1, 3), np.float32)


def unclipped(bgr: np.ndarray) -> np.ndarray:
    """bool (H, W): fewer than two channels clipped (the median channel is below the level)."""
    b, g, r = cv2.split(bgr)
    median = cv2.max(cv2.max(cv2.min(b, g), cv2.min(g, r)), cv2.min(b, r))
    return median < CLIP_LEVEL


@dataclass(frozen=True, slots=True)
class ColourModel:
    """One fabric colour in white-balanced (r, g) chromaticity.

    mean:   (2,) chromaticity of the fabric.
    spread: standard deviation across the white-to-fabric line (chromaticity units).
    min_t:  how far toward the fabric a pixel must lie to count in the binary mask.
    dark:   True for the head's natural black: membership by low intensity, ``mean`` unused.
    """

    name: str
    mean: np.ndarray
    spread: float = 0.035
    min_t: float = 0.5
    dark: bool = False

    def __post_init__(self) -> None:
        m = np.asarray(self.mean, dtype=np.float64).reshape(-1)
        if m.shape != (2,):
            raise ValueError(f"mean: expected shape (2,), got {m.shape}")
        if not self.dark and np.linalg.norm(m - WHITE_RG) < 0.03:
            raise ValueError(f"colour {self.name!r} is too close to the suit's white to track")
        if not (0 < self.spread < 1):
            raise ValueError(f"spread must lie in (0, 1), got {self.spread}")
        m.setflags(write=False)
        object.__setattr__(self, "mean", m)

    @property
    def axis(self) -> np.ndarray:
        return self.mean - WHITE_RG

    def widened(self, factor: float) -> ColourModel:
        """The same model with its tolerance scaled (the GUI's tolerance control)."""
        return replace(self, spread=float(np.clip(self.spread * factor, 1e-3, 0.5)))


@dataclass(frozen=True, slots=True)
class Chroma:
    """A frame (or a region of it) in the colour model's terms.

    rg:        (H, W, 2) float32 white-balanced chromaticity.
    intensity: (H, W) float32 mean of R, G, B, 0..255 (before white balance).
    valid:     (H, W) bool, bright enough for a meaningful chromaticity.
    """

    rg: np.ndarray
    intensity: np.ndarray
    valid: np.ndarray


def chroma(bgr: np.ndarray, gains: np.ndarray | None = None) -> Chroma:
    """Chromaticity of a BGR uint8 image, after dividing R, G, B by ``gains``."""
    img = bgr.astype(np.float32)
    b, g, r = img[..., 0], img[..., 1], img[..., 2]
    intensity = (r + g + b) * (1.0 / 3.0)
    valid = intensity > MIN_INTENSITY
    if gains is not None:
        r = r / np.float32(gains[0])
        g = g / np.float32(gains[1])
        b = b / np.float32(gains[2])
    s = r + g + b
    s = np.where(s > 0, s, np.float32(1.0))
    rg = np.stack([r / s, g / s], axis=-1)
    return Chroma(rg=rg, intensity=intensity, valid=valid)


def membership(model: ColourModel, c: Chroma, white_level: float = 200.0) -> np.ndarray:
    """Soft membership (H, W) float32 in [0, 1] of each pixel in ``model``'s colour."""
    if model.dark:
        # Darker than 30 % of the suit's white is "black"; fade in over 10 %.
        lo, hi = 0.20 * white_level, 0.32 * white_level
        return np.clip((hi - c.intensity) / (hi - lo), 0.0, 1.0).astype(np.float32)
    axis = model.axis.astype(np.float32)
    norm2 = float(axis @ axis)
    d = c.rg - WHITE_RG.astype(np.float32)
    t = (d @ axis) / np.float32(norm2)
    # Distance across the white-fabric line, scaled: a pure fabric pixel lies on it.
    perp = d - t[..., None] * axis
    across = np.sqrt(np.einsum("...k,...k->...", perp, perp)) / np.float32(model.spread)
    # Beyond the fabric (t > 1) the pixel is more saturated than the model: still a member.
    w = np.clip(t, 0.0, 1.0) * _falloff(np.maximum(across - 1.0, 0.0))
    w[~c.valid] = 0.0
    return w.astype(np.float32)


def _falloff(excess: np.ndarray) -> np.ndarray:
    """Weight of a pixel lying ``excess`` spreads beyond the model's first spread across the
    white-fabric line: 1 at 0, smoothly to 0 at 2 (a cheap stand-in for a Gaussian tail)."""
    return np.clip(np.float32(1.0) - np.float32(0.25) * excess * excess, 0.0, 1.0)


@functools.lru_cache(maxsize=256)
def _linear_forms_cached(
    mean: tuple[float, float], spread: float, gains: tuple[float, ...]
) -> np.ndarray:
    model = ColourModel("_", np.array(mean), spread)
    return _linear_forms_uncached(model, np.array(gains) if gains else None)


def _linear_forms(model: ColourModel, gains: np.ndarray | None) -> np.ndarray:
    key = () if gains is None else tuple(float(g) for g in gains)
    return _linear_forms_cached((float(model.mean[0]), float(model.mean[1])), model.spread, key)


def _linear_forms_uncached(model: ColourModel, gains: np.ndarray | None) -> np.ndarray:
    """Rows over (B, G, R): numerators of t and of the across-distance, the balanced sum S
    and the raw sum R + G + B.

    With d = (r - 1/3, g - 1/3) and r = R'/S, g = G'/S (R' = R / gain), both ``t = d·a/|a|²``
    and the signed across-distance ``d·n`` (n the unit normal of the white-fabric line) are a
    linear form of (R', G', B') divided by S, so one ``cv2.transform`` computes them.
    """
    a = model.axis
    n2 = float(a @ a)
    nrm = np.array([-a[1], a[0]]) / np.sqrt(n2)
    inv = np.ones(3) if gains is None else 1.0 / np.asarray(gains, dtype=np.float64)  # R, G, B

    # d·c for c over (R', G') is c_r*(R' - S/3) + c_g*(G' - S/3), and S = R' + G' + B'.
    def form(cr: float, cg: float) -> np.ndarray:
        k = (cr + cg) / 3.0
        rgb = np.array([cr - k, cg - k, -k]) * inv
        return rgb[::-1]  # as B, G, R

    rows = np.stack(
        [
            form(a[0] / n2, a[1] / n2),
            form(nrm[0] / model.spread, nrm[1] / model.spread),
            inv[::-1],
            np.ones(3),  # the raw R + G + B, for the darkness test
        ]
    )
    return rows.astype(np.float32)


def linear_forms(model: ColourModel, gains: np.ndarray | None = None) -> np.ndarray:
    """The (4, 3) float32 matrix :func:`membership_bgr` applies to every pixel; a caller that
    scores many regions against one model passes it back as ``forms``."""
    return _linear_forms(model, gains)


def membership_bgr(
    bgr: np.ndarray,
    model: ColourModel,
    gains: np.ndarray | None = None,
    white_level: float = 200.0,
    *,
    forms: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`membership` computed straight from a BGR uint8 image (the tracker's fast path).

    Gives the same values as ``membership(model, chroma(bgr, gains), white_level)``.
    ``forms`` is ``linear_forms(model, gains)``, computed here when not given.
    """
    h, w = bgr.shape[:2]
    # Planar (rows, pixels) products by one small matrix product: several times faster than
    # cv2.transform's interleaved output on tracking windows (2 800 px: 11 µs against 50 µs),
    # and every later step then runs over contiguous rows.
    px = bgr.reshape(-1, 3) if bgr.flags.c_contiguous else bgr.astype(np.float32).reshape(-1, 3)
    px = px.astype(np.float32, copy=False)
    if model.dark:
        inten = px @ np.full(3, 1.0 / 3.0, np.float32)
        lo, hi = 0.20 * white_level, 0.32 * white_level
        inten -= np.float32(hi)
        inten *= np.float32(-1.0 / (hi - lo))
        np.maximum(inten, np.float32(0.0), out=inten)
        np.minimum(inten, np.float32(1.0), out=inten)
        return inten.reshape(h, w)
    out = (_linear_forms(model, gains) if forms is None else forms) @ px.T
    t = _membership_from_forms(out)
    return t.reshape(h, w)


def membership_windows(
    bgr: np.ndarray, jobs: list[tuple[tuple[int, int, int, int], np.ndarray]]
) -> list[np.ndarray]:
    """:func:`membership_bgr` of many windows of one image at once, each with its own model's
    :func:`linear_forms`: ``jobs`` holds ``((x0, y0, x1, y1), forms)``; fabric colours only.

    The tracker searches about sixteen small windows a frame: here every window's pixels go
    into one buffer, each run of windows sharing a model gets one small matrix product, and
    the element-wise steps run once over all of them instead of once per window.
    """
    spans = [(x1 - x0) * (y1 - y0) for (x0, y0, x1, y1), _ in jobs]
    total = sum(spans)
    if total == 0:
        return [np.zeros((y1 - y0, x1 - x0), np.float32) for (x0, y0, x1, y1), _ in jobs]
    px = np.empty((total, 3), np.uint8)
    a = 0
    for ((x0, y0, x1, y1), _), n in zip(jobs, spans, strict=True):
        px[a : a + n].reshape(y1 - y0, x1 - x0, 3)[...] = bgr[y0:y1, x0:x1]
        a += n
    # planar (channel, pixel) rows: each product then reads contiguous memory (a third
    # faster than through the transpose of the interleaved pixels)
    planar = cv2.transpose(px).astype(np.float32)
    out = np.empty((4, total), np.float32)
    a = start = 0
    for k, ((_, forms), n) in enumerate(zip(jobs, spans, strict=True)):
        a += n
        if k + 1 == len(jobs) or jobs[k + 1][1] is not forms:  # one product per model
            np.matmul(forms, planar[:, start:a], out=out[:, start:a])
            start = a
    t = _membership_from_forms(out)
    res = []
    a = 0
    for ((x0, y0, x1, y1), _), n in zip(jobs, spans, strict=True):
        res.append(t[a : a + n].reshape(y1 - y0, x1 - x0))
        a += n
    return res


def _membership_from_forms(out: np.ndarray) -> np.ndarray:
    """The membership from the four linear forms' values (rows of ``out``, see
    :func:`_linear_forms_uncached`), computed in place; returns the row that holds it."""
    inv_s = np.maximum(out[2], np.float32(1e-3), out=out[2])
    np.reciprocal(inv_s, out=inv_s)
    t = out[0]
    t *= inv_s
    across = np.abs(out[1], out=out[1])
    across *= inv_s
    across -= np.float32(1.0)
    np.clip(across, np.float32(0.0), np.float32(2.0), out=across)
    across *= across
    across *= np.float32(-0.25)
    across += np.float32(1.0)  # now the falloff, 1 - 0.25 * excess^2
    np.clip(t, np.float32(0.0), np.float32(1.0), out=t)
    t *= across
    t *= out[3] > np.float32(3.0 * MIN_INTENSITY)  # too dark: no chromaticity
    return t


def binary_mask(model: ColourModel, weights: np.ndarray) -> np.ndarray:
    """uint8 mask (0/255) of pixels that count as the colour for blob finding."""
    return ((weights >= model.min_t) * 255).astype(np.uint8)


def srgb_to_rg(rgb: Iterable[float]) -> np.ndarray:
    """Chromaticity (r, g) of one sRGB triple (R, G, B order)."""
    v = np.asarray(list(rgb), dtype=np.float64)
    s = v.sum()
    if s <= 0:
        return WHITE_RG.copy()
    return v[:2] / s


def models_from_colours(colours: Mapping[str, Iterable[float]]) -> dict[str, ColourModel]:
    """Initial models from nominal sRGB fabric colours (``black`` becomes the dark model)."""
    out: dict[str, ColourModel] = {}
    for name, rgb in colours.items():
        if name == BLACK:
            continue
        out[name] = ColourModel(name=name, mean=srgb_to_rg(rgb))
    out[BLACK] = ColourModel(name=BLACK, mean=WHITE_RG, dark=True)
    return out


def estimate_white(bgr: np.ndarray) -> tuple[np.ndarray, float]:
    """The scene's white: per-channel gains (R, G, B, mean 1) and the white's intensity.

    Taken from the brightest unclipped, low-saturation pixels (the suit and white walls
    under the scene's light): their mean colour is the illuminant.
    """
    small = bgr[::4, ::4].reshape(-1, 3).astype(np.float32)
    mx = small.max(axis=1)
    mn = small.min(axis=1)
    ok = (mx < CLIP_LEVEL) & (mx > 40)
    # Low saturation relative to the scene (a cast moves all of them together).
    sat = (mx - mn) / np.maximum(mx, 1.0)
    if ok.sum() < 50:
        return np.ones(3), 200.0
    thr_sat = np.quantile(sat[ok], 0.5)
    cand = ok & (sat <= thr_sat)
    inten = small.mean(axis=1)
    if cand.sum() < 50:
        cand = ok
    bright = cand & (inten >= np.quantile(inten[cand], 0.9))
    rgb = small[bright][:, ::-1].mean(axis=0)
    gains = rgb / rgb.mean()
    return gains.astype(np.float64), float(inten[bright].mean())


def sample_colour(
    bgr: np.ndarray, x: float, y: float, name: str, radius: int = 6, gains: np.ndarray | None = None
) -> ColourModel:
    """A model sampled from the pixels around a click at (x, y) (the GUI's colour picker).

    Takes the pixels within ``radius`` that lie farthest from white (the block, not the suit
    around it) and uses their median chromaticity and spread.
    """
    h, w = bgr.shape[:2]
    x0, x1 = max(0, int(round(x)) - radius), min(w, int(round(x)) + radius + 1)
    y0, y1 = max(0, int(round(y)) - radius), min(h, int(round(y)) + radius + 1)
    if x1 <= x0 or y1 <= y0:
        raise ValueError("the click lies outside the frame")
    c = chroma(bgr[y0:y1, x0:x1], gains)
    rg = c.rg[c.valid & unclipped(bgr[y0:y1, x0:x1])]
    if rg.shape[0] < 3:
        raise ValueError("too few usable pixels there (too dark or clipped); click on the block")
    dist = np.linalg.norm(rg - WHITE_RG, axis=1)
    core = rg[dist >= np.quantile(dist, 0.5)]
    mean = np.median(core, axis=0)
    if np.linalg.norm(mean - WHITE_RG) < 0.03:
        raise ValueError("that spot is the white suit, not a coloured block; click on the block")
    axis = (mean - WHITE_RG) / np.linalg.norm(mean - WHITE_RG)
    perp = (core - mean) - np.outer((core - mean) @ axis, axis)
    spread = float(np.clip(1.4826 * np.median(np.linalg.norm(perp, axis=1)) * 2.0, 0.015, 0.08))
    return ColourModel(name=name, mean=mean, spread=spread)


def adapt(
    model: ColourModel, observed_mean: np.ndarray, anchor: ColourModel, rate: float = 0.05
) -> ColourModel:
    """Move ``model`` toward an observed block chromaticity, never far from ``anchor``.

    The anchor is the model refined on the first frame; the model may drift at most two
    spreads from it, so it follows lighting changes without wandering onto the suit, the skin
    or the background.
    """
    if model.dark:
        return model
    new = (1 - rate) * model.mean + rate * np.asarray(observed_mean, dtype=np.float64)
    off = new - anchor.mean
    lim = 2.0 * anchor.spread
    n = float(np.linalg.norm(off))
    if n > lim:
        new = anchor.mean + off * (lim / n)
    return replace(model, mean=new)


def sample_fabric_rgb(bgr: np.ndarray, x: float, y: float, radius: int = 6) -> tuple[int, int, int]:
    """The fabric's sRGB (R, G, B) under white light, sampled around a click at (x, y).

    The frame's white is estimated and divided out, so the value can go into a suit profile
    (whose colours are nominal, white-light fabric colours) whatever the scene's light.
    Raises ValueError with a user-facing message when the spot is not a coloured block.
    """
    gains, _ = estimate_white(bgr)
    model = sample_colour(bgr, x, y, "sample", radius=radius, gains=gains)
    h, w = bgr.shape[:2]
    x0, x1 = max(0, int(round(x)) - radius), min(w, int(round(x)) + radius + 1)
    y0, y1 = max(0, int(round(y)) - radius), min(h, int(round(y)) + radius + 1)
    patch = bgr[y0:y1, x0:x1]
    c = chroma(patch, gains)
    wts = membership(model, c)
    core = wts >= 0.7
    rgb = (
        patch[core][:, ::-1].astype(np.float64) / gains
        if core.any()
        else patch.reshape(-1, 3)[:, ::-1] / gains
    )
    med = np.median(rgb, axis=0)
    med = med * (230.0 / max(med.max(), 1.0))
    r, g, b = (int(np.clip(round(v), 0, 255)) for v in med)
    return (r, g, b)
