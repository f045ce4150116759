"""The main window as a user drives it: open, scrub with the keyboard, label, track, cancel,
correct and undo, save and reopen, recover after a crash, and see errors as one line."""

from __future__ import annotations

import shutil

import numpy as np
from guitest import answer_next_dialog, drag, fill_file_dialog, open_clip, wait_idle
from PySide6.QtCore import QMimeData, QPointF, Qt, QTimer, QUrl
from PySide6.QtGui import QDragEnterEvent, QDropEvent
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication, QMessageBox

from tbha_core.session import Session, read_session_file
from tbha_core.skeleton import INDEX
from tbha_core.tracks import JointState

HAND, FOOT = INDEX["l_hand"], INDEX["l_foot"]  # both purple in the default suit


def _track(qtbot, w) -> None:  # type: ignore[no-untyped-def]
    button = w.steps_toolbar.widgetForAction(w.track_action)
    with qtbot.waitSignal(w.sq.taskFinished, timeout=20000,
                          check_params_cb=lambda name, outcome: name == "track") as blocker:
        qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    assert blocker.args[1] == "succeeded"
    wait_idle(qtbot, w.sq)


def test_open_by_drag_and_drop(make_window, qtbot, clip) -> None:  # type: ignore[no-untyped-def]
    w = make_window()
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(clip))])
    pos = QPointF(300, 300)
    enter = QDragEnterEvent(pos, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                            Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(w, enter)
    assert enter.isAccepted()
    drop = QDropEvent(pos, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                      Qt.KeyboardModifier.NoModifier)
    with qtbot.waitSignal(w.view.frameShown, timeout=10000):
        QApplication.sendEvent(w, drop)
    assert w.sq.n_frames == 40
    assert "walk.mp4" in w.windowTitle()
    assert w.recent_files()[0] == str(clip.resolve())


def test_command_line_opens_the_clip(  # type: ignore[no-untyped-def]
        qtbot, clip, monkeypatch, tmp_path) -> None:
    from app import main as main_module
    from app.window import MainWindow

    monkeypatch.setattr("app.window.data_location", lambda: tmp_path / "data")
    seen = {}

    def look() -> None:
        wins = [x for x in QApplication.topLevelWidgets() if isinstance(x, MainWindow)
                and x.isVisible()]
        if not wins or wins[-1].sq.video is None:
            QTimer.singleShot(50, look)
            return
        seen["frames"] = wins[-1].sq.n_frames
        wins[-1].close()

    QTimer.singleShot(50, look)
    assert main_module.main([str(clip)]) == 0
    assert seen["frames"] == 40


def test_keyboard_scrubs_and_space_plays(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq, target = w.sq, w.view
    keys = [(Qt.Key.Key_Right, Qt.KeyboardModifier.NoModifier, 1),
            (Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier, 11),
            (Qt.Key.Key_Left, Qt.KeyboardModifier.NoModifier, 10),
            (Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier, 20),
            (Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier, 10),
            (Qt.Key.Key_End, Qt.KeyboardModifier.NoModifier, 39),
            (Qt.Key.Key_Right, Qt.KeyboardModifier.NoModifier, 39),
            (Qt.Key.Key_Home, Qt.KeyboardModifier.NoModifier, 0)]
    for key, mod, expected in keys:
        qtbot.keyClick(target, key, mod)
        assert sq.frame == expected, (key, mod)
    qtbot.waitUntil(lambda: w.view.shown_frame == 0)
    qtbot.keyClick(target, Qt.Key.Key_Space)
    assert w.timeline.playing
    qtbot.waitUntil(lambda: sq.frame >= 10, timeout=3000)
    qtbot.keyClick(target, Qt.Key.Key_Space)
    assert not w.timeline.playing
    stopped = sq.frame
    qtbot.wait(200)
    assert sq.frame == stopped and 10 <= stopped < 39
    qtbot.waitUntil(lambda: w.view.shown_frame == stopped)  # the picture caught up


def test_track_to_the_end_then_cancel_a_run_midway(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    _track(qtbot, w)
    t = sq.tracks
    assert t.n_frames == 40 and np.all(t.state == JointState.TRACKED)
    assert np.nanmedian(np.linalg.norm(t.xy - truth, axis=2)) < 0.5
    qtbot.waitUntil(lambda: w.timeline.strip.status_at(39, HAND) == "tracked")
    assert w.isWindowModified()

    sq.chunk_frames = 5  # partial results every 5 frames
    partial_sizes: list[int] = []

    def on_tracks() -> None:
        n = sq.tracks.n_frames if sq.tracks is not None else 0
        partial_sizes.append(n)
        if len(partial_sizes) == 1:  # the user sees the timeline fill in and clicks Cancel
            assert w.cancel_button.isVisible()
            QTest.mouseClick(w.cancel_button, Qt.MouseButton.LeftButton)

    sq.tracksChanged.connect(on_tracks)
    with qtbot.waitSignal(sq.taskFinished, timeout=20000,
                          check_params_cb=lambda name, outcome: name == "track") as blocker:
        w.track_action.trigger()
    sq.tracksChanged.disconnect(on_tracks)
    assert blocker.args[1] == "cancelled"
    kept = sq.tracks.n_frames
    assert 5 <= kept < 40
    assert partial_sizes[0] == 5  # the first chunk was shown as soon as it was done
    qtbot.waitUntil(lambda: w.timeline.strip.status_at(kept - 1, 0) == "tracked")
    qtbot.waitUntil(lambda: w.timeline.strip.status_at(39, 0) == "not tracked")
    assert f"kept the {kept} frames" in w.statusBar().currentMessage()
    qtbot.keyClick(w.view, Qt.Key.Key_End)  # the window stayed responsive
    assert sq.frame == 39


def test_correcting_a_later_frame_retracks_after_it_and_undo_restores(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    sq.session.swap_labels(HAND, FOOT)  # the anatomy rules got the purple pair wrong
    _track(qtbot, w)
    before = sq.tracks
    assert np.linalg.norm(before.xy[30, HAND] - truth[30, FOOT]) < 1  # swapped all along
    qtbot.keyClick(w.view, Qt.Key.Key_Home)
    for _ in range(2):
        qtbot.keyClick(w.view, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    assert sq.frame == 20
    qtbot.waitUntil(lambda: w.view.shown_frame == 20)
    w.view.fit()
    # drag the marker called l_hand (on the foot's block) onto the one called l_foot
    with qtbot.waitSignal(sq.taskFinished, timeout=20000,
                          check_params_cb=lambda name, outcome: name == "retrack"):
        drag(qtbot, w.view, tuple(before.xy[20, HAND]), tuple(before.xy[20, FOOT]))
    wait_idle(qtbot, sq)
    after = sq.tracks
    assert sq.session.correction(20, HAND) is not None
    assert sq.session.correction(20, FOOT) is not None
    assert after.state[20, HAND] == JointState.CORRECTED
    qtbot.waitUntil(lambda: w.timeline.strip.status_at(20, HAND) == "corrected")
    for f in (21, 30, 39):  # the frames after it were re-tracked the right way round
        assert np.linalg.norm(after.xy[f, HAND] - truth[f, HAND]) < 1, f
        assert np.linalg.norm(after.xy[f, FOOT] - truth[f, FOOT]) < 1, f
    np.testing.assert_array_equal(after.xy[:20], before.xy[:20])  # and the ones before not
    assert sq.undo_stack.count() == 1

    qtbot.keyClick(w.view, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert sq.session.corrections == {}
    np.testing.assert_array_equal(sq.tracks.xy, before.xy)
    np.testing.assert_array_equal(sq.tracks.state, before.state)
    qtbot.keyClick(w.view, Qt.Key.Key_Z,
                   Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    np.testing.assert_array_equal(sq.tracks.xy, after.xy)  # redo: exact, no re-tracking
    assert not sq.retracking


def test_next_problem_jumps_to_where_a_joint_is_lost(  # type: ignore[no-untyped-def]
        make_window, qtbot, occluded_clip) -> None:
    w = make_window()
    open_clip(qtbot, w, occluded_clip)
    _track(qtbot, w)
    sq = w.sq
    lost = np.flatnonzero(sq.tracks.state[:, HAND] == JointState.MISSING)
    assert lost.size and lost[0] == 15
    qtbot.keyClick(w.view, Qt.Key.Key_N)
    assert sq.frame == 15
    assert "l_hand" in w.statusBar().currentMessage()
    assert w.view.selected == HAND  # ready to be placed with a click
    qtbot.keyClick(w.view, Qt.Key.Key_End)
    qtbot.keyClick(w.view, Qt.Key.Key_N, Qt.KeyboardModifier.ShiftModifier)
    assert sq.frame == 15


def test_save_close_and_reopen_restores_the_state(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, tmp_path) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    sq.session.swap_labels(HAND, FOOT)
    _track(qtbot, w)
    sq.set_frame(25)
    qtbot.waitUntil(lambda: w.view.shown_frame == 25)
    t = sq.tracks
    with qtbot.waitSignal(sq.taskFinished, timeout=20000,
                          check_params_cb=lambda name, outcome: name == "retrack"):
        drag(qtbot, w.view, tuple(t.xy[25, HAND]), tuple(t.xy[25, FOOT]))
    wait_idle(qtbot, sq)
    sq.set_settings(height=1.66)
    assert w.isWindowModified() and w.windowTitle().startswith("walk.mp4")
    target = tmp_path / "work.tbha"
    answer_next_dialog("", then=fill_file_dialog(target))
    qtbot.keyClick(w.view, Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    assert target.exists() and not w.isWindowModified()
    assert w.windowTitle().startswith("work.tbha")
    saved = sq.session
    w.close()
    assert not w.isVisible()  # clean: no question asked

    w2 = make_window()
    w2.recent_menu.aboutToShow.emit()
    action = next(a for a in w2.recent_menu.actions() if a.text() == "work.tbha")
    with qtbot.waitSignal(w2.view.frameShown, timeout=10000):
        action.trigger()
    s2 = w2.sq.session
    assert s2 is not saved and not s2.is_dirty
    np.testing.assert_array_equal(s2.tracks.xy, saved.tracks.xy)
    np.testing.assert_array_equal(s2.tracks.state, saved.tracks.state)
    np.testing.assert_array_equal(s2.tracks.confidence, saved.tracks.confidence)
    np.testing.assert_array_equal(s2.labels, saved.labels)
    assert s2.corrections == saved.corrections and s2.settings == saved.settings
    assert s2.frame == 25 and w2.sq.frame == 25
    assert w2.sq.task("track") is None and w2.sq.task("retrack") is None  # nothing re-tracked


def test_closing_with_unsaved_changes_asks(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    assert not w.isWindowModified()  # the labels found on opening are not a change
    w.sq.session.set_label(0, (10.0, 10.0))  # a change
    assert w.isWindowModified()
    found: list = []
    answer_next_dialog(QMessageBox.StandardButton.Cancel, found)
    w.close()
    assert w.isVisible() and found and "Save the changes to walk.mp4" in found[0].text()
    answer_next_dialog(QMessageBox.StandardButton.Discard)
    w.close()
    assert not w.isVisible()


def test_recovers_unsaved_work_after_a_crash(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, tmp_path) -> None:
    data = tmp_path / "shared-data"
    w = make_window(data_dir=data)
    open_clip(qtbot, w, clip)
    sq = w.sq
    sq.session.swap_labels(HAND, FOOT)
    _track(qtbot, w)
    sq.set_frame(20)
    qtbot.waitUntil(lambda: w.view.shown_frame == 20)
    t = sq.tracks
    with qtbot.waitSignal(w.recoveryWritten, timeout=20000):
        drag(qtbot, w.view, tuple(t.xy[20, HAND]), tuple(t.xy[20, FOOT]))
        wait_idle(qtbot, sq)
    crashed = sq.session
    recovery = list((data / "recovery").glob("*.tbha"))
    assert len(recovery) == 1

    def holds_the_retracked_result() -> bool:  # the autosave after the re-tracking
        saved = Session.from_dict(read_session_file(recovery[0]))
        return np.array_equal(saved.tracks.xy, crashed.tracks.xy, equal_nan=True)

    qtbot.waitUntil(holds_the_retracked_result, timeout=5000)
    assert crashed.corrections
    w.hide()  # the process "dies": no close, no cleanup

    w2 = make_window(data_dir=data)
    found: list = []
    answer_next_dialog("Recover", found)
    assert w2.offer_recovery()
    assert "Recover unsaved work on walk.mp4" in found[0].text()
    qtbot.waitUntil(lambda: w2.view.shown_frame >= 0)
    s2 = w2.sq.session
    assert s2.is_dirty and w2.isWindowModified()
    np.testing.assert_array_equal(s2.tracks.xy, crashed.tracks.xy)
    assert s2.corrections == crashed.corrections
    crashed.mark_clean()
    w.close()


def test_a_bad_session_file_is_one_line_in_a_dialog(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, tmp_path) -> None:
    w = make_window()
    bad = tmp_path / "broken.tbha"
    bad.write_text('{"format": "tbha-session", "version": 1, "suit": ', encoding="utf-8")
    assert not w.open_path(bad)
    box = w.last_error
    assert box is not None and box.isVisible()
    assert "line 1: not valid JSON" in box.informativeText()
    assert "\n" not in box.informativeText() and "Traceback" not in box.informativeText()
    assert "SessionError" in box.detailedText()
    box.close()
    newer = tmp_path / "newer.tbha"
    newer.write_text('{"format": "tbha-session", "version": 9, "app_version": "9.0"}',
                     encoding="utf-8")
    assert not w.open_path(newer)
    assert "newer TBHA (9.0" in w.last_error.informativeText()
    w.last_error.close()
    log = w.log_path.read_text(encoding="utf-8")
    assert "not valid JSON" in log


def test_a_moved_video_is_named_and_found_again_with_open(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, tmp_path) -> None:
    w = make_window()
    mine = tmp_path / "mine.mp4"
    shutil.copy(clip, mine)
    open_clip(qtbot, w, mine)
    _track(qtbot, w)
    w.sq.save(tmp_path / "mine.tbha")
    tracks = w.sq.tracks
    moved = tmp_path / "elsewhere" / "mine-renamed.mp4"
    moved.parent.mkdir()
    mine.rename(moved)
    assert not w.open_path(tmp_path / "mine.tbha")
    text = w.last_error.informativeText()
    assert str(mine) in text and "File ▸ Open" in text
    w.last_error.close()
    with qtbot.waitSignal(w.view.frameShown, timeout=10000):
        assert w.open_path(moved)  # File ▸ Open on the video relocates it
    assert w.sq.session.video.path == moved
    np.testing.assert_array_equal(w.sq.tracks.xy, tracks.xy)
    assert w.isWindowModified()  # the new location is not saved yet


def test_export_opens_the_export_dialog_once_there_is_a_3d_skeleton(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, tmp_path) -> None:
    w = make_window(reconstruct=True)
    open_clip(qtbot, w, clip)
    assert not w.export_action.isEnabled()
    assert "track the clip first" in w.export_action.toolTip()
    _track(qtbot, w)  # the 3D skeleton is built after tracking
    qtbot.waitUntil(lambda: w.sq.points is not None and not w.sq.busy, timeout=30000)
    # the camera's pitch was looked for on the clip's frame, as tbha run does (this clip's
    # background has no room to measure it on)
    assert "too few vertical lines" in w.sq.points.meta["camera_pitch_line"]
    assert w.sq.points.meta["camera_pitch_deg"] == 5.0
    assert w.export_action.isEnabled()
    qtbot.keyClick(w.view, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    dialog = w.export_dialog
    qtbot.waitUntil(dialog.isVisible)
    out = tmp_path / "walk.bvh"
    dialog.path_edit.setText(str(out))
    qtbot.mouseClick(dialog.export_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(out.exists)
    assert "Wrote 40 frames" in w.statusBar().currentMessage()


def test_changing_the_actor_height_rebuilds_the_3d_skeleton(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip) -> None:
    w = make_window(reconstruct=True)
    open_clip(qtbot, w, clip)
    _track(qtbot, w)
    sq = w.sq
    qtbot.waitUntil(lambda: sq.points is not None and not sq.busy, timeout=30000)
    first = sq.points
    with qtbot.waitSignal(sq.pointsChanged, timeout=30000):
        sq.set_settings(height=1.50)  # as the 3D dock's height box does
    assert sq.points is not first and not sq.session.points_stale
    ratio = np.nansum(sq.points.bone_lengths) / np.nansum(first.bone_lengths)
    assert 0.8 < ratio < 0.95  # the skeleton scaled with the actor (1.50 / 1.75 = 0.86)
    # a colour tolerance change is not a 3D change
    from dataclasses import replace
    sq.set_settings(tracker=replace(sq.settings.tracker, tolerance=1.2))
    qtbot.wait(600)
    assert sq.task("reconstruct") is None


def test_picking_a_colour_on_the_video_changes_the_suit_undoably(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    if w.colour_panel is None:
        import pytest
        pytest.skip("the colour panel is not in this build")
    open_clip(qtbot, w, clip)
    sq = w.sq
    w.colours_action.trigger()
    qtbot.waitUntil(lambda: not w.colour_dock.visibleRegion().isEmpty())
    before = sq.suit.colours["yellow"]
    from PySide6.QtWidgets import QToolButton
    pick = w.colour_panel.findChild(QToolButton, "pick_yellow")
    qtbot.mouseClick(pick, Qt.MouseButton.LeftButton)
    assert w.colour_panel.picking == "yellow"
    from guitest import click
    click(w.view, tuple(truth[0, INDEX["chest"]]))  # the chest block is yellow
    qtbot.waitUntil(lambda: sq.suit.colours["yellow"] != before)
    assert w.colour_panel.picking is None
    qtbot.waitUntil(lambda: w.view.mask.image is not None)  # the mask is drawn over the video
    assert sq.undo_stack.text(sq.undo_stack.index() - 1) == "Change suit colours"
    qtbot.keyClick(w.view, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert sq.suit.colours["yellow"] == before


def test_a_second_correction_waits_for_the_first_and_both_undo(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    sq.session.swap_labels(HAND, FOOT)
    _track(qtbot, w)
    original = sq.tracks
    sq.set_frame(10)
    qtbot.waitUntil(lambda: w.view.shown_frame == 10)
    w.view.fit()
    drag(qtbot, w.view, tuple(original.xy[10, HAND]), tuple(original.xy[10, FOOT]))
    # at once, before the re-tracking of frame 10 is done: a nudge on frame 30
    sq.set_frame(30)
    qtbot.waitUntil(lambda: w.view.shown_frame == 30)
    nudge = tuple(truth[30, INDEX["head"]] + (3.0, 0.0))
    drag(qtbot, w.view, tuple(truth[30, INDEX["head"]]), nudge, Qt.KeyboardModifier.ShiftModifier)
    wait_idle(qtbot, sq)
    assert sq.undo_stack.count() == 2
    assert np.linalg.norm(sq.tracks.xy[25, HAND] - truth[25, HAND]) < 1  # first one applied
    assert np.allclose(sq.tracks.xy[30, INDEX["head"]], nudge, atol=0.5)  # and the second
    assert sq.tracks.state[30, INDEX["head"]] == JointState.CORRECTED
    sq.undo_stack.undo()
    sq.undo_stack.undo()
    np.testing.assert_array_equal(sq.tracks.xy, original.xy)
    assert sq.session.corrections == {}


def test_right_click_removes_a_correction(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    _track(qtbot, w)
    clean = sq.tracks
    sq.set_frame(12)
    qtbot.waitUntil(lambda: w.view.shown_frame == 12)
    j = INDEX["r_elbow"]
    off = tuple(truth[12, j] + (6.0, 0.0))
    drag(qtbot, w.view, tuple(truth[12, j]), off, Qt.KeyboardModifier.ShiftModifier)
    wait_idle(qtbot, sq)
    assert sq.session.correction(12, j) is not None

    def choose() -> None:
        menu = QApplication.activePopupWidget()
        if menu is None:
            QTimer.singleShot(20, choose)
            return
        next(a for a in menu.actions() if a.text() == "Remove correction").trigger()
        menu.close()

    QTimer.singleShot(20, choose)
    from guitest import click
    click(w.view, off, Qt.MouseButton.RightButton)
    wait_idle(qtbot, sq)
    assert sq.session.correction(12, j) is None
    assert sq.tracks.state[12, j] == JointState.TRACKED  # tracked again from frame 11
    assert np.linalg.norm(sq.tracks.xy[12, j] - clean.xy[12, j]) < 0.2
    sq.undo_stack.undo()
    assert sq.session.correction(12, j) is not None


def test_layout_and_recent_files_are_remembered(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, settings) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    w.colour_dock.toggleViewAction().trigger()  # hide the colours
    w.removeDockWidget(w.timeline_dock)
    w.addDockWidget(Qt.DockWidgetArea.TopDockWidgetArea, w.timeline_dock)
    w.timeline_dock.show()
    w.close()
    w2 = make_window()
    assert w2.dockWidgetArea(w2.timeline_dock) == Qt.DockWidgetArea.TopDockWidgetArea
    assert not w2.colour_dock.isVisible()
    assert w2.recent_files() == [str(clip.resolve())]
    w2.reset_layout_action.trigger()
    assert w2.dockWidgetArea(w2.timeline_dock) == Qt.DockWidgetArea.BottomDockWidgetArea


def test_labels_step_zooms_onto_the_actor(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    sq.set_frame(20)
    qtbot.waitUntil(lambda: w.view.shown_frame == 20)
    button = w.steps_toolbar.widgetForAction(w.labels_action)
    qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: w.view.shown_frame == 0)
    xr, _ = w.view.box.viewRange()
    assert xr[1] - xr[0] < 300  # closer than the whole 320-pixel frame
    assert all(t.isVisible() for t in w.view.names)


def test_start_here_labels_and_tracks_from_another_frame(  # type: ignore[no-untyped-def]
        make_window, qtbot, clip, truth) -> None:
    w = make_window()
    open_clip(qtbot, w, clip)
    sq = w.sq
    _track(qtbot, w)
    sq.set_frame(10)
    answer_next_dialog(QMessageBox.StandardButton.Ok)
    w.start_here_action.trigger()
    assert sq.tracks is None and sq.session.start == 10
    qtbot.waitUntil(lambda: sq.session.labels is not None and sq.detection is not None)
    assert np.all(np.linalg.norm(sq.session.labels - truth[10], axis=1) < 1.0)
    qtbot.waitUntil(lambda: w.view.shown_frame == 10 and w.view.labelling)
    _track(qtbot, w)
    assert sq.tracks.frames[0] == 10 and sq.tracks.n_frames == 30
    qtbot.waitUntil(lambda: w.timeline.strip.status_at(5, 0) == "not tracked")
