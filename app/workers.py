"""Long core work off the GUI thread: the core's progress callback and cancel token, as Qt.

A :class:`Task` runs one plain function on a thread pool. The function gets the task and
calls core entry points with ``progress=task.report`` and ``cancel=task.token``; it may hand
intermediate results to ``task.publish`` (shown as they come). The task emits, in the GUI
thread: ``progress(done, total, stage)``, ``partial(value)``, then one of
``succeeded(result)``, ``cancelled(partial or None)``, ``failed(exception)``, and last
``finished()``.

The core functions wrapped here (:func:`track_in_chunks`, :func:`reconstruct_points`) know
nothing of Qt either; :class:`FrameLoader` decodes the frame the user asked for last, so a
fast scrub never queues up decodes.
"""

from __future__ import annotations

import importlib.util
import logging
import threading
import traceback
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from tbha_core.errors import Cancelled, TbhaError
from tbha_core.labelling import FirstFrame
from tbha_core.progress import CancelToken, Progress
from tbha_core.swaps import repair_swaps, suit_pairs
from tbha_core.tracking import TrackerOptions, fill_gaps, track
from tbha_core.tracks import Tracks2D

log = logging.getLogger(__name__)

_POOL: QThreadPool | None = None


def pool() -> QThreadPool:
    """The pool tasks run on (its own, so the global pool stays free for Qt)."""
    global _POOL
    if _POOL is None:
        _POOL = QThreadPool()
        _POOL.setMaxThreadCount(3)
    return _POOL


class Task(QObject):
    """One piece of long work (see the module docstring)."""

    progress = Signal(int, int, str)
    partial = Signal(object)
    succeeded = Signal(object)
    cancelled = Signal(object)
    failed = Signal(object)
    finished = Signal()

    def __init__(self, name: str, label: str, fn: Callable[[Task], Any],
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.name = name
        self.label = label
        self.token = CancelToken()
        self.done = False
        self.outcome = ""  # "succeeded", "cancelled" or "failed" once done
        self.error_details = ""
        self.exception: BaseException | None = None
        self.generation = 0  # which session it belongs to (set by its owner)
        self._fn = fn
        self.finished.connect(self._mark_done)

    def start(self) -> None:
        pool().start(_Runnable(self))

    def cancel(self) -> None:
        self.token.cancel()

    @property
    def is_cancelled(self) -> bool:
        return self.token.cancelled

    def report(self, done: int, total: int, stage: str) -> None:
        """The core's progress callback (called in the worker thread)."""
        self.progress.emit(int(done), int(total), str(stage))

    def publish(self, value: object) -> None:
        """Hand an intermediate result to the GUI (called in the worker thread)."""
        self.partial.emit(value)

    def _mark_done(self) -> None:
        self.done = True

    def run_here(self) -> None:
        """Run the function in the calling thread (the pool's runnable calls this)."""
        try:
            result = self._fn(self)
        except Cancelled as exc:
            self.outcome = "cancelled"
            self.cancelled.emit(getattr(exc, "partial", None))
        except Exception as exc:  # every failure reaches the GUI as a signal, never lost
            self.outcome = "failed"
            self.exception = exc
            self.error_details = traceback.format_exc()
            if not isinstance(exc, _expected_errors()):
                log.error("%s failed:\n%s", self.name, self.error_details)
            self.failed.emit(exc)
        else:
            if self.token.cancelled:
                self.outcome = "cancelled"
                self.cancelled.emit(result)
            else:
                self.outcome = "succeeded"
                self.succeeded.emit(result)
        finally:
            self.finished.emit()


def _expected_errors() -> tuple[type[BaseException], ...]:
    from tbha_core.errors import TbhaError

    return (TbhaError,)


class _Runnable(QRunnable):
    def __init__(self, task: Task) -> None:
        super().__init__()
        self.task = task
        self.setAutoDelete(True)

    def run(self) -> None:
        self.task.run_here()


# -- tracking in chunks --------------------------------------------------------------------------
def concat_tracks(a: Tracks2D | None, b: Tracks2D, skip_first: bool) -> Tracks2D:
    """``a`` followed by ``b`` (without its first row if it repeats ``a``'s last frame)."""
    if skip_first:
        b = Tracks2D(
            b.frames[1:], b.xy[1:], b.confidence[1:], b.state[1:], b.image_size, b.fps,
            area=None if b.area is None else b.area[1:],
        )
    if a is None:
        return b
    area = None if a.area is None or b.area is None else np.concatenate([a.area, b.area])
    return Tracks2D(
        np.concatenate([a.frames, b.frames]), np.concatenate([a.xy, b.xy]),
        np.concatenate([a.confidence, b.confidence]), np.concatenate([a.state, b.state]),
        a.image_size, a.fps, area=area,
    )


def _seed(tracks: Tracks2D, lookback: int) -> np.ndarray:
    """Start positions for the next chunk: the last row, with each joint lost in it at its
    last position seen within ``lookback`` frames (so the next chunk still looks for it)."""
    xy = np.array(tracks.xy[-1])
    for j in range(xy.shape[0]):
        if np.all(np.isfinite(xy[j])):
            continue
        seen = np.flatnonzero(np.all(np.isfinite(tracks.xy[-lookback:, j]), axis=1))
        if seen.size:
            xy[j] = tracks.xy[-lookback:, j][seen[-1]]
    return xy


def track_in_chunks(
    video: Any,
    suit: Any,
    first: FirstFrame,
    *,
    start: int,
    stop: int,
    corrections: Mapping[int, Mapping[int, tuple[float, float]]],
    options: TrackerOptions,
    chunk: int = 50,
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
    publish: Callable[[Tracks2D], None] | None = None,
) -> Tracks2D:
    """``tracking.track`` over ``start..stop`` in chunks of ``chunk`` frames, publishing the
    tracks so far after each, so the GUI fills in while it runs.

    Each chunk starts on the previous chunk's last frame, labelled with its result (the
    colour models and block sizes of ``first`` carry over; the velocity restarts at zero).
    Gaps are filled over the whole range at the end. On cancel, :class:`Cancelled` carries
    everything tracked so far in ``partial``.
    """
    chunk = max(2, int(chunk))
    per_chunk = replace(options, fill_gaps=0)
    total = stop - start
    out: Tracks2D | None = None
    labels = first
    a = start
    while True:
        b = min(stop, a + chunk)
        offset = 0 if out is None else out.n_frames - 1

        def chunk_progress(done: int, _total: int, stage: str, offset: int = offset) -> None:
            if progress is not None:
                progress(min(offset + done, total), total, stage)

        try:
            part = track(video, suit, start=a, stop=b, labels=labels, corrections=corrections,
                         options=per_chunk, progress=chunk_progress, cancel=cancel,
                         undo_swaps=False)
        except Cancelled as exc:
            got = getattr(exc, "partial", None)
            if got is not None and got.n_frames > (0 if out is None else 1):
                out = concat_tracks(out, got, skip_first=out is not None)
            err = Cancelled("tracking cancelled")
            err.partial = out  # type: ignore[attr-defined]
            raise err from None
        out = concat_tracks(out, part, skip_first=out is not None)
        if publish is not None and b < stop:
            publish(out)
        if b >= stop or part.n_frames < b - a:
            break
        labels = first.with_labels(_seed(out, chunk))
        a = b - 1
    if options.method == "robust":  # over the whole range: a swap may span chunks
        out, _ = repair_swaps(out, suit_pairs(suit))
    if options.fill_gaps > 0:
        out = fill_gaps(out, options.fill_gaps)
    return out


def reconstruct_points(tracks: Tracks2D, settings: Any, *, video: Any = None,
                       progress: Progress | None = None,
                       cancel: CancelToken | None = None) -> tuple[Any, Any]:
    """Calibrate the camera from the tracks and build the 3D joints: ``(points, camera)``.

    ``video`` (a path): the clip, whose first tracked frame shows the room's verticals for
    the camera's pitch (:mod:`tbha_core.vertical`), as ``tbha run`` measures it."""
    from tbha_core.calibration import calibrate, focal_prior
    from tbha_core.vertical import camera_pitch, clip_up

    if not reconstruction_available():
        raise TbhaError("3D reconstruction is not in this build of TBHA yet")
    from tbha_core.reconstruction import ReconstructOptions, reconstruct

    w, h = tracks.image_size
    prior = focal_prior(w, h, focal_mm=settings.focal_mm, sensor_mm=settings.sensor_mm,
                        hfov_deg=settings.hfov_deg)
    if progress is not None:
        progress(0, 1, "calibrating")
    cal = calibrate(tracks, height=settings.height, prior=prior, method=settings.calibration)
    if video is not None:
        pitch, roll, line = clip_up(video, tracks, cal.camera)
    else:
        pitch, roll, line = camera_pitch(None, tracks.xy[0], cal.camera)
    log.info("%s", line)
    if cancel is not None:
        cancel.raise_if_cancelled()
    options = ReconstructOptions(pitch_deg=pitch, roll_deg=roll)
    points = reconstruct(tracks, cal.camera, height=settings.height, progress=progress,
                         cancel=cancel, options=options)
    points.meta["camera_pitch_line"] = line  # for the 3D view, as tbha run reports it
    return points, points.camera or cal.camera  # levelled with the points


def reconstruction_available() -> bool:
    return importlib.util.find_spec("tbha_core.reconstruction") is not None


# -- frames for the view -------------------------------------------------------------------------
class FrameLoader(QObject):
    """Decodes the most recently requested frame on a background thread.

    ``request(i)`` returns at once; ``loaded(i, image)`` follows in the GUI thread. Requests
    that arrive while a frame decodes replace each other: only the newest is decoded next.
    When no request came for ``idle_s`` it reads the next ``read_ahead`` frames into the
    video's cache (a forward read costs a fraction of a seek), so stepping on from where the
    user stopped does not wait for the decoder, while a fast scrub is not slowed by it.
    """

    loaded = Signal(int, object)
    failed = Signal(int, object)

    def __init__(self, parent: QObject | None = None, read_ahead: int = 6,
                 idle_s: float = 0.12) -> None:
        super().__init__(parent)
        self.read_ahead = read_ahead
        self.idle_s = idle_s
        self._video: Any = None
        self._wanted: int | None = None
        self._ahead: list[int] = []
        self._cond = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._loop, name="frame-loader", daemon=True)
        self._thread.start()

    def set_video(self, video: Any) -> None:
        with self._cond:
            self._video = video
            self._wanted = None
            self._ahead = []

    def request(self, index: int) -> None:
        with self._cond:
            self._wanted = int(index)
            self._cond.notify()

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        fresh = False
        while True:
            with self._cond:
                while self._wanted is None and not self._ahead and not self._stop:
                    self._cond.wait()
                if self._wanted is None and self._ahead and fresh and not self._stop:
                    self._cond.wait(self.idle_s)  # reading ahead waits for a pause
                fresh = False
                if self._stop:
                    return
                video = self._video
                if self._wanted is not None:
                    index, wanted = self._wanted, True
                    self._wanted = None
                    n = int(getattr(video, "n_frames", 0)) if video is not None else 0
                    self._ahead = list(range(index + 1, min(n, index + 1 + self.read_ahead)))
                    fresh = True
                else:
                    index, wanted = self._ahead.pop(0), False
            if video is None:
                continue
            try:
                image = video.frame(index)
            except Exception as exc:  # shown to the user by the receiver
                if wanted:
                    self.failed.emit(index, exc)
                else:
                    with self._cond:
                        self._ahead = []
            else:
                if wanted:
                    self.loaded.emit(index, image)
