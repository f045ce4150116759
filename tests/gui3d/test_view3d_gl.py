"""The 3D preview around a bare session: needs an OpenGL context (Xvfb + Mesa).

Run directly with a display:
``QT_QPA_PLATFORM=xcb DISPLAY=:99 pytest tests/gui3d/test_view3d_gl.py``.
In the default (offscreen) run these skip here and ``test_view3d.py::test_3d_view_under_gl``
runs this file in a child process on the X display.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from app.view3d import JOINT_COLOUR, WARNING_COLOUR, View3D

from .gui3d_fakes import walking_points

pytestmark = pytest.mark.gl
if os.environ.get("QT_QPA_PLATFORM") in ("offscreen", "minimal"):
    pytest.skip(
        "needs an OpenGL display; test_view3d.py::test_3d_view_under_gl runs this file under Xvfb",
        allow_module_level=True,
    )

LEFT = QtCore.Qt.MouseButton.LeftButton
CTRL = QtCore.Qt.KeyboardModifier.ControlModifier
DATA = Path(__file__).resolve().parent.parent / "data" / "bvh"
BACKGROUND = (30, 32, 38)

TINY_BVH = """HIERARCHY
ROOT base
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT arm
  {
    OFFSET 0 50 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT tip
    {
      OFFSET 0 40 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 10 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.1
0 0 0 0 0 0 0 0 0 0 0 0
0 0 0 30 0 0 30 0 0 0 0 0
0 0 0 60 0 0 60 0 0 0 0 0
"""


@pytest.fixture
def gl(qapp) -> None:
    if qapp.platformName() in ("offscreen", "minimal"):
        pytest.skip("needs an OpenGL display")
    ctx, surface = QtGui.QOpenGLContext(), QtGui.QOffscreenSurface()
    surface.create()
    if not (ctx.create() and ctx.makeCurrent(surface)):
        pytest.skip("no OpenGL context on this display")
    ctx.doneCurrent()


@pytest.fixture
def view(qtbot, gl, adapter_3d) -> View3D:
    v = View3D(adapter_3d)
    qtbot.addWidget(v)
    v.resize(820, 520)
    v.show()
    qtbot.waitExposed(v)
    return v


def near(img: np.ndarray, rgba: tuple[float, ...], tol: int = 12) -> int:
    """Pixels of ``img`` within ``tol`` of a colour given as 0..1 floats."""
    target = np.array(rgba[:3]) * 255
    return int((np.abs(img[..., :3].astype(int) - target).max(axis=-1) <= tol).sum())


def type_into(qtbot, spin: QtWidgets.QAbstractSpinBox, text: str) -> None:
    spin.setFocus()
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_A, CTRL)
    qtbot.keyClicks(spin, text)
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)


def choose(qtbot, combo: QtWidgets.QComboBox, text: str) -> None:
    """Select an item of a closed combo by typing its first word (a space would open it)."""
    qtbot.wait(QtWidgets.QApplication.keyboardInputInterval() + 50)  # a fresh search
    combo.setFocus()
    qtbot.keyClicks(combo, text.split()[0])
    assert combo.currentText() == text


def test_draws_the_figure_floor_and_camera(view, adapter_3d, tmp_path_factory):
    img = view.render_image()
    assert img.shape[2] == 4 and img.shape[0] > 200 and img.shape[1] > 200
    colours = np.unique(img[..., :3].reshape(-1, 3), axis=0)
    assert len(colours) > 20  # not one flat colour
    assert near(img, np.array(BACKGROUND) / 255) > 0.5 * img.shape[0] * img.shape[1]
    assert near(img, JOINT_COLOUR) > 16 * 10  # 16 joints of a few pixels each
    assert near(img, WARNING_COLOUR) == 0  # frame 0 has no flagged joint
    assert near(img, (1.0, 0.9, 0.2)) > 20  # the camera's frustum
    out = tmp_path_factory.getbasetemp()
    assert view.grab().save(str(out / "view3d.png"))


def test_follows_frame_changes_and_flags_ambiguous_joints(qtbot, view, adapter_3d):
    first = view.render_image()
    adapter_3d.set_frame(3)  # the frame with an ambiguous elbow and an adjusted knee
    third = view.render_image()
    assert near(third, WARNING_COLOUR) > 10
    assert np.abs(first.astype(int) - third.astype(int)).max() > 50
    adapter_3d.set_frame(12)
    twelfth = view.render_image()
    assert near(twelfth, WARNING_COLOUR) == 0
    assert (np.abs(twelfth.astype(int) - first.astype(int)).max(axis=-1) > 30).sum() > 50


def test_the_cameras_pitch_is_shown_as_the_reconstruction_measured_it(view, adapter_3d):
    pts = walking_points(24)
    pts.meta["camera_pitch_line"] = "camera pitch 18.6° down, roll -0.1°, from 24 vertical lines"
    adapter_3d.session.set_points(pts)
    assert view.pitch_label.text() == "Camera pitch 18.6° down, roll -0.1°, from 24 vertical lines"
    assert view.pitch_label.isVisible()
    adapter_3d.session.set_points(None)
    assert view.pitch_label.text() == ""


def test_a_frame_without_points_draws_no_figure(view, adapter_3d):
    adapter_3d.session.set_points(None)
    img = view.render_image()
    assert near(img, JOINT_COLOUR) == 0


def test_actor_height_is_written_to_the_session(qtbot, view, adapter_3d):
    type_into(qtbot, view.height_spin, "1.62")
    assert adapter_3d.settings.height == pytest.approx(1.62)
    assert adapter_3d.settings_writes == [{"height": pytest.approx(1.62)}]
    # The model's own change shows without being written back.
    adapter_3d.session.set_settings(height=1.5)
    assert view.height_spin.value() == pytest.approx(1.5)
    assert len(adapter_3d.settings_writes) == 1


def test_focal_prior_by_field_of_view_or_focal_length(qtbot, view, adapter_3d):
    assert not view.hfov_spin.isVisible()
    choose(qtbot, view.lens_combo, "Field of view")
    assert view.hfov_spin.isVisible() and not view.focal_spin.isVisible()
    type_into(qtbot, view.hfov_spin, "50")
    s = adapter_3d.settings
    assert (s.hfov_deg, s.focal_mm, s.sensor_mm) == (50.0, None, None)
    assert "f ≈ 686 px" in view.focal_label.text()  # 640 / 2 / tan(25°)

    choose(qtbot, view.lens_combo, "Focal length")
    type_into(qtbot, view.focal_spin, "4.2")
    type_into(qtbot, view.sensor_spin, "5.6")
    s = adapter_3d.settings
    assert (s.hfov_deg, s.focal_mm, s.sensor_mm) == (None, 4.2, 5.6)
    assert "f ≈ 480 px" in view.focal_label.text()  # 4.2 / 5.6 * 640

    choose(qtbot, view.lens_combo, "Automatic")
    s = adapter_3d.settings
    assert (s.hfov_deg, s.focal_mm, s.sensor_mm) == (None, None, None)


def test_rebuild_asks_the_adapter(qtbot, view, adapter_3d):
    qtbot.mouseClick(view.rebuild_button, LEFT)
    assert adapter_3d.reconstructions == 1


def test_open_a_bvh_and_play_it(qtbot, view, monkeypatch, tmp_path_factory):
    path = str(DATA / "walk.bvh")
    monkeypatch.setattr(QtWidgets.QFileDialog, "getOpenFileName", lambda *a, **k: (path, ""))
    with qtbot.waitSignal(view.bvhLoaded):
        qtbot.mouseClick(view.open_bvh_button, LEFT)
    assert view.bvh is not None and view.bvh.n_frames == 344
    assert view.bvh_box.isVisible()
    first = view.render_image()
    assert near(first, (0.5, 1.0, 0.5)) > 16 * 10  # the BVH's joints, in their own colour
    assert near(first, (1.0, 0.9, 0.2)) == 0  # no session camera in BVH mode
    assert view.grab().save(str(tmp_path_factory.getbasetemp() / "view3d_bvh.png"))

    view.bvh_slider.setFocus()
    qtbot.keyClick(view.bvh_slider, QtCore.Qt.Key.Key_PageUp)
    qtbot.keyClick(view.bvh_slider, QtCore.Qt.Key.Key_PageUp)
    assert view.bvh_frame > 0 and f"frame {view.bvh_frame + 1} / 344" in view.bvh_label.text()
    assert np.abs(view.render_image().astype(int) - first.astype(int)).max() > 50

    qtbot.mouseClick(view.play_button, LEFT)
    at = view.bvh_frame
    qtbot.waitUntil(lambda: view.bvh_frame > at + 2, timeout=3000)
    qtbot.mouseClick(view.play_button, LEFT)
    assert not view.play_button.isChecked()

    qtbot.mouseClick(view.close_bvh_button, LEFT)
    assert view.bvh is None and not view.bvh_box.isVisible()
    assert near(view.render_image(), JOINT_COLOUR) > 16 * 10


def test_any_bvh_skeleton_previews(view, tmp_path):
    path = tmp_path / "arm.bvh"
    path.write_text(TINY_BVH)
    assert view.open_bvh(path)
    assert view.bvh.positions.shape == (3, 3, 3)
    assert view.bvh.positions[0, 2, 1] == pytest.approx(0.9)  # 90 cm up, as metres
    assert near(view.render_image(), (0.5, 1.0, 0.5)) > 3 * 10


def test_a_broken_bvh_says_which_line(qtbot, view, tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text(
        TINY_BVH.replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation\n    JOINT tip",
            "CHANNELS 3 Zrotation Xrotation\n    JOINT tip",
        )
    )
    with qtbot.waitSignal(view.errorOccurred):
        assert not view.open_bvh(path)
    assert "line" in view.message.text()
    assert view.bvh is None


def test_on_gui_as_real_adapter(qtbot, gl, tmp_path):
    """The same widget on ``app.session_qt.SessionQt``: names agree, writes reach the model."""
    session_qt = pytest.importorskip("app.session_qt", reason="GUI-A's adapter has not landed")
    from tbha_core.session import Session

    from .gui3d_fakes import FrameList, make_suit

    blank = np.full((480, 640, 3), 128, np.uint8)
    sq = session_qt.SessionQt(Session(suit=make_suit()))
    sq.use_video(FrameList([blank] * 24))
    sq.session.set_points(walking_points(24))
    v = View3D(sq)
    qtbot.addWidget(v)
    v.show()
    qtbot.waitExposed(v)
    assert near(v.render_image(), JOINT_COLOUR) > 16 * 10
    type_into(qtbot, v.height_spin, "1.8")
    assert sq.settings.height == pytest.approx(1.8)
    sq.set_frame(3)
    assert near(v.render_image(), WARNING_COLOUR) > 10
    sq.wait_idle(30000)
    sq.close()
