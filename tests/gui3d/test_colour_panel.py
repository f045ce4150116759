"""The colour-block panel around a bare session, driven by clicks and key presses."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets
from PySide6.QtTest import QTest
from synthetic2d import frontal_pose

from app.colour_panel import SELECTED_ALPHA, ColourPanel
from tbha_core.skeleton import INDEX
from tbha_core.suit import load_suit

from .gui3d_fakes import WRONG_RED, make_suit

LEFT = QtCore.Qt.MouseButton.LeftButton
NOMOD = QtCore.Qt.KeyboardModifier.NoModifier
BLOCK = 9  # synthetic2d's block side, pixels


class FrameView(QtWidgets.QLabel):
    """What GUI-A's video view does with the panel: show the frame 1:1, and while picking
    is armed, hand a click's image pixel to ``pick_at``."""

    def __init__(self, frame: np.ndarray, panel: ColourPanel) -> None:
        super().__init__()
        rgb = np.ascontiguousarray(frame[..., ::-1])
        h, w = rgb.shape[:2]
        self.setPixmap(
            QtGui.QPixmap.fromImage(
                QtGui.QImage(rgb.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888).copy()
            )
        )
        self.setFixedSize(w, h)
        self.panel = panel
        self.armed = False
        panel.pickingChanged.connect(self._armed)

    def _armed(self, on: bool) -> None:
        self.armed = on
        self.setCursor(
            QtCore.Qt.CursorShape.CrossCursor if on else QtCore.Qt.CursorShape.ArrowCursor
        )

    def mousePressEvent(self, ev: QtGui.QMouseEvent) -> None:
        if self.armed:
            self.panel.pick_at(ev.position().x(), ev.position().y())


def selected_in(overlay: np.ndarray, joints: tuple[str, ...]) -> int:
    """Pixels the overlay marks as selected inside the blocks of ``joints``."""
    xy = frontal_pose()
    n = 0
    for j in joints:
        x, y = (int(round(v)) for v in xy[INDEX[j]])
        r = BLOCK // 2 + 1
        n += int((overlay[y - r : y + r + 1, x - r : x + r + 1, 3] >= SELECTED_ALPHA).sum())
    return n


def selected(overlay: np.ndarray) -> int:
    return int((overlay[..., 3] >= SELECTED_ALPHA).sum())


@pytest.fixture
def panel(qtbot, adapter) -> ColourPanel:
    p = ColourPanel(adapter)
    qtbot.addWidget(p)
    p.show()
    qtbot.waitExposed(p)
    return p


def button(panel: ColourPanel, kind: type, name: str) -> QtWidgets.QWidget:
    w = panel.findChild(kind, name)
    assert w is not None, name
    return w


def test_lists_each_colour_with_the_joints_wearing_it(panel):
    for name in ("red", "yellow", "green", "black"):
        assert button(panel, QtWidgets.QRadioButton, f"select_{name}").text() == name
    labels = [w.text() for w in panel.colour_box.findChildren(QtWidgets.QLabel)]
    assert "hip, neck" in labels and "head" in labels
    assert not button(panel, QtWidgets.QToolButton, "pick_black").isEnabled()


def test_pick_a_colour_by_clicking_its_block_changes_the_overlay(qtbot, panel, adapter, frame):
    view = FrameView(frame, panel)
    qtbot.addWidget(view)
    view.show()
    qtbot.waitExposed(view)
    # The suit's nominal red is wrong: its mask misses the red blocks (hip, neck).
    qtbot.mouseClick(button(panel, QtWidgets.QRadioButton, "select_red"), LEFT)
    before = panel.overlay_for(frame)
    assert selected_in(before, ("hip", "neck")) == 0

    with qtbot.waitSignal(panel.pickingChanged) as armed:
        qtbot.mouseClick(button(panel, QtWidgets.QToolButton, "pick_red"), LEFT)
    assert armed.args == [True] and panel.picking == "red"
    hx, hy = (int(round(v)) for v in frontal_pose()[INDEX["hip"]])
    with qtbot.waitSignals([panel.pickingChanged, panel.overlayChanged]):
        qtbot.mouseClick(view, LEFT, NOMOD, QtCore.QPoint(hx, hy))

    assert panel.picking is None
    r, g, b = adapter.suit.colours["red"]
    assert r > 150 and g < 80 and b < 80, (r, g, b)  # the block's (215, 35, 40), not WRONG_RED
    after = panel.overlay_for(frame)
    # Now both red blocks (about 2 x 9 x 9 pixels) are selected, and nothing else.
    assert selected_in(after, ("hip", "neck")) >= 120
    assert selected(after) == selected_in(after, ("hip", "neck"))
    assert "red sampled" in panel.message.text()


def test_picking_the_white_suit_is_refused_inline_and_stays_armed(qtbot, panel, adapter):
    qtbot.mouseClick(button(panel, QtWidgets.QToolButton, "pick_red"), LEFT)
    x, y = frontal_pose()[INDEX["chest"]]
    assert not panel.pick_at(x, y + 20)  # on the suit between chest and hip
    assert "white suit" in panel.message.text()
    assert panel.picking == "red" and adapter.suit.colours["red"] == WRONG_RED


def drag_handle(slider: QtWidgets.QSlider, to_x: int) -> None:
    opt = QtWidgets.QStyleOptionSlider()
    slider.initStyleOption(opt)
    handle = (
        slider.style()
        .subControlRect(
            QtWidgets.QStyle.ComplexControl.CC_Slider,
            opt,
            QtWidgets.QStyle.SubControl.SC_SliderHandle,
            slider,
        )
        .center()
    )
    QTest.mousePress(slider, LEFT, NOMOD, handle)
    step = 8 if to_x > handle.x() else -8
    for x in range(handle.x(), to_x, step):
        QTest.mouseMove(slider, QtCore.QPoint(x, handle.y()))
    QTest.mouseMove(slider, QtCore.QPoint(to_x, handle.y()))


def test_tolerance_previews_while_dragging_and_commits_on_release(qtbot, panel, adapter, frame):
    adapter.set_suit(make_suit())  # the true colours
    qtbot.mouseClick(button(panel, QtWidgets.QRadioButton, "select_red"), LEFT)
    slider = button(panel, QtWidgets.QSlider, "tolerance")
    at_one = selected(panel.overlay_for(frame))
    assert at_one == selected_in(panel.overlay_for(frame), ("hip", "neck")) > 0

    changing = []
    panel.toleranceChanging.connect(changing.append)
    drag_handle(slider, slider.width() - 2)
    # Live: the overlay is wider (it takes in neighbouring hues), the session not yet told.
    assert changing and panel.tolerance > 3.5
    assert selected(panel.overlay_for(frame)) > at_one
    assert adapter.session.settings.tracker.tolerance == 1.0
    with qtbot.waitSignal(panel.toleranceChanged) as done:
        QTest.mouseRelease(
            slider, LEFT, NOMOD, QtCore.QPoint(slider.width() - 2, slider.height() // 2)
        )
    assert (
        adapter.session.settings.tracker.tolerance
        == pytest.approx(done.args[0])
        == pytest.approx(4.0)
    )
    assert len(adapter.settings_writes) == 1

    # Keyboard steps commit at once; narrowing back brings the overlay back.
    slider.setFocus()
    for _ in range(5):
        qtbot.keyClick(slider, QtCore.Qt.Key.Key_PageDown)
    assert adapter.session.settings.tracker.tolerance == pytest.approx(1.0)
    assert selected(panel.overlay_for(frame)) == at_one


def test_session_tolerance_shows_without_writing_back(qtbot, panel, adapter):
    from dataclasses import replace

    adapter.session.set_settings(tracker=replace(adapter.settings.tracker, tolerance=2.0))
    assert panel.tolerance == 2.0
    assert panel.tolerance_label.text() == "×2.00"
    assert adapter.settings_writes == []


def test_fill_gaps_typed_reaches_the_tracker_settings(qtbot, panel, adapter):
    from dataclasses import replace

    spin = button(panel, QtWidgets.QSpinBox, "fill_gaps")
    assert spin.value() == 0 and spin.text() == "off"  # off unless asked for
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, "8")
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)
    assert adapter.session.settings.tracker.fill_gaps == 8
    assert spin.text() == "8 frames"
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Up)
    assert adapter.session.settings.tracker.fill_gaps == 9
    # a session's own value shows, without a write back
    writes = len(adapter.settings_writes)
    adapter.session.set_settings(tracker=replace(adapter.settings.tracker, fill_gaps=3))
    assert spin.value() == 3 and len(adapter.settings_writes) == writes


def choose(qtbot, combo: QtWidgets.QComboBox, text: str) -> None:
    """Pick an item of a closed combo box by typing its name, as a keyboard user does."""
    combo.setFocus()
    qtbot.keyClicks(combo, text)
    assert combo.currentText() == text


def test_an_invalid_joint_colour_is_refused_with_the_core_message(qtbot, panel, adapter):
    adapter.set_suit(make_suit())
    suit = adapter.suit
    r_elbow = panel.findChild(QtWidgets.QComboBox, "joint_r_elbow")
    choose(qtbot, r_elbow, "cyan")  # cyan is worn by l_elbow and l_knee already
    assert panel.suit_error.isVisible()
    assert "3 joints wear 'cyan'" in panel.suit_error.text()
    assert "at most 2" in panel.suit_error.text()
    assert adapter.suit == suit  # the session's suit is untouched

    # The second half of the swap makes the draft valid: it becomes the suit.
    choose(qtbot, panel.findChild(QtWidgets.QComboBox, "joint_l_elbow"), "magenta")
    assert not panel.suit_error.isVisible()
    assert adapter.suit.joints["r_elbow"] == "cyan" and adapter.suit.joints["l_elbow"] == "magenta"
    labels = [w.text() for w in panel.colour_box.findChildren(QtWidgets.QLabel)]
    assert "l_elbow, r_knee" in labels


def test_revert_drops_an_invalid_draft(qtbot, panel, adapter):
    choose(qtbot, panel.findChild(QtWidgets.QComboBox, "joint_head"), "red")
    assert panel.suit_error.isVisible()
    qtbot.mouseClick(panel.revert_button, LEFT)
    assert panel.findChild(QtWidgets.QComboBox, "joint_head").currentText() == "black"
    assert not panel.suit_error.isVisible()


def test_save_and_load_a_suit_profile(qtbot, panel, adapter, tmp_path, monkeypatch):
    target = tmp_path / "my_suit"  # the dialog's answer without the suffix
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName", lambda *a, **k: (str(target), ""))
    qtbot.mouseClick(panel.save_button, LEFT)
    saved = tmp_path / "my_suit.json"
    assert saved.exists() and str(saved) in panel.message.text()
    assert load_suit(saved) == adapter.suit
    assert json.loads(saved.read_text())["colours"]["red"] == list(WRONG_RED)

    adapter.set_suit(make_suit())
    assert adapter.suit.colours["red"] != WRONG_RED
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName", lambda *a, **k: (str(saved), ""))
    qtbot.mouseClick(panel.load_button, LEFT)
    assert adapter.suit.colours["red"] == WRONG_RED


def test_loading_a_broken_profile_says_why_and_logs_it(
    qtbot, panel, adapter, tmp_path, monkeypatch, caplog
):
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "colours": {}, "joints": {}}')
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName", lambda *a, **k: (str(bad), ""))
    suit = adapter.suit
    with caplog.at_level(logging.WARNING, logger="app.colour_panel"):
        qtbot.mouseClick(panel.load_button, LEFT)
    assert "gives no colour for" in panel.message.text()
    assert adapter.suit == suit
    # the log has it too, with the file and the traceback (the panel shows one line)
    (rec,) = [r for r in caplog.records if r.name == "app.colour_panel"]
    assert str(bad) in rec.getMessage() and "gives no colour for" in rec.getMessage()
    assert rec.levelno == logging.WARNING and rec.exc_info is not None


def test_saving_where_it_cannot_says_why_and_logs_it(qtbot, panel, tmp_path, monkeypatch, caplog):
    target = tmp_path / "no such folder" / "suit.json"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName", lambda *a, **k: (str(target), ""))
    with caplog.at_level(logging.WARNING, logger="app.colour_panel"):
        qtbot.mouseClick(panel.save_button, LEFT)
    assert "does not exist" in panel.message.text() and not target.parent.exists()
    (rec,) = [r for r in caplog.records if r.name == "app.colour_panel"]
    assert str(target) in rec.getMessage() and "does not exist" in rec.getMessage()


def test_swatch_dialog_previews_live_and_commits_on_ok(qtbot, panel, adapter, frame):
    qtbot.mouseClick(button(panel, QtWidgets.QRadioButton, "select_red"), LEFT)
    swatch = button(panel, QtWidgets.QPushButton, "swatch_red")
    qtbot.mouseClick(swatch, LEFT)
    dialog = swatch.colorDialog
    qtbot.waitUntil(dialog.isVisible)
    with qtbot.waitSignal(panel.overlayChanged):
        dialog.setCurrentColor(QtGui.QColor(215, 35, 40))  # the user drags in the dialog
    assert selected_in(panel.overlay_for(frame), ("hip", "neck")) >= 120  # live preview
    assert adapter.suit.colours["red"] == WRONG_RED  # not yet accepted
    ok = dialog.findChild(QtWidgets.QDialogButtonBox).button(
        QtWidgets.QDialogButtonBox.StandardButton.Ok
    )
    qtbot.mouseClick(ok, LEFT)
    assert adapter.suit.colours["red"] == (215, 35, 40)


def test_frame_change_asks_for_a_new_overlay(qtbot, panel, adapter):
    with qtbot.waitSignal(panel.overlayChanged):
        adapter.set_frame(2)


def test_overlay_is_empty_when_hidden(qtbot, panel, frame):
    qtbot.mouseClick(button(panel, QtWidgets.QRadioButton, "select_black"), LEFT)
    assert selected(panel.overlay_for(frame)) > 0  # the hair
    with qtbot.waitSignal(panel.overlayChanged):
        qtbot.mouseClick(panel.show_mask, LEFT, pos=QtCore.QPoint(5, panel.show_mask.height() // 2))
    assert not panel.show_mask.isChecked()
    assert selected(panel.overlay_for(frame)) == 0


def test_screenshot(qtbot, panel, adapter, frame, tmp_path_factory):
    adapter.set_suit(make_suit())
    qtbot.mouseClick(button(panel, QtWidgets.QRadioButton, "select_red"), LEFT)
    panel.resize(470, 720)
    out = tmp_path_factory.getbasetemp() / "colour_panel.png"
    assert panel.grab().save(str(out))
    ov = panel.overlay_for(frame).astype(float)
    a = ov[..., 3:] / 255.0
    comp = (frame[..., ::-1] * (1 - a) + ov[..., :3] * a).astype(np.uint8).copy()
    h, w = comp.shape[:2]
    img = QtGui.QImage(comp.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888)
    assert img.save(str(tmp_path_factory.getbasetemp() / "colour_overlay.png"))
