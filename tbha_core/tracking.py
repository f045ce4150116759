"""Tracking the suit's blocks through the video (method.md §3), frame after frame.

Entry points:

* :func:`track` — the whole clip (or a range) from the first frame's labels.
* :func:`retrack` — after a user's correction on one frame: tracks forward from it until the
  new track rejoins the old one (or the clip ends).

Ours beyond the paper: each block's position is predicted (constant velocity) and searched
for only in a window around the prediction, widening while it is lost, so a frame costs a few
small regions instead of the whole image. The search has two stages: a small window just
larger than the block's last region first, accepted when each of a colour's blocks lies
whole inside its own one; only the other colours are searched in the full windows (on the
720p walk 94 % of the colours settle in the first stage, and a frame reads 23 000 pixels
instead of 58 000, with the same centres). Same-coloured blocks compete for candidates through
an assignment (``scipy.optimize.linear_sum_assignment``), not nearest-first; a block that is not
found is ``missing`` with zero confidence — never invented — and a re-found block must be within
reach of its parent joint. Colour models follow the light slowly, anchored to the first frame's.

The per-frame state and search are :class:`tbha_core.tracker.Tracker`; this module runs it
over a clip (decoding on another thread), undoes identity swaps (:mod:`tbha_core.swaps`) and
fills short gaps.

``options.method == "paper"`` runs the plain method for comparison: whole-frame search of every
colour in every frame with the fixed nominal models, greedy nearest-to-previous matching and the
paper's rectangle centre.
"""

from __future__ import annotations

import contextlib
import logging
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Protocol

import cv2
import numpy as np
from threadpoolctl import threadpool_limits

from tbha_core.errors import Cancelled, TbhaError
from tbha_core.labelling import FirstFrame, detect_first_frame
from tbha_core.progress import CancelToken, Progress, report
from tbha_core.skeleton import N_JOINTS
from tbha_core.suit import SuitLike
from tbha_core.swaps import repair_swaps, suit_pairs
from tbha_core.tracker import Tracker, initial_models, joints_by_colour
from tbha_core.tracks import JointState, Tracks2D

log = logging.getLogger(__name__)


#: Corrections: video frame -> joint index -> (x, y) pixels.
Corrections = Mapping[int, Mapping[int, tuple[float, float]]]


class FrameSource(Protocol):
    """What the tracker needs of a video (``tbha_core.video.Video`` is one)."""

    @property
    def n_frames(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    def frame(self, index: int) -> np.ndarray: ...
    def iter_frames(
        self, start: int = 0, stop: int | None = None
    ) -> Iterator[tuple[int, np.ndarray]]: ...


@dataclass(frozen=True, slots=True)
class TrackerOptions:
    """Settings of the tracker.

    method:          "robust" (ours) or "paper" (the plain method, for comparison).
    window:          search radius around the prediction, in block sides.
    max_lost_window: the widest search radius while a block is lost, in block sides.
    low_confidence:  below this a tracked joint counts as a problem (GUI, "next problem").
    fill_gaps:       fill gaps of missing frames up to this length by interpolation (0 = off).
    tolerance:       scales every colour model's spread (GUI tolerance control).
    """

    method: str = "robust"
    window: float = 1.6
    max_lost_window: float = 12.0
    low_confidence: float = 0.4
    fill_gaps: int = 0
    tolerance: float = 1.0

    def __post_init__(self) -> None:
        if self.method not in ("robust", "paper"):
            raise ValueError(f"method must be 'robust' or 'paper', got {self.method!r}")
        if self.fill_gaps < 0:
            raise ValueError("fill_gaps must be >= 0")


def first_frame(
    video: FrameSource, suit: SuitLike, frame: int = 0, options: TrackerOptions = TrackerOptions()
) -> FirstFrame:
    """Detect and label the blocks on ``frame`` (the GUI shows this for correction)."""
    image = video.frame(frame)
    # BLAS on one thread here too: multithreaded OpenBLAS gains nothing on these products,
    # and its idle threads then spin on the other core for about a tenth of a second, which
    # is where the tracking that follows decodes (the 720p walk tracked in 160 ms after a
    # multithreaded labelling, 128 ms after a single-threaded one; the labelling itself took
    # 174 ms either way).
    with threadpool_limits(1, "blas"):
        return detect_first_frame(
            image, joints_by_colour(suit), initial_models(suit, options.tolerance), frame
        )


def track(
    video: FrameSource,
    suit: SuitLike,
    *,
    start: int = 0,
    stop: int | None = None,
    labels: FirstFrame | None = None,
    corrections: Corrections | None = None,
    options: TrackerOptions = TrackerOptions(),
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
    undo_swaps: bool = True,
) -> Tracks2D:
    """Track every block from ``start`` to ``stop`` (exclusive; default: the end).

    ``labels`` are the start frame's labelled blocks (from :func:`first_frame`, perhaps fixed
    by the user); without them the start frame is detected and labelled by anatomy.
    ``corrections`` put joints where the user clicked, on any frame, and tracking continues
    from there. On cancel, :class:`Cancelled` is raised with the frames tracked so far in its
    ``partial`` attribute (a :class:`Tracks2D`). With ``undo_swaps`` (ours only) identity
    swaps between same-coloured blocks are found over the range and undone
    (:mod:`tbha_core.swaps`; the runs undone are listed in ``meta["swaps_undone"]``); a caller
    that tracks a clip in pieces turns it off and runs :func:`repair_swaps` over the whole.
    """
    n = video.n_frames
    stop = n if stop is None else min(stop, n)
    if not 0 <= start < stop:
        raise TbhaError(
            f"frame range {start}..{stop} is empty; the clip has {n} frames (0..{n - 1})"
        )
    if labels is None:
        labels = first_frame(video, suit, start, options)
    tracker = Tracker(suit, labels, options, (video.width, video.height))
    unfilled = replace(options, fill_gaps=0)
    tracks = _run(
        video, tracker, labels, start, stop, corrections or {}, None, unfilled, progress, cancel
    )
    # Swaps are undone before gaps are filled: a gap must not be bridged into a swapped run.
    if undo_swaps and options.method == "robust":
        tracks, undone = repair_swaps(tracks, suit_pairs(suit))
        if undone:
            tracks.meta["swaps_undone"] = [str(s) for s in undone]
    return fill_gaps(tracks, options.fill_gaps) if options.fill_gaps > 0 else tracks


_cv_lock = threading.Lock()
_cv_users = 0
_cv_threads = 0


@contextlib.contextmanager
def _opencv_single_threaded() -> Iterator[None]:
    """Run OpenCV's own parallel loops on one thread while tracking.

    Every call here works on a few thousand pixels, where OpenCV's thread pool costs more
    than it gives (connected components: 19 µs on one thread, 58 µs on two, far more on a
    busy machine), and the second core is decoding the video. Restored afterwards.
    """
    global _cv_users, _cv_threads
    with _cv_lock:
        if _cv_users == 0:
            _cv_threads = cv2.getNumThreads()
            cv2.setNumThreads(1)
        _cv_users += 1
    try:
        yield
    finally:
        with _cv_lock:
            _cv_users -= 1
            if _cv_users == 0:
                cv2.setNumThreads(_cv_threads)


def _run(*args: object, **kwargs: object) -> Tracks2D:
    # BLAS on one thread too: membership's small matrix products (tbha_core.colour) would
    # otherwise wake OpenBLAS's thread pool on every large window, which on a busy two-core
    # machine made tracking 1.7x slower in CPU time.
    with _opencv_single_threaded(), threadpool_limits(1, "blas"):
        return _run_frames(*args, **kwargs)  # type: ignore[arg-type]


def _run_frames(
    video: FrameSource,
    tracker: Tracker,
    labels: FirstFrame,
    start: int,
    stop: int,
    corrections: Corrections,
    old: Tracks2D | None,
    options: TrackerOptions,
    progress: Progress | None,
    cancel: CancelToken | None,
) -> Tracks2D:
    frames = np.arange(start, stop, dtype=np.int64)
    out_xy = np.full((len(frames), N_JOINTS, 2), np.nan)
    out_c = np.zeros((len(frames), N_JOINTS))
    out_s = np.full((len(frames), N_JOINTS), JointState.MISSING, dtype=np.uint8)
    out_a = np.full((len(frames), N_JOINTS), np.nan)
    rejoined_at = None
    agree = 0
    done = 0
    total = len(frames)
    try:
        for i, (fi, image) in enumerate(video.iter_frames(start, stop)):
            if cancel is not None and cancel.cancelled:
                raise Cancelled("tracking cancelled")
            fix = corrections.get(int(fi), {})
            if i == 0:
                xy = np.array(labels.xy, dtype=float)
                conf = np.where(np.all(np.isfinite(xy), axis=1), 1.0, 0.0)
            else:
                xy, conf = tracker.step(image)
                out_a[i] = tracker.last_area
            state = np.where(
                np.all(np.isfinite(xy), axis=1), JointState.TRACKED, JointState.MISSING
            )
            for j, p in fix.items():
                xy[j] = p
                conf[j] = 1.0
                state[j] = JointState.CORRECTED
            if fix:
                tracker.seed(fix)
            if i == 0:
                tracker.seed(
                    {j: tuple(xy[j]) for j in range(N_JOINTS) if np.all(np.isfinite(xy[j]))}
                )
                if options.method == "robust":
                    tracker.see_room(image)
            out_xy[i], out_c[i], out_s[i] = xy, conf, state
            if i % 10 == 9 and options.method == "robust":
                tracker.update_models(image, xy)
            done = i + 1
            if old is not None and i > 0:
                agree = agree + 1 if _agrees(old, int(fi), xy) else 0
                if agree >= 5:
                    rejoined_at = i
                    break
            if done % 10 == 0 or done == total:
                report(progress, done, total, "tracking")
    except Cancelled as exc:
        partial = _finish(
            frames[:done], out_xy[:done], out_c[:done], out_s[:done], out_a[:done], video, options
        )
        exc.partial = partial  # type: ignore[attr-defined]
        raise
    if done < total and rejoined_at is None:
        log.warning(
            "the video ended at frame %d, before the %d frames asked for", start + done, total
        )
    tracks = _finish(
        frames[:done], out_xy[:done], out_c[:done], out_s[:done], out_a[:done], video, options
    )
    report(progress, total, total, "tracking")
    return tracks


def _agrees(old: Tracks2D, frame: int, xy: np.ndarray, tol: float = 1.5) -> bool:
    try:
        r = old.row_of(frame)
    except KeyError:
        return False
    a, b = old.xy[r], xy
    fa, fb = np.all(np.isfinite(a), axis=1), np.all(np.isfinite(b), axis=1)
    if np.any(fa != fb):
        return False
    return bool(np.all(np.hypot(*(a[fa] - b[fa]).T) <= tol)) if fa.any() else True


def _finish(
    frames: np.ndarray,
    xy: np.ndarray,
    conf: np.ndarray,
    state: np.ndarray,
    area: np.ndarray,
    video: FrameSource,
    options: TrackerOptions,
) -> Tracks2D:
    tracks = Tracks2D(
        frames, xy, conf, state, (video.width, video.height), float(video.fps), area=area
    )
    if options.fill_gaps > 0:
        tracks = fill_gaps(tracks, options.fill_gaps)
    return tracks


def fill_gaps(tracks: Tracks2D, max_gap: int) -> Tracks2D:
    """Fill runs of at most ``max_gap`` missing frames between two known positions (linear).

    Filled joints are ``interpolated`` with confidence 0.3; longer gaps stay missing.
    """
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    n = tracks.n_frames
    for j in range(N_JOINTS):
        known = state[:, j] != JointState.MISSING
        i = 0
        while i < n:
            if known[i]:
                i += 1
                continue
            k = i
            while k < n and not known[k]:
                k += 1
            if 0 < i and k < n and (k - i) <= max_gap:
                t = (np.arange(i, k) - (i - 1)) / float(k - (i - 1))
                xy[i:k, j] = (1 - t)[:, None] * xy[i - 1, j] + t[:, None] * xy[k, j]
                conf[i:k, j] = 0.3
                state[i:k, j] = JointState.INTERPOLATED
            i = k
    return replace(tracks, xy=xy, confidence=conf, state=state)


def retrack(
    video: FrameSource,
    suit: SuitLike,
    tracks: Tracks2D,
    frame: int,
    corrections: Corrections,
    *,
    first: FirstFrame | None = None,
    options: TrackerOptions = TrackerOptions(),
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
) -> Tracks2D:
    """Re-track from ``frame`` (where the user corrected joints) until the new track rejoins
    ``tracks`` for 5 frames in a row or the tracked range ends; returns the merged tracks.

    ``first`` is the detection the clip was tracked from (colour models, the scene's white,
    block sizes); given, the correction starts at once, else ``frame`` is searched whole."""
    r = tracks.row_of(frame)
    xy = tracks.xy[r].copy()
    for j, p in corrections.get(frame, {}).items():
        xy[j] = p
    if first is None:
        image = video.frame(frame)
        first = detect_first_frame(
            image, joints_by_colour(suit), initial_models(suit, options.tolerance), frame
        )
    labels = replace(first.with_labels(xy), frame=frame)
    tracker = Tracker(suit, labels, options, (video.width, video.height))
    stop = int(tracks.frames[-1]) + 1
    new = _run(video, tracker, labels, frame, stop, corrections, tracks, options, progress, cancel)
    out_xy, out_c, out_s = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    rows = np.searchsorted(tracks.frames, new.frames)
    out_xy[rows], out_c[rows], out_s[rows] = new.xy, new.confidence, new.state
    area = None
    if tracks.area is not None and new.area is not None:
        area = tracks.area.copy()
        area[rows] = new.area
    return replace(tracks, xy=out_xy, confidence=out_c, state=out_s, area=area)
