"""The main window: the video in the centre, the timeline below, colours and 3D at the right,
and the steps of the work in order on the toolbar (Open → Colours → Labels → Track → Review →
Export).

The window holds no state of its own beyond the layout: everything the user works on is in
the session (through :class:`SessionQt`). It autosaves a recovery copy after every
correction and every 30 s of unsaved work, and offers it back on the next start.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
from pathlib import Path
from typing import Any

import numpy as np
from PySide6.QtCore import QByteArray, QSettings, QStandardPaths, Qt, QTimer, QUrl, Signal
from PySide6.QtGui import (
    QCloseEvent,
    QDesktopServices,
    QGuiApplication,
)
from PySide6.QtWidgets import (
    QDockWidget,
    QLabel,
    QMainWindow,
    QMessageBox,
    QUndoView,
    QWidget,
)

from app.commands import build_commands
from app.errors import setup_logging, show_error
from app.session_qt import SessionQt
from app.timeline import Timeline
from app.video_view import VideoPanel
from app.window_files import SessionFiles
from tbha_core._version import __version__
from tbha_core.errors import TbhaError, log_folder
from tbha_core.skeleton import JOINTS

log = logging.getLogger(__name__)

AUTOSAVE_MS = 30_000
LAYOUT_VERSION = 1


def data_location() -> Path:
    """Where recovery copies go (QStandardPaths AppDataLocation)."""
    return Path(QStandardPaths.writableLocation(QStandardPaths.StandardLocation.AppDataLocation))


def log_location() -> Path:
    """Where the log file goes: the platform's usual place, shared with the command line
    (``tbha_core.errors.log_folder``: ~/.local/state/tbha, ~/Library/Logs/TBHA,
    %LOCALAPPDATA%\\TBHA\\Logs); under the data folder while Qt's test mode is on."""
    if QStandardPaths.isTestModeEnabled():
        return data_location() / "logs"
    return log_folder()


def _optional(module: str, name: str) -> Any:
    """A class from another engineer's module, or None if it is not there yet."""
    if importlib.util.find_spec(module) is None:
        return None
    try:
        return getattr(importlib.import_module(module), name)
    except Exception:  # their module failed to import: the placeholder says so
        log.exception("cannot load %s.%s", module, name)
        return None


def _placeholder(text: str) -> QLabel:
    label = QLabel(text)
    label.setAlignment(Qt.AlignmentFlag.AlignCenter)
    label.setWordWrap(True)
    label.setMinimumSize(220, 160)
    label.setStyleSheet("color: palette(mid); font-size: 13px")
    return label


class MainWindow(SessionFiles, QMainWindow):
    recoveryWritten = Signal(str)

    def __init__(
        self,
        sq: SessionQt | None = None,
        *,
        settings: QSettings | None = None,
        data_dir: str | Path | None = None,
        parent: QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.sq = sq or SessionQt(parent=self)
        self.qsettings = settings or QSettings()
        self.data_dir = Path(data_dir) if data_dir is not None else data_location()
        self.recovery_dir = self.data_dir / "recovery"
        self.log_path = setup_logging(
            self.data_dir / "logs" if data_dir is not None else log_location()
        )
        self._relocate: Path | None = None  # a session whose video is missing
        self._autosaved_revision = -1
        self._recovery_file: Path | None = None
        self.setObjectName("MainWindow")
        self.setAcceptDrops(True)
        self.setDockOptions(
            QMainWindow.DockOption.AllowTabbedDocks | QMainWindow.DockOption.AnimatedDocks
        )
        self.resize(1440, 900)

        self.panel = VideoPanel(self.sq)
        self.view = self.panel.view
        self.setCentralWidget(self.panel)
        self.timeline = Timeline(self.sq)
        self._build_docks()
        build_commands(self)
        self._default_state = self.saveState(LAYOUT_VERSION)

        sq_ = self.sq
        sq_.dirtyChanged.connect(self._update_title)
        sq_.pathChanged.connect(self._update_title)
        sq_.videoChanged.connect(self._on_video)
        sq_.tracksChanged.connect(self._update_actions)
        sq_.pointsChanged.connect(self._update_actions)
        sq_.labelsChanged.connect(self._update_actions)
        sq_.frameChanged.connect(self._on_frame)
        sq_.detectionChanged.connect(self._on_detection)
        sq_.taskStarted.connect(self._task_started)
        sq_.taskProgress.connect(self._task_progress)
        sq_.taskFinished.connect(self._task_finished)
        sq_.errorOccurred.connect(
            lambda exc, details: self.error(exc, "The work in the background failed", details)
        )
        sq_.correctionsChanged.connect(self._autosave_soon)
        sq_.labelsChanged.connect(self._autosave_soon)
        sq_.undo_stack.canUndoChanged.connect(self._update_actions)
        self.view.message.connect(lambda text: self.statusBar().showMessage(text, 6000))
        self._autosave_timer = QTimer(self, interval=AUTOSAVE_MS)
        self._autosave_timer.timeout.connect(self.autosave)
        self._autosave_timer.start()
        self._autosave_soon_timer = QTimer(self, singleShot=True, interval=300)
        self._autosave_soon_timer.timeout.connect(self.autosave)
        self._restore_layout()
        self._on_video()
        self._update_title()
        self.view.setFocus()

    # -- construction ------------------------------------------------------------------------
    def _dock(self, title: str, name: str, widget: QWidget, area: Qt.DockWidgetArea) -> QDockWidget:
        dock = QDockWidget(title, self)
        dock.setObjectName(name)
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    def _build_docks(self) -> None:
        self.timeline_dock = self._dock(
            "Timeline", "timelineDock", self.timeline, Qt.DockWidgetArea.BottomDockWidgetArea
        )
        self.timeline_dock.setFeatures(
            QDockWidget.DockWidgetFeature.DockWidgetMovable
            | QDockWidget.DockWidgetFeature.DockWidgetFloatable
        )
        self.colour_panel: Any = None
        ColourPanel = _optional("app.colour_panel", "ColourPanel")
        if ColourPanel is not None:
            self.colour_panel = ColourPanel(self.sq)
            colour_widget: QWidget = self.colour_panel
            self.view.attach_colour_panel(self.colour_panel)
        else:
            colour_widget = _placeholder("Colour picker loading")
        self.colour_dock = self._dock(
            "Colours", "colourDock", colour_widget, Qt.DockWidgetArea.RightDockWidgetArea
        )
        self.view3d: Any = None
        View3D = _optional("app.view3d", "View3D")
        if QGuiApplication.platformName() in ("offscreen", "minimal"):
            preview: QWidget = _placeholder("3D preview unavailable: this display has no OpenGL")
        elif View3D is not None:
            self.view3d = View3D(self.sq)
            preview = self.view3d
        else:
            preview = _placeholder("3D preview loading")
        self.preview_dock = self._dock(
            "3D preview", "previewDock", preview, Qt.DockWidgetArea.RightDockWidgetArea
        )
        self.tabifyDockWidget(self.colour_dock, self.preview_dock)
        self.preview_dock.raise_()
        self.history = QUndoView(self.sq.undo_stack)
        self.history.setEmptyLabel("Opened")
        self.history_dock = self._dock(
            "History", "historyDock", self.history, Qt.DockWidgetArea.RightDockWidgetArea
        )
        self.history_dock.hide()
        self.resizeDocks([self.preview_dock], [460], Qt.Orientation.Horizontal)
        self.resizeDocks([self.timeline_dock], [300], Qt.Orientation.Vertical)
        self.colour_dock.visibilityChanged.connect(self.view.set_mask_visible)

    # -- layout ----------------------------------------------------------------------------
    def _restore_layout(self) -> None:
        geom = self.qsettings.value("window/geometry")
        state = self.qsettings.value("window/state")
        if isinstance(geom, QByteArray):
            self.restoreGeometry(geom)
        if isinstance(state, QByteArray):
            self.restoreState(state, LAYOUT_VERSION)

    def save_layout(self) -> None:
        self.qsettings.setValue("window/geometry", self.saveGeometry())
        self.qsettings.setValue("window/state", self.saveState(LAYOUT_VERSION))
        self.qsettings.sync()

    def reset_layout(self) -> None:
        self.restoreState(self._default_state, LAYOUT_VERSION)
        for dock in (self.timeline_dock, self.colour_dock, self.preview_dock):
            dock.show()
        self.preview_dock.raise_()

    # -- the steps -------------------------------------------------------------------------
    def show_colours(self) -> None:
        self.colour_dock.show()
        self.colour_dock.raise_()

    def show_labels(self) -> None:
        start = self.sq.session.start
        self.sq.set_frame(start)
        self.panel.names.setChecked(True)
        if self.view.shown_frame == start:
            self.view.fit_actor()
        else:

            def zoom(frame: int) -> None:
                if frame == start:
                    self.view.frameShown.disconnect(zoom)
                    self.view.fit_actor()

            self.view.frameShown.connect(zoom)
        self.statusBar().showMessage(
            "Drag a wrong label onto its block; drop it on another "
            "joint to swap the two; right-click a block to name it",
            10000,
        )

    def start_here(self) -> None:
        frame = self.sq.frame
        if self.sq.tracks is not None:
            box = QMessageBox(
                QMessageBox.Icon.Question,
                "TBHA",
                f"Label and track again from frame {frame}?",
                QMessageBox.StandardButton.Ok | QMessageBox.StandardButton.Cancel,
                self,
            )
            box.setObjectName("startHereDialog")
            box.setInformativeText(
                "The tracks and the 3D skeleton are discarded (this cannot "
                "be undone); your corrections are kept and used again."
            )
            if box.exec() != QMessageBox.StandardButton.Ok:
                return
        self.sq.set_start_frame(frame)
        self.show_labels()

    def track(self) -> None:
        if self.sq.video is None:
            raise TbhaError("open a video first (File ▸ Open)")
        self.sq.start_tracking()

    def cancel(self) -> None:
        for name in ("track", "reconstruct", "retrack", "detect"):
            self.sq.cancel(name)

    def rebuild_3d(self) -> None:
        from app.workers import reconstruction_available

        if not reconstruction_available():
            raise TbhaError("3D reconstruction is not in this build of TBHA yet")
        if self.sq.tracks is None:
            raise TbhaError("track the clip first (Track)")
        self.sq.request_reconstruction()

    def review(self) -> None:
        if self.sq.tracks is None:
            raise TbhaError("track the clip first (Track)")
        self.preview_dock.show()
        self.preview_dock.raise_()
        if not self.goto_problem(False, wrap=True):
            self.statusBar().showMessage(
                "No problems found: every joint is tracked with confidence in every frame", 8000
            )

    def export(self) -> None:
        ExportDialog = _optional("app.export_dialog", "ExportDialog")
        if ExportDialog is None:
            raise TbhaError("BVH export is not in this build yet")
        if self.sq.points is None:
            raise TbhaError(
                "there is no 3D skeleton to export yet: track the clip, then wait "
                "for the 3D build (or Track ▸ Rebuild 3D)"
            )
        dialog = ExportDialog(self.sq, self)
        dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        dialog.exported.connect(lambda path, msg: self.statusBar().showMessage(msg, 10000))
        self.export_dialog = dialog
        dialog.open()

    def step(self, delta: int) -> None:
        if self.sq.n_frames:
            self.timeline.set_playing(False)
            self.sq.set_frame(self.sq.frame + delta)

    def goto_problem(self, backwards: bool, wrap: bool = False) -> bool:
        found = self.sq.next_problem(self.sq.frame, backwards=backwards)
        if found is None and wrap:
            found = self.sq.next_problem(-1 if not backwards else self.sq.n_frames, backwards)
        if found is None:
            self.statusBar().showMessage(
                "No more problems " + ("before" if backwards else "after") + " this frame", 5000
            )
            return False
        frame, joints = found
        self.timeline.set_playing(False)
        self.sq.set_frame(frame)
        if joints:
            self.view.select(JOINTS.index(joints[0]))
        self.statusBar().showMessage(f"Frame {frame}: check " + ", ".join(joints), 8000)
        return True

    def about(self) -> None:
        import pyqtgraph
        from PySide6 import __version__ as pyside_version

        QMessageBox.about(
            self,
            "About TBHA",
            f"<h3>TBHA {__version__}</h3>"
            "<p>Tight-clothing based human animation: a video of an actor in a marker suit "
            "to a 3D skeleton and BVH.</p>"
            f"<p>PySide6 {pyside_version}, pyqtgraph {pyqtgraph.__version__}</p>"
            f"<p>Log file: {self.log_path}</p>",
        )

    def show_log(self) -> None:
        """Help ▸ Open Log Folder: the folder in the desktop's file manager."""
        folder = self.log_path.parent
        folder.mkdir(parents=True, exist_ok=True)
        if not QDesktopServices.openUrl(QUrl.fromLocalFile(str(folder))):
            raise TbhaError(f"no file manager could open the log folder; it is {folder}")

    def error(self, exc: BaseException, context: str = "", details: str = "") -> None:
        box = show_error(self, exc, context, details)
        self.last_error = box

    # -- keeping the window up to date -------------------------------------------------------
    def _on_video(self) -> None:
        self._update_title()
        self._update_actions()
        self._on_frame(self.sq.frame)

    def _on_detection(self) -> None:
        """Say at once when the start frame shows no block at all (dark clip, no actor)."""
        ff, video = self.sq.detection, self.sq.session.video
        if ff is None or video is None or np.isfinite(ff.xy).any():
            return
        from tbha_core.pipeline import nothing_found

        hint = "Colours: pick each colour on its block"
        text = str(
            nothing_found(
                video.path.name, self.sq.frame_image(ff.frame), f"on frame {ff.frame}", hint
            )
        )
        self.statusBar().showMessage(text, 20000)

    def _on_frame(self, frame: int) -> None:
        n = self.sq.n_frames
        self.frame_label.setText(f"frame {frame} / {n - 1}" if n else "no video")

    def _update_title(self) -> None:
        s = self.sq.session
        name = s.path.name if s.path else (s.video.path.name if s.video else "")
        self.setWindowTitle(f"{name}[*] — TBHA" if name else "TBHA")
        self.setWindowModified(s.is_dirty and s.video is not None)

    def _update_actions(self) -> None:
        has_video = self.sq.video is not None
        tracks = self.sq.tracks is not None
        running = self.sq.task("track") is not None
        for a in (
            self.save_action,
            self.save_as_action,
            self.colours_action,
            self.labels_action,
            self.detect_action,
            self.start_here_action,
            self.play_action,
        ):
            a.setEnabled(has_video)
        self.track_action.setEnabled(has_video and not running)
        self.cancel_action.setEnabled(self.sq.busy)
        for a in (
            self.review_action,
            self.next_problem_action,
            self.prev_problem_action,
            self.reconstruct_action,
        ):
            a.setEnabled(tracks)
        if importlib.util.find_spec("app.export_dialog") is None:
            self.export_action.setEnabled(False)
            self.export_action.setToolTip(
                "BVH export arrives with the export dialog; it is not in this build yet"
            )
        else:
            self.export_action.setEnabled(self.sq.points is not None)
            self.export_action.setToolTip(
                "Write the 3D animation as a BVH file (Ctrl+E)"
                if self.sq.points is not None
                else "Export needs the 3D skeleton: track the clip first"
            )

    def _task_started(self, name: str, label: str) -> None:
        self.task_label.setText(label + "…")
        self.progress.setRange(0, 0)
        for w in (self.task_label, self.progress):
            w.show()
        self.cancel_button.setVisible(name in ("track", "reconstruct"))
        self._update_actions()

    def _task_progress(self, name: str, done: int, total: int, stage: str) -> None:
        if total > 0:
            self.progress.setRange(0, total)
            self.progress.setValue(done)
            self.progress.setFormat(f"{stage} %v/%m")

    def _task_finished(self, name: str, outcome: str) -> None:
        if not self.sq.busy:
            for w in (self.task_label, self.progress, self.cancel_button):
                w.hide()
        if name == "track":
            t = self.sq.tracks
            n = t.n_frames if t is not None else 0
            text = {
                "succeeded": f"Tracked {n} frames",
                "cancelled": f"Tracking cancelled: kept the {n} frames tracked so far",
                "failed": "Tracking failed",
            }.get(outcome, "")
            self.statusBar().showMessage(text, 8000)
            self.autosave()
        elif name == "retrack" and outcome == "succeeded":
            self._autosave_soon()
        self._update_actions()

    # -- closing ---------------------------------------------------------------------------
    def closeEvent(self, ev: QCloseEvent) -> None:
        if not self.maybe_save():
            ev.ignore()
            return
        self.timeline.set_playing(False)
        self.sq.cancel_all()
        self.sq.wait_idle(5000)
        self.save_layout()
        if not self.sq.session.is_dirty:
            self._discard_recovery()
        self.view.loader.close()
        self.sq.close()
        ev.accept()


def main_window(paths: list[str] | None = None) -> MainWindow:
    """A window with ``paths`` opened (first one), for scripts."""
    w = MainWindow()
    for p in paths or []:
        w.open_path(p)
        break
    return w


__all__ = ["MainWindow", "data_location", "log_location", "main_window"]
