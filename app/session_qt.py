"""The one Qt adapter over :class:`tbha_core.session.Session`.

Widgets receive a :class:`SessionQt`, connect to its signals (one per concern) and change the
session only through its methods. It owns what a session needs at run time but does not
save: the open video, the start frame's detection (block candidates and colour models), the
undo stack, and the background tasks (detecting, tracking, re-tracking, reconstructing:
:mod:`app.session_tasks`).

Signals (no arguments unless shown):

    videoChanged, suitChanged, rangeChanged, labelsChanged, correctionsChanged,
    tracksChanged, pointsChanged, settingsChanged, pathChanged,
    frameChanged(int), dirtyChanged(bool), detectionChanged,
    taskStarted(name, label), taskProgress(name, done, total, stage),
    taskFinished(name, outcome), busyChanged(bool), retrackingChanged(bool),
    errorOccurred(exception, details)

For GUI-B's widgets: ``settings`` / ``set_settings(height=..., hfov_deg=...)`` edit the
session's settings (reconstruction re-runs by itself); ``request_reconstruction()`` runs
calibration and reconstruction now; ``points``, ``camera``, ``frame`` and ``frame_image(i)``
give what to draw; ``set_suit(suit)`` changes the suit profile (through the undo stack).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal
from PySide6.QtGui import QUndoStack

from app.session_tasks import SessionTasks
from app.workers import Task
from tbha_core.blocks import find_blocks
from tbha_core.colour import chroma, membership
from tbha_core.errors import TbhaError
from tbha_core.labelling import FirstFrame
from tbha_core.session import Session, SessionSettings, VideoRef, problem_starts, problems
from tbha_core.skeleton import JOINTS, N_JOINTS
from tbha_core.suit import Suit
from tbha_core.tracks import JointState, Tracks2D

log = logging.getLogger(__name__)

#: Frame cache of an opened video: about 120 frames of 1080p (scrubbing back is instant).
VIDEO_CACHE_MB = 768.0
#: A joint that moves more than this many block sides between two frames is a "problem".
JUMP_BLOCKS = 3.0


def _shape_of_3d(s: SessionSettings) -> tuple[Any, ...]:
    """The settings the 3D skeleton depends on (a change re-runs the reconstruction)."""
    return (s.height, s.focal_mm, s.sensor_mm, s.hfov_deg, s.calibration)


class SessionQt(SessionTasks, QObject):
    videoChanged = Signal()
    suitChanged = Signal()
    rangeChanged = Signal()
    labelsChanged = Signal()
    correctionsChanged = Signal()
    tracksChanged = Signal()
    pointsChanged = Signal()
    settingsChanged = Signal()
    pathChanged = Signal()
    frameChanged = Signal(int)
    dirtyChanged = Signal(bool)
    detectionChanged = Signal()
    taskStarted = Signal(str, str)
    taskProgress = Signal(str, int, int, str)
    taskFinished = Signal(str, str)
    busyChanged = Signal(bool)
    retrackingChanged = Signal(bool)
    errorOccurred = Signal(object, str)

    def __init__(
        self, session: Session | None = None, video: Any = None, parent: QObject | None = None
    ) -> None:
        super().__init__(parent)
        self.undo_stack = QUndoStack(self)
        self.chunk_frames = 50
        self.auto_reconstruct = True
        self._session: Session | None = None
        self._video: Any = None
        self._first: FirstFrame | None = None
        self._tasks: dict[str, Task] = {}
        self._orphans: set[Task] = set()  # tasks of a session no longer shown, winding down
        self._generation = 0
        self._retrack_queue: list[tuple[int, Any]] = []  # (frame, owner command)
        self._retrack_owner: Any = None
        self._pending: list[Any] = []  # commands waiting for the re-tracking to settle
        self._problem_cache: tuple[Any, np.ndarray, np.ndarray] | None = None
        self._recon_timer = QTimer(self, singleShot=True, interval=400)
        self._recon_timer.timeout.connect(self._start_reconstruction)
        self.set_session(session or Session(), video)

    # -- the session and its video ----------------------------------------------------------
    @property
    def session(self) -> Session:
        assert self._session is not None
        return self._session

    @property
    def video(self) -> Any:
        """The open video (``tbha_core.video.Video`` or any FrameSource), or None."""
        return self._video

    def set_session(self, session: Session, video: Any = None) -> None:
        """Work on another session (a file opened, a new clip): tasks stop, undo clears."""
        self.cancel_all()
        self._orphans.update(self._tasks.values())
        had_tasks = bool(self._tasks)
        self._tasks = {}
        self._generation += 1
        if had_tasks:
            self.busyChanged.emit(False)
        old = self._session
        if old is not None:
            for concern, slot in self._bridges:
                old.events.disconnect(concern, slot)
        self._session = session
        self._settings_seen = session.settings
        self._bridges = [
            ("video", self.videoChanged.emit),
            ("suit", self._on_suit),
            ("range", self._on_range),
            ("labels", self.labelsChanged.emit),
            ("corrections", self.correctionsChanged.emit),
            ("tracks", self._on_tracks),
            ("points", self.pointsChanged.emit),
            ("settings", self._on_settings),
            ("path", self.pathChanged.emit),
            ("frame", self._on_frame),
            ("dirty", self._on_dirty),
        ]
        for concern, slot in self._bridges:
            session.events.connect(concern, slot)
        if self._video is not None and self._video is not video:
            close = getattr(self._video, "close", None)
            if close is not None:
                close()
        self._video = video
        self._first = None
        self._problem_cache = None
        self._retrack_queue.clear()
        self._pending.clear()
        self.undo_stack.clear()
        for sig in (
            self.videoChanged,
            self.suitChanged,
            self.rangeChanged,
            self.labelsChanged,
            self.correctionsChanged,
            self.tracksChanged,
            self.pointsChanged,
            self.settingsChanged,
            self.pathChanged,
            self.detectionChanged,
        ):
            sig.emit()
        self.frameChanged.emit(session.frame)
        self.dirtyChanged.emit(session.is_dirty)
        if video is not None:
            self.detect()

    def open_video(self, path: str | Path) -> None:
        """Open a clip as a new, untitled session (raises VideoError if it cannot)."""
        from tbha_core.video import open_video

        video = open_video(path, cache_mb=VIDEO_CACHE_MB)
        session = Session(self.session.suit, self.session.settings)
        session.set_video(VideoRef.of(video))
        session.mark_clean()
        self.set_session(session, video)

    def use_video(self, video: Any) -> None:
        """Work on an already open video (a FrameSource) as a new, untitled session."""
        session = Session(self.session.suit, self.session.settings)
        session.set_video(VideoRef.of(video))
        session.mark_clean()
        self.set_session(session, video)

    def open_session(self, path: str | Path, video_path: str | Path | None = None) -> None:
        """Open a ``.tbha`` file as it was saved (raises SessionError / MissingVideoError)."""
        from tbha_core.video import open_video

        session, video = Session.load(
            path, video_path=video_path, opener=lambda p: open_video(p, cache_mb=VIDEO_CACHE_MB)
        )
        if video_path is not None:
            session.mark_dirty()  # the new video location is not saved yet
        self.set_session(session, video)

    def save(self, path: str | Path) -> None:
        self.session.save(path)
        self.undo_stack.setClean()

    def close(self) -> None:
        self.cancel_all()
        if self._video is not None and hasattr(self._video, "close"):
            self._video.close()
        self._video = None

    # -- reading ----------------------------------------------------------------------------
    @property
    def suit(self) -> Suit:
        return self.session.suit

    @property
    def settings(self) -> SessionSettings:
        return self.session.settings

    @property
    def tracks(self) -> Tracks2D | None:
        return self.session.tracks

    @property
    def points(self) -> Any:
        return self.session.points

    @property
    def camera(self) -> Any:
        return self.session.camera

    @property
    def frame(self) -> int:
        return self.session.frame

    @property
    def n_frames(self) -> int:
        return self.session.video.n_frames if self.session.video else 0

    @property
    def fps(self) -> float:
        return self.session.video.fps if self.session.video else 30.0

    @property
    def detection(self) -> FirstFrame | None:
        """The start frame's detection (candidates, colour models), once it has run."""
        return self._first

    @property
    def block_size(self) -> float:
        if self._first is not None:
            return float(self._first.block_size)
        h = self.session.video.height if self.session.video else 720
        return 10.0 * h / 720.0

    def frame_image(self, index: int) -> np.ndarray:
        """Frame ``index`` as BGR uint8 (from the video's cache when it is there)."""
        if self._video is None:
            raise TbhaError("no video is open; use File ▸ Open")
        return self._video.frame(index)

    def positions(self, frame: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(xy (16, 2), state (16,)) to draw on ``frame``: the labels on the start frame
        before tracking, the tracks where they exist, else None."""
        s = self.session
        t = s.tracks
        if t is not None:
            r = int(np.searchsorted(t.frames, frame))
            if r < t.n_frames and t.frames[r] == frame:
                return np.array(t.xy[r]), np.array(t.state[r])
        if frame == s.start and s.labels is not None:
            lab = np.array(s.labels)
            st = np.where(np.all(np.isfinite(lab), axis=1), JointState.TRACKED, JointState.MISSING)
            return lab, st.astype(np.uint8)
        return None

    def confidence(self, frame: int) -> np.ndarray | None:
        t = self.session.tracks
        if t is None:
            return None
        r = int(np.searchsorted(t.frames, frame))
        if r < t.n_frames and t.frames[r] == frame:
            return np.array(t.confidence[r])
        return None

    def is_labelling(self, frame: int | None = None) -> bool:
        """True where a drag edits the start frame's labels (not yet tracked)."""
        frame = self.frame if frame is None else frame
        return frame == self.session.start and self.session.tracks is None

    def problems(self) -> tuple[np.ndarray, np.ndarray]:
        """((F, 16) bool problem joints, row indices where problems start) of the tracks."""
        t = self.session.tracks
        if t is None:
            return np.zeros((0, N_JOINTS), bool), np.zeros(0, int)
        c = self._problem_cache
        if c is None or c[0] is not t:
            bad = problems(t, self.settings.tracker.low_confidence, JUMP_BLOCKS * self.block_size)
            c = (t, bad, problem_starts(bad))
            self._problem_cache = c
        return c[1], c[2]

    def next_problem(self, after: int, backwards: bool = False) -> tuple[int, list[str]] | None:
        """The next frame (after/before ``after``) where a joint becomes a problem, with the
        names of the joints in trouble there; None if there is none."""
        t = self.session.tracks
        if t is None:
            return None
        bad, starts = self.problems()
        frames = t.frames[starts]
        if backwards:
            idx = np.flatnonzero(frames < after)
            if not idx.size:
                return None
            k = idx[-1]
        else:
            idx = np.flatnonzero(frames > after)
            if not idx.size:
                return None
            k = idx[0]
        row = starts[k]
        return int(t.frames[row]), [JOINTS[j] for j in np.flatnonzero(bad[row])]

    # -- changing: plain ----------------------------------------------------------------------
    def set_frame(self, frame: int) -> None:
        self.session.set_frame(frame)

    def set_settings(self, **changes: Any) -> None:
        """Change settings (validated; raises InputError). Reconstruction re-runs if needed."""
        self.session.set_settings(**changes)

    def set_suit(self, suit: Suit) -> None:
        from app.undo import SuitCommand

        if suit != self.session.suit:
            self.undo_stack.push(SuitCommand(self, suit))

    def set_start_frame(self, frame: int) -> None:
        """Label and track from ``frame``: the labels are detected there again, and the
        tracks and 3D result (made from the old start) are dropped; corrections stay."""
        s = self.session
        self.cancel_all()
        self.undo_stack.clear()
        if s.tracks is not None:
            s.set_tracks(None)
        if s.points is not None:
            s.set_points(None)
        s.set_range(int(frame), s.end if s.end < self.n_frames else None)
        s.set_labels(None)

    # -- labels and corrections (undoable) ---------------------------------------------------
    def move_label(self, joint: int, xy: tuple[float, float] | None) -> None:
        from app.undo import LabelsCommand

        labels = self._labels_array()
        labels[joint] = (np.nan, np.nan) if xy is None else xy
        name = JOINTS[joint]
        text = f"Hide {name}" if xy is None else f"Move label {name}"
        self.undo_stack.push(LabelsCommand(self, labels, text))

    def swap_labels(self, a: int, b: int) -> None:
        from app.undo import LabelsCommand

        labels = self._labels_array()
        labels[[a, b]] = labels[[b, a]]
        self.undo_stack.push(LabelsCommand(self, labels, f"Swap {JOINTS[a]} and {JOINTS[b]}"))

    def relabel(self, j: int, k: int) -> None:
        """The block labelled ``j`` is really ``k``: k takes it, j becomes not visible (or
        takes k's block if k had one: a swap)."""
        from app.undo import LabelsCommand

        labels = self._labels_array()
        if np.all(np.isfinite(labels[k])):
            self.swap_labels(j, k)
            return
        labels[k], labels[j] = labels[j], (np.nan, np.nan)
        self.undo_stack.push(LabelsCommand(self, labels, f"Label {JOINTS[k]}"))

    def redetect_labels(self) -> None:
        from app.undo import LabelsCommand

        if self._first is not None:
            self.undo_stack.push(LabelsCommand(self, np.array(self._first.xy), "Detect labels"))

    def _labels_array(self) -> np.ndarray:
        lab = self.session.labels
        return np.full((N_JOINTS, 2), np.nan) if lab is None else np.array(lab)

    def correct(self, frame: int, fixes: Mapping[int, tuple[float, float]], text: str = "") -> None:
        """The user put joints where they are on ``frame``: an undoable correction, then
        re-tracking from there. While another re-tracking runs it waits its turn."""
        from app.undo import CorrectionCommand

        if not text:
            names = ", ".join(JOINTS[j] for j in fixes)
            text = f"Correct {names} on frame {frame}"
        cmd = CorrectionCommand(self, int(frame), dict(fixes), text)
        if self.retracking or "track" in self._tasks:
            self._pending.append(cmd)
            self._sync_waiting()
            self.retrackingChanged.emit(True)
        else:
            self.undo_stack.push(cmd)

    def uncorrect(self, frame: int, joint: int) -> None:
        """Remove the user's correction of ``joint`` on ``frame`` (undoable)."""
        from app.undo import RemoveCorrectionCommand

        if self.session.correction(frame, joint) is None:
            return
        cmd = RemoveCorrectionCommand(self, int(frame), int(joint))
        if self.retracking or "track" in self._tasks:
            self._pending.append(cmd)
            self._sync_waiting()
        else:
            self.undo_stack.push(cmd)

    def _sync_waiting(self) -> None:
        """Give the session the corrections held back (so saving and the autosave keep the
        user's work before the re-tracking lets them in)."""
        if self._session is None:
            return
        edits: list[tuple[int, int, tuple[float, float] | None]] = []
        for cmd in self._pending:
            if hasattr(cmd, "joint"):  # RemoveCorrectionCommand
                edits.append((int(cmd.frame), int(cmd.joint), None))
            else:
                edits.extend((int(cmd.frame), int(j), xy) for j, xy in cmd.fixes.items())
        self._session.set_waiting_corrections(edits)

    def pending_fixes(self, frame: int) -> dict[int, tuple[float, float]]:
        """Corrections on ``frame`` the user made that wait for re-tracking to settle."""
        out: dict[int, tuple[float, float]] = {}
        for cmd in self._pending:
            if getattr(cmd, "frame", None) == frame:
                out.update(getattr(cmd, "fixes", {}))
        return out

    # -- snapping a dropped joint onto its block ---------------------------------------------
    def snap(self, frame: int, joint: int, xy: tuple[float, float]) -> tuple[float, float]:
        """The centre of the block of ``joint``'s colour nearest ``xy`` on ``frame`` (within
        1.5 block sides), or ``xy`` itself if there is none."""
        ff = self._first
        if ff is None or self._video is None:
            return xy
        colour = self.suit.joints[JOINTS[joint]]
        model = ff.models.get(colour)
        if model is None:
            return xy
        image = self.frame_image(frame)
        h, w = image.shape[:2]
        r = int(np.ceil(2.5 * ff.block_size)) + 2
        x0, y0 = max(0, int(xy[0]) - r), max(0, int(xy[1]) - r)
        x1, y1 = min(w, int(xy[0]) + r + 1), min(h, int(xy[1]) + r + 1)
        if x1 - x0 < 3 or y1 - y0 < 3:
            return xy
        weights = membership(model, chroma(image[y0:y1, x0:x1], ff.gains), ff.white_level)
        blocks = find_blocks(weights, model.min_t, offset=(x0, y0), min_pixels=4)
        best, best_d = None, 1.5 * ff.block_size
        for b in blocks:
            d = float(np.hypot(b.centre[0] - xy[0], b.centre[1] - xy[1]))
            if d <= best_d and 0.3 * ff.block_size <= b.size <= 3.0 * ff.block_size:
                best, best_d = b.centre, d
        return (float(best[0]), float(best[1])) if best is not None else xy

    # -- session events to signals ----------------------------------------------------------
    def _on_frame(self) -> None:
        self.frameChanged.emit(self.session.frame)

    def _on_dirty(self) -> None:
        self.dirtyChanged.emit(self.session.is_dirty)

    def _on_tracks(self) -> None:
        self._problem_cache = None
        self.tracksChanged.emit()

    def _on_settings(self) -> None:
        old, new = self._settings_seen, self.session.settings
        self._settings_seen = new
        self._problem_cache = None
        self.settingsChanged.emit()
        if old.tracker.tolerance != new.tracker.tolerance and self._video is not None:
            self.detect()  # the colour models changed: find the blocks again
        if (
            _shape_of_3d(old) != _shape_of_3d(new)
            and self.auto_reconstruct
            and self.session.tracks is not None
        ):
            self.request_reconstruction()

    def _on_suit(self) -> None:
        self.suitChanged.emit()
        if self._video is not None:
            self.detect()

    def _on_range(self) -> None:
        self.rangeChanged.emit()
        self._first = None
        self.detectionChanged.emit()
        if self._video is not None:
            self.detect()
