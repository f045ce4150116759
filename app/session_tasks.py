"""The session adapter's background work: finding the start frame's blocks, tracking,
re-tracking after a correction, and building the 3D skeleton, each a :class:`Task` on the
worker thread, one of each kind at a time, reported through the adapter's task signals.

:class:`SessionTasks` is a part of :class:`app.session_qt.SessionQt` (its first base): the
signals and the state it uses are the adapter's, named below (and its ``_sync_waiting``,
which gives the session the corrections waiting for a re-tracking).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from PySide6.QtCore import QTimer

from app.workers import Task, reconstruct_points, reconstruction_available, track_in_chunks
from tbha_core.errors import TbhaError
from tbha_core.labelling import FirstFrame
from tbha_core.tracking import first_frame, retrack
from tbha_core.tracks import Tracks2D

if TYPE_CHECKING:
    from PySide6.QtGui import QUndoStack

    from tbha_core.session import Session, SessionSettings
    from tbha_core.suit import Suit


class SessionTasks:
    """Detecting, tracking, re-tracking, reconstructing; mixed into the session adapter."""

    # the adapter's, set in its __init__ (the signals are its class attributes)
    taskStarted: Any
    taskProgress: Any
    taskFinished: Any
    busyChanged: Any
    retrackingChanged: Any
    errorOccurred: Any
    detectionChanged: Any
    session: Session
    settings: SessionSettings
    suit: Suit
    undo_stack: QUndoStack
    chunk_frames: int
    auto_reconstruct: bool
    _video: Any
    _first: FirstFrame | None
    _tasks: dict[str, Task]
    _orphans: set[Task]  # tasks of a session no longer shown, winding down
    _generation: int
    _retrack_queue: list[tuple[int, Any]]  # (frame, owner command)
    _retrack_owner: Any
    _pending: list[Any]  # commands waiting for the re-tracking to settle
    _problem_cache: Any
    _recon_timer: QTimer

    # -- tasks ------------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        return bool(self._tasks)

    @property
    def settled(self) -> bool:
        """Nothing runs, waits to run, or waits to be applied."""
        return not self._tasks and not self._retrack_queue and not self._pending

    @property
    def retracking(self) -> bool:
        return "retrack" in self._tasks or bool(self._retrack_queue)

    def task(self, name: str) -> Task | None:
        return self._tasks.get(name)

    def _run(self, task: Task) -> Task:
        was_busy = self.busy
        self._tasks[task.name] = task
        task.progress.connect(lambda d, t, s, n=task.name: self.taskProgress.emit(n, d, t, s))
        task.finished.connect(lambda: self._task_done(task))
        self.taskStarted.emit(task.name, task.label)
        if not was_busy:
            self.busyChanged.emit(True)
        task.start()
        return task

    def _task_done(self, task: Task) -> None:
        if task in self._orphans:  # its session is gone: nothing to report
            self._orphans.discard(task)
            return
        if self._tasks.get(task.name) is task:
            del self._tasks[task.name]
        self.taskFinished.emit(task.name, task.outcome)
        if task.outcome == "failed" and task.exception is not None:
            self.errorOccurred.emit(task.exception, task.error_details)
        if not self.busy:
            self.busyChanged.emit(False)
        if task.name in ("retrack", "track"):
            self._next_retrack()

    def _task(self, name: str, label: str, fn: Any) -> Task:
        task = Task(name, label, fn, self)
        task.generation = self._generation
        return task

    def _when_current(self, task: Task, fn: Any) -> Any:
        """``fn``, called only while ``task``'s session is still the one shown."""
        return lambda *args: fn(*args) if task.generation == self._generation else None

    def cancel(self, name: str) -> None:
        t = self._tasks.get(name)
        if t is not None:
            t.cancel()

    def cancel_all(self) -> None:
        self._retrack_queue.clear()
        self._pending.clear()
        self._sync_waiting()
        for t in list(self._tasks.values()):
            t.cancel()

    def wait_idle(self, timeout_ms: int = 30000) -> bool:
        """Process events until no task runs (for scripts and the self-test)."""
        from PySide6.QtCore import QCoreApplication, QDeadlineTimer, QEventLoop

        deadline = QDeadlineTimer(timeout_ms)
        while (
            self.busy
            or self._orphans
            or self._retrack_queue
            or self._pending
            or self._recon_timer.isActive()
        ):
            if deadline.hasExpired():
                return False
            QCoreApplication.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, 20)
        return True

    # detection ------------------------------------------------------------------------------
    def detect(self) -> Task | None:
        """Find and label the blocks on the start frame in the background."""
        if self._video is None:
            return None
        video, suit, start = self._video, self.suit, self.session.start
        options = self.settings.tracker
        task = self._task(
            "detect",
            f"Finding the blocks on frame {start}",
            lambda t: first_frame(video, suit, start, options),
        )

        def done(ff: FirstFrame) -> None:
            if self._video is not video or self.session.start != start:
                return
            previous, self._first = self._first, ff
            self._problem_cache = None
            labels = self.session.labels
            untouched = (
                previous is not None
                and labels is not None
                and np.array_equal(labels, previous.xy, equal_nan=True)
            )
            if labels is None or (untouched and self.session.tracks is None):
                was_dirty = self.session.is_dirty
                self.session.set_labels(ff.xy)
                if not was_dirty:  # found by the program, not a change the user made
                    self.session.mark_clean()
            self.detectionChanged.emit()

        task.succeeded.connect(self._when_current(task, done))
        old = self._tasks.get("detect")
        if old is not None:
            old.cancel()
            old.finished.connect(lambda: self._run(task))
            return task
        return self._run(task)

    # tracking -------------------------------------------------------------------------------
    def start_tracking(self) -> Task | None:
        """Track the whole range from the start frame's labels, filling the timeline in."""
        s = self.session
        if self._video is None:
            raise TbhaError("open a video first (File ▸ Open)")
        if "track" in self._tasks:
            return self._tasks["track"]
        if s.labels is None or not np.any(np.all(np.isfinite(s.labels), axis=1)):
            raise TbhaError(
                f"no joint is labelled on the start frame {s.start}; wait for the "
                "blocks to be found or label them by right-clicking a block"
            )
        self._retrack_queue.clear()
        self.cancel("retrack")
        video, suit, ff0 = self._video, s.suit, self._first
        start, stop = s.start, s.end
        labels = np.array(s.labels)
        corrections = {f: dict(r) for f, r in s.corrections.items()}
        options, chunk = s.settings.tracker, self.chunk_frames

        def work(task: Task) -> Tracks2D:
            ff = (
                ff0
                if ff0 is not None and ff0.frame == start
                else first_frame(video, suit, start, options)
            )
            return track_in_chunks(
                video,
                suit,
                ff.with_labels(labels),
                start=start,
                stop=stop,
                corrections=corrections,
                options=options,
                chunk=chunk,
                progress=task.report,
                cancel=task.token,
                publish=task.publish,
            )

        task = self._task("track", f"Tracking frames {start}–{stop - 1}", work)
        task.partial.connect(self._when_current(task, lambda tr: self._tracked(task, tr)))
        task.succeeded.connect(
            self._when_current(task, lambda tr: self._tracked(task, tr, final=True))
        )
        task.cancelled.connect(
            self._when_current(
                task, lambda tr: tr is not None and self._tracked(task, tr, final=True)
            )
        )
        self.undo_stack.clear()  # corrections made before are kept; their undo is not
        return self._run(task)

    def _tracked(self, task: Task, tracks: Tracks2D, final: bool = False) -> None:
        if self._tasks.get("track") is not task:
            return
        self.session.set_tracks(tracks)
        if final and self.auto_reconstruct:
            self.request_reconstruction()

    # re-tracking ----------------------------------------------------------------------------
    def queue_retrack(self, frame: int, owner: Any = None) -> None:
        """Re-track from ``frame`` forward (after a correction) when the worker is free.

        A 3D build in progress is stopped: its tracks are out of date, and the re-tracking
        should have the processor; it runs again when the tracks have settled."""
        self._retrack_queue.append((int(frame), owner))
        self._recon_timer.stop()
        self.cancel("reconstruct")
        self.retrackingChanged.emit(True)
        self._next_retrack()

    def drop_retracks(self, owner: Any) -> None:
        """Forget queued or running re-tracking for ``owner`` (its command was undone)."""
        self._retrack_queue = [(f, o) for f, o in self._retrack_queue if o is not owner]
        t = self._tasks.get("retrack")
        if t is not None and self._retrack_owner is owner:
            t.cancel()

    def _next_retrack(self) -> None:
        if "retrack" in self._tasks or "track" in self._tasks:
            return
        if not self._retrack_queue:
            if self._pending:
                cmd = self._pending.pop(0)
                self.undo_stack.push(cmd)  # may queue a retrack and come back here
                self._sync_waiting()  # after the push: the session holds it all along
                if not self._retrack_queue and self._pending:
                    QTimer.singleShot(0, self._next_retrack)
                return
            self.retrackingChanged.emit(False)
            if self.auto_reconstruct and (
                self.session.points_stale
                or (self.session.points is None and self.session.tracks is not None)
            ):
                self.request_reconstruction()
            return
        self._retrack_queue.sort(key=lambda fo: fo[0])
        frame, owner = self._retrack_queue.pop(0)
        s = self.session
        base = s.tracks
        if base is None or self._video is None or frame not in base.frames:
            QTimer.singleShot(0, self._next_retrack)
            return
        video, suit, options = self._video, s.suit, s.settings.tracker
        corrections = {f: dict(r) for f, r in s.corrections.items()}
        first = self._first  # the start frame's detection: models, white, block sizes
        task = self._task(
            "retrack",
            f"Re-tracking from frame {frame}",
            lambda t: retrack(
                video,
                suit,
                base,
                frame,
                corrections,
                first=first,
                options=options,
                progress=t.report,
                cancel=t.token,
            ),
        )

        def done(result: Tracks2D) -> None:
            if self.session.tracks is base:
                self.session.set_tracks(result)
                if owner is not None:
                    owner.retracked(base, result)
            else:  # the tracks changed meanwhile: do it again on the new ones
                self._retrack_queue.append((frame, owner))

        task.succeeded.connect(self._when_current(task, done))
        self._retrack_owner = owner
        self._run(task)

    # reconstruction -------------------------------------------------------------------------
    def request_reconstruction(self) -> None:
        """Calibrate and reconstruct in the background (soon; repeated calls coalesce)."""
        if self.session.tracks is None or not reconstruction_available():
            return
        self._recon_timer.start()

    def _start_reconstruction(self) -> None:
        s = self.session
        if s.tracks is None:
            return
        if "reconstruct" in self._tasks:
            self._tasks["reconstruct"].cancel()
            self._recon_timer.start()
            return
        if self.retracking or "track" in self._tasks:
            return  # runs when they are done (_next_retrack / _tracked)
        tracks, settings = s.tracks, s.settings
        video = s.video.path if s.video is not None else None
        task = self._task(
            "reconstruct",
            "Building the 3D skeleton",
            lambda t: reconstruct_points(tracks, settings, video=video, progress=t.report,
                                         cancel=t.token),
        )

        def done(result: tuple[Any, Any]) -> None:
            points, camera = result
            self.session.set_points(points, camera, tracks=tracks)
            if self.session.points_stale and self.auto_reconstruct:
                self.request_reconstruction()

        task.succeeded.connect(self._when_current(task, done))
        self._run(task)
