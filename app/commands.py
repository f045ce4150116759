"""The main window's commands: every action (with its shortcut, tip and icon), the menus,
the toolbar of the steps in order (Open → Colours → Labels → Track → Review → Export) and
the status bar's progress. :func:`build_commands` puts them on the window as attributes
(``open_action``, ``steps_toolbar``, ``progress``...); what each action does is the
window's (:class:`app.window.MainWindow`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QLabel, QProgressBar, QPushButton, QStyle, QToolBar

if TYPE_CHECKING:
    from app.window import MainWindow


def build_commands(w: MainWindow) -> None:
    """The actions, then the menus and the toolbar that hold them, then the status bar."""
    _actions(w)
    _menus(w)
    _toolbar(w)
    _status(w)


def _act(
    w: MainWindow,
    text: str,
    slot: Any,
    shortcut: Any = None,
    tip: str = "",
    icon: QStyle.StandardPixmap | None = None,
) -> QAction:
    a = QAction(text, w)
    if shortcut is not None:
        a.setShortcuts(shortcut if isinstance(shortcut, list) else [QKeySequence(shortcut)])
    if tip:
        a.setToolTip(tip)
        a.setStatusTip(tip)
    if icon is not None:
        a.setIcon(w.style().standardIcon(icon))
    a.triggered.connect(lambda _=False: _guard(w, slot))
    w.addAction(a)  # shortcuts work whatever has the focus
    return a


def _guard(w: MainWindow, slot: Any) -> None:
    try:
        slot()
    except Exception as exc:
        w.error(exc)


def _actions(w: MainWindow) -> None:
    S = QStyle.StandardPixmap
    K = QKeySequence.StandardKey
    w.open_action = _act(
        w,
        "&Open…",
        w.open_dialog,
        K.Open,
        "Open a video or a saved session (Ctrl+O)",
        S.SP_DialogOpenButton,
    )
    w.save_action = _act(
        w, "&Save", w.save, K.Save, "Save the session (Ctrl+S)", S.SP_DialogSaveButton
    )
    w.save_as_action = _act(
        w, "Save &As…", w.save_as, "Ctrl+Shift+S", "Save the session to a new file"
    )
    w.export_action = _act(
        w,
        "&Export BVH…",
        w.export,
        "Ctrl+E",
        "Write the 3D animation as a BVH file (Ctrl+E)",
        S.SP_DialogApplyButton,
    )
    w.quit_action = _act(w, "&Quit", w.close, K.Quit, "Quit TBHA")
    w.undo_action = w.sq.undo_stack.createUndoAction(w, "&Undo")
    w.undo_action.setShortcuts([QKeySequence("Ctrl+Z")])
    w.redo_action = w.sq.undo_stack.createRedoAction(w, "&Redo")
    w.redo_action.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])
    w.addAction(w.undo_action)
    w.addAction(w.redo_action)
    w.fit_action = _act(w, "&Fit to Window", w.view.fit, "F", "Show the whole frame (F)")
    w.actor_action = _act(
        w, "Zoom to &Actor", w.view.fit_actor, "A", "Zoom onto the actor's blocks (A)"
    )
    w.zoom_in_action = _act(
        w,
        "Zoom &In",
        lambda: w.view.zoom(1.25),
        [QKeySequence("+"), QKeySequence("=")],
        "Zoom in",
    )
    w.zoom_out_action = _act(w, "Zoom &Out", lambda: w.view.zoom(0.8), "-", "Zoom out")
    w.names_action = _act(
        w, "Show Joint &Names", lambda: None, "Ctrl+L", "Show every joint's name on the video"
    )
    w.names_action.setCheckable(True)
    w.names_action.toggled.connect(w.panel.names.setChecked)
    w.panel.names.toggled.connect(w.names_action.setChecked)
    w.reset_layout_action = _act(
        w, "&Reset Layout", w.reset_layout, None, "Put every panel back where it started"
    )
    w.play_action = _act(
        w,
        "&Play / Pause",
        w.timeline.toggle_playing,
        "Space",
        "Play or pause at the clip's frame rate (Space)",
        S.SP_MediaPlay,
    )
    step = w.step
    w.next_action = _act(w, "Next Frame", lambda: step(1), "Right", "One frame on (→)")
    w.prev_action = _act(w, "Previous Frame", lambda: step(-1), "Left", "One frame back (←)")
    w.next10_action = _act(
        w, "Ten Frames On", lambda: step(10), "Shift+Right", "Ten frames on (Shift+→)"
    )
    w.prev10_action = _act(
        w, "Ten Frames Back", lambda: step(-10), "Shift+Left", "Ten frames back (Shift+←)"
    )
    w.first_action = _act(w, "First Frame", lambda: w.sq.set_frame(0), "Home", "First frame (Home)")
    w.last_action = _act(
        w, "Last Frame", lambda: w.sq.set_frame(w.sq.n_frames - 1), "End", "Last frame (End)"
    )
    w.next_problem_action = _act(
        w,
        "&Next Problem",
        lambda: w.goto_problem(False),
        "N",
        "Go to the next frame where a joint is missing, unsure or jumps (N)",
        S.SP_MediaSeekForward,
    )
    w.prev_problem_action = _act(
        w,
        "&Previous Problem",
        lambda: w.goto_problem(True),
        "Shift+N",
        "Go to the previous problem (Shift+N)",
        S.SP_MediaSeekBackward,
    )
    w.colours_action = _act(
        w,
        "&Colours",
        w.show_colours,
        None,
        "Check the suit's block colours against the video; pick them from the frame",
    )
    w.labels_action = _act(
        w,
        "&Labels",
        w.show_labels,
        None,
        "Go to the start frame and check which block is which joint",
    )
    w.detect_action = _act(
        w,
        "&Detect Labels Again",
        w.sq.redetect_labels,
        None,
        "Label the start frame's blocks by anatomy again",
    )
    w.start_here_action = _act(
        w, "Start &Here", w.start_here, None, "Label and track from the current frame"
    )
    w.track_action = _act(
        w,
        "&Track",
        w.track,
        "Ctrl+T",
        "Track every block through the clip (Ctrl+T)",
        S.SP_MediaPlay,
    )
    w.cancel_action = _act(
        w,
        "&Cancel",
        w.cancel,
        None,
        "Stop the tracking; what is tracked so far is kept",
        S.SP_BrowserStop,
    )
    w.review_action = _act(
        w, "&Review", w.review, None, "Step through the problems and check the 3D skeleton"
    )
    w.reconstruct_action = _act(
        w,
        "&Rebuild 3D",
        w.rebuild_3d,
        "Ctrl+R",
        "Calibrate the camera and build the 3D skeleton again",
    )
    w.about_action = _act(w, "&About TBHA", w.about, None, "Version and credits")
    w.log_action = _act(
        w,
        "Open &Log Folder",
        w.show_log,
        None,
        "Open the folder with TBHA's log file (send it with a bug report)",
    )


def _menus(w: MainWindow) -> None:
    mb = w.menuBar()
    m = mb.addMenu("&File")
    m.addAction(w.open_action)
    w.recent_menu = m.addMenu("Open &Recent")
    w.recent_menu.aboutToShow.connect(w._fill_recent)
    m.addSeparator()
    m.addActions([w.save_action, w.save_as_action])
    m.addSeparator()
    m.addAction(w.export_action)
    m.addSeparator()
    m.addAction(w.quit_action)
    m = mb.addMenu("&Edit")
    m.addActions([w.undo_action, w.redo_action])
    m = mb.addMenu("&View")
    m.addActions(
        [
            w.fit_action,
            w.actor_action,
            w.zoom_in_action,
            w.zoom_out_action,
            w.names_action,
        ]
    )
    m.addSeparator()
    for dock in (w.timeline_dock, w.colour_dock, w.preview_dock, w.history_dock):
        m.addAction(dock.toggleViewAction())
    m.addSeparator()
    m.addAction(w.reset_layout_action)
    m = mb.addMenu("&Go")
    m.addActions(
        [
            w.play_action,
            w.next_action,
            w.prev_action,
            w.next10_action,
            w.prev10_action,
            w.first_action,
            w.last_action,
        ]
    )
    m.addSeparator()
    m.addActions([w.next_problem_action, w.prev_problem_action])
    m = mb.addMenu("&Track")
    m.addActions([w.labels_action, w.detect_action, w.start_here_action])
    m.addSeparator()
    m.addActions([w.track_action, w.cancel_action, w.reconstruct_action])
    m = mb.addMenu("&Help")
    m.addActions([w.log_action, w.about_action])


def _toolbar(w: MainWindow) -> None:
    tb = QToolBar("Steps", w)
    tb.setObjectName("stepsToolbar")
    tb.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
    tb.setMovable(True)
    S = QStyle.StandardPixmap
    steps = [
        (w.open_action, "1 Open", S.SP_DialogOpenButton),
        (w.colours_action, "2 Colours", S.SP_DesktopIcon),
        (w.labels_action, "3 Labels", S.SP_FileDialogDetailedView),
        (w.track_action, "4 Track", S.SP_MediaPlay),
        (w.review_action, "5 Review", S.SP_MediaSeekForward),
        (w.export_action, "6 Export", S.SP_DialogSaveButton),
    ]
    for i, (action, label, icon) in enumerate(steps):
        if i:
            arrow = QLabel("›")
            arrow.setStyleSheet("color: palette(mid); font-size: 16px; padding: 0 2px")
            tb.addWidget(arrow)
        action.setIconText(label)
        action.setIcon(w.style().standardIcon(icon))
        tb.addAction(action)
    tb.addSeparator()
    tb.addAction(w.cancel_action)
    tb.addSeparator()
    tb.addAction(w.prev_problem_action)
    tb.addAction(w.next_problem_action)
    w.addToolBar(Qt.ToolBarArea.TopToolBarArea, tb)
    w.steps_toolbar = tb


def _status(w: MainWindow) -> None:
    sb = w.statusBar()
    w.frame_label = QLabel()
    w.frame_label.setMinimumWidth(160)
    w.task_label = QLabel()
    w.progress = QProgressBar()
    w.progress.setMaximumWidth(240)
    w.progress.setTextVisible(True)
    w.cancel_button = QPushButton("Cancel")
    w.cancel_button.setToolTip("Stop; what is done so far is kept")
    w.cancel_button.clicked.connect(w.cancel)
    for widget in (w.task_label, w.progress, w.cancel_button):
        widget.hide()
        sb.addPermanentWidget(widget)
    sb.addPermanentWidget(w.frame_label)
