"""The main window's work with files: opening a video or a session (File ▸ Open, Open
Recent, drag and drop, relocating a session's missing video), saving (asking before unsaved
work is dropped), and the recovery copy (autosaved, offered at the next start).

:class:`SessionFiles` is a part of :class:`app.window.MainWindow` (its first base): the
state it keeps is the window's, named below.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

from PySide6.QtCore import QSettings, Qt, QTimer
from PySide6.QtGui import QDragEnterEvent, QDropEvent
from PySide6.QtWidgets import QApplication, QFileDialog, QMenu, QMessageBox

from tbha_core.errors import TbhaError
from tbha_core.session import (
    SUFFIX,
    MissingVideoError,
    find_recovery,
    recovery_name,
    write_recovery,
)

if TYPE_CHECKING:
    from app.session_qt import SessionQt
    from app.video_view import VideoView

log = logging.getLogger(__name__)

VIDEO_FILTER = "Videos (*.mp4 *.mov *.avi *.mkv *.webm *.m4v *.mpg *.mpeg *.wmv)"
SESSION_FILTER = f"TBHA sessions (*{SUFFIX})"
VIDEO_SUFFIXES = {".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv"}
MAX_RECENT = 10


class SessionFiles:
    """Opening, saving and recovering; mixed into the main window (a QMainWindow)."""

    # the window's, set in its __init__
    sq: SessionQt
    qsettings: QSettings
    view: VideoView
    recovery_dir: Path
    recent_menu: QMenu
    recoveryWritten: Any  # Signal(str)
    _relocate: Path | None  # a session whose video is missing
    _autosaved_revision: int
    _recovery_file: Path | None
    _autosave_soon_timer: QTimer

    # -- opening -----------------------------------------------------------------------------
    def open_dialog(self) -> None:
        start = str(self.qsettings.value("paths/last_dir", str(Path.home())))
        title = "Open video or session"
        if self._relocate is not None:
            title = f"Where is the video of {self._relocate.name}?"
        path, _ = QFileDialog.getOpenFileName(
            self,
            title,
            start,
            f"Videos and sessions ({' '.join('*' + s for s in VIDEO_SUFFIXES)}"
            f" *{SUFFIX});;{VIDEO_FILTER};;{SESSION_FILTER};;All files (*)",
        )
        if path:
            self.open_path(path)

    def open_path(self, path: str | Path) -> bool:
        """Open a video or a session file (or relocate the missing video of one)."""
        path = Path(path)
        relocating = self._relocate is not None and path.suffix.lower() != SUFFIX
        if not relocating and not self.maybe_save():
            return False
        self.statusBar().showMessage(f"Opening {path.name}…")
        QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            if path.suffix.lower() == SUFFIX:
                self._relocate = None
                self.sq.open_session(path)
            elif relocating:
                pending = self._relocate
                self._relocate = None  # one try; opening the session again asks again
                assert pending is not None
                self.sq.open_session(pending, video_path=path)
                self._add_recent(pending)
            else:
                self.sq.open_video(path)
        except MissingVideoError as exc:
            self._relocate = exc.session_path or path
            self.error(exc, f"Cannot open {path.name}")
            return False
        except Exception as exc:
            self.error(exc, f"Cannot open {path.name}")
            return False
        finally:
            QApplication.restoreOverrideCursor()
        self.statusBar().showMessage(
            f"Found the video of {self.sq.session.path.name if self.sq.session.path else ''}: "
            f"{path}"
            if relocating
            else f"Opened {path.name}",
            8000,
        )
        self.qsettings.setValue("paths/last_dir", str(path.parent))
        if not relocating:
            self._add_recent(path)
        self._autosaved_revision = self.sq.session.revision
        self._recovery_file = None
        self.view.setFocus()
        return True

    def _add_recent(self, path: Path) -> None:
        items = [str(p) for p in self.recent_files() if Path(p) != path.resolve()]
        items.insert(0, str(path.resolve()))
        self.qsettings.setValue("recent", items[:MAX_RECENT])

    def recent_files(self) -> list[str]:
        v = self.qsettings.value("recent", [])
        if isinstance(v, str):
            v = [v]
        return [str(x) for x in (v or [])]

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        items = self.recent_files()
        for p in items:
            a = self.recent_menu.addAction(Path(p).name, lambda p=p: self.open_path(p))
            a.setToolTip(p)
            a.setStatusTip(p)
            a.setEnabled(Path(p).exists())
        if not items:
            self.recent_menu.addAction("(none)").setEnabled(False)
        else:
            self.recent_menu.addSeparator()
            self.recent_menu.addAction("Clear", lambda: self.qsettings.setValue("recent", []))

    def dragEnterEvent(self, ev: QDragEnterEvent) -> None:
        urls = ev.mimeData().urls()
        if urls and urls[0].isLocalFile():
            suffix = Path(urls[0].toLocalFile()).suffix.lower()
            if suffix in VIDEO_SUFFIXES or suffix == SUFFIX:
                ev.acceptProposedAction()
                return
        ev.ignore()

    def dropEvent(self, ev: QDropEvent) -> None:
        urls = ev.mimeData().urls()
        if urls and urls[0].isLocalFile():
            ev.acceptProposedAction()
            path = urls[0].toLocalFile()
            QTimer.singleShot(0, lambda: self.open_path(path))

    # -- saving ----------------------------------------------------------------------------
    def save(self) -> bool:
        path = self.sq.session.path
        if path is None:
            return self.save_as()
        return self._save_to(path)

    def save_as(self) -> bool:
        s = self.sq.session
        if s.video is None:
            raise TbhaError("there is nothing to save yet: open a video first")
        default = s.path or s.video.path.with_suffix(SUFFIX)
        path, _ = QFileDialog.getSaveFileName(self, "Save session", str(default), SESSION_FILTER)
        if not path:
            return False
        return self._save_to(Path(path))

    def _save_to(self, path: Path) -> bool:
        old_recovery = self.recovery_dir / recovery_name(self.sq.session)
        try:
            self.sq.save(path)
        except Exception as exc:
            self.error(exc, "The session was not saved")
            return False
        self._discard_recovery(old_recovery)
        self._add_recent(self.sq.session.path or path)
        self.statusBar().showMessage(f"Saved {self.sq.session.path}", 5000)
        return True

    def maybe_save(self) -> bool:
        """Ask what to do with unsaved changes: True to go on (saved or discarded)."""
        s = self.sq.session
        if not s.is_dirty or s.video is None:
            return True
        name = s.path.name if s.path else s.video.path.name
        box = QMessageBox(
            QMessageBox.Icon.Question,
            "TBHA",
            f"Save the changes to {name}?",
            QMessageBox.StandardButton.Save
            | QMessageBox.StandardButton.Discard
            | QMessageBox.StandardButton.Cancel,
            self,
        )
        box.setObjectName("unsavedDialog")
        box.setInformativeText("Your corrections and results are lost if you don't save them.")
        box.setDefaultButton(QMessageBox.StandardButton.Save)
        answer = box.exec()
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        if answer == QMessageBox.StandardButton.Discard:
            self._discard_recovery()
            return True
        return False

    # -- recovery --------------------------------------------------------------------------
    def autosave(self) -> Path | None:
        """Write the recovery copy if there is unsaved work it does not hold yet."""
        s = self.sq.session
        if s.video is None or not s.is_dirty or s.revision == self._autosaved_revision:
            return None
        try:
            path = write_recovery(s, self.recovery_dir)
        except Exception as exc:  # a failed autosave must not interrupt the work
            log.warning("autosave failed: %s", exc)
            self.statusBar().showMessage(f"Autosave failed: {exc}", 8000)
            return None
        self._autosaved_revision = s.revision
        self._recovery_file = path
        self.recoveryWritten.emit(str(path))
        return path

    def _autosave_soon(self) -> None:
        self._autosave_soon_timer.start()

    def _discard_recovery(self, path: Path | None = None) -> None:
        for p in {path, self._recovery_file, self.recovery_dir / recovery_name(self.sq.session)} - {
            None
        }:
            try:
                p.unlink(missing_ok=True)  # type: ignore[union-attr]
            except OSError as exc:
                log.warning("cannot remove recovery file %s: %s", p, exc)
        self._recovery_file = None

    def offer_recovery(self) -> bool:
        """If a recovery copy is newer than its session, offer it; True if it was opened."""
        for rec in find_recovery(self.recovery_dir):
            if not rec.newer_than_session:
                rec.path.unlink(missing_ok=True)
                continue
            what = (
                rec.session_path.name
                if rec.session_path
                else (rec.video_path.name if rec.video_path else "an untitled session")
            )
            box = QMessageBox(
                QMessageBox.Icon.Question,
                "TBHA",
                f"Recover unsaved work on {what}?",
                QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No,
                self,
            )
            box.setObjectName("recoveryDialog")
            box.setInformativeText(
                "TBHA did not close properly last time. The recovered "
                "session opens with its changes unsaved."
            )
            box.button(QMessageBox.StandardButton.Yes).setText("Recover")
            box.button(QMessageBox.StandardButton.No).setText("Discard")
            if box.exec() == QMessageBox.StandardButton.Yes:
                try:
                    self.sq.open_session(rec.path)
                except Exception as exc:
                    self.error(exc, "The recovery copy cannot be opened")
                    return False
                self._recovery_file = rec.path
                self._autosaved_revision = self.sq.session.revision
                return True
            rec.path.unlink(missing_ok=True)
        return False
