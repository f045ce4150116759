"""The 3D preview dock: the reconstructed stick figure of the current frame, the camera, a floor.

What this widget needs from the session adapter (GUI-A's ``app/session_qt.py``); the
:class:`View3DSource` Protocol below says it in code:

* signals ``frameChanged(int)``, ``pointsChanged()``, ``settingsChanged()``, ``videoChanged()``;
* ``frame -> int``: the video frame the timeline shows (``Session.frame``);
* ``points -> Points3D | None``, ``camera -> Camera | None`` (``Session.points/camera``; the
  camera drawn is ``points.camera``, else ``camera``);
* ``video -> open video | None`` (anything with ``width``, ``height``: they feed the focal
  prior's pixel value);
* ``settings -> SessionSettings``: ``height`` (m), ``hfov_deg``, ``focal_mm``, ``sensor_mm``;
* ``set_settings(**changes)`` (validated, raises ``InputError``; the adapter re-runs the
  reconstruction by itself) and ``request_reconstruction()`` (the "Rebuild 3D" button).

Axes. Our world is metres, Y up (``tbha_core.camera``); pyqtgraph's GL world is Z up. Every
point goes through :func:`to_gl`: ``(x, y, z) -> (x, -z, y)``, a proper rotation (det +1) of
+90° about X, so handedness is kept, our floor Y = 0 is GL's XY plane (the grid), and an
actor facing +Z faces GL's -Y. The default view looks from the actor's front right.

Writes go only through ``set_settings`` / ``request_reconstruction``; while the adapter
updates the widget (``settingsChanged``) the editors' signals are blocked, so the two never
loop (the napari pattern).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyqtgraph as pg
import pyqtgraph.opengl as gl
from PySide6 import QtCore, QtGui, QtWidgets

from tbha_core.bvh import forward_kinematics, read_bvh
from tbha_core.calibration import focal_prior
from tbha_core.camera import Camera
from tbha_core.errors import TbhaError
from tbha_core.points import PointFlag, Points3D
from tbha_core.skeleton import BONES, N_JOINTS

log = logging.getLogger(__name__)

# pyqtgraph compiles each shader once, in the first GL context it meets: every later view
# (a re-created dock, the tests' many views) must share that context's objects. Qt needs
# this set before the QApplication exists; the main module should import this one first.
if QtCore.QCoreApplication.instance() is None:
    QtCore.QCoreApplication.setAttribute(QtCore.Qt.ApplicationAttribute.AA_ShareOpenGLContexts)

#: Colours (RGBA 0..1) of the figure.
JOINT_COLOUR = (0.35, 0.75, 1.0, 1.0)
WARNING_COLOUR = (1.0, 0.45, 0.0, 1.0)  # depth ambiguous or bone adjusted
INTERPOLATED_COLOUR = (0.7, 0.7, 0.7, 1.0)
BONE_COLOUR = (230, 230, 230, 255)  # 0..255: GLGraphItem passes it to pg.mkColor
CAMERA_COLOUR = (1.0, 0.9, 0.2, 1.0)
BVH_COLOUR = (0.5, 1.0, 0.5, 1.0)
WARNING_FLAGS = PointFlag.AMBIGUOUS | PointFlag.BONE_ADJUSTED

_TO_GL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def to_gl(p: np.ndarray) -> np.ndarray:
    """Our world (metres, Y up) ``(..., 3)`` -> pyqtgraph's GL world (Z up)."""
    return np.asarray(p, dtype=float) @ _TO_GL.T


class View3DSource(Protocol):
    """What :class:`View3D` reads from and writes to the session adapter."""

    frameChanged: Any  # Signal(int)
    pointsChanged: Any  # Signal()
    settingsChanged: Any  # Signal()
    videoChanged: Any  # Signal()

    @property
    def frame(self) -> int: ...
    @property
    def points(self) -> Points3D | None: ...
    @property
    def camera(self) -> Camera | None: ...
    @property
    def video(self) -> Any: ...  # VideoRef | None: .width, .height
    @property
    def settings(self) -> Any: ...  # SessionSettings
    def set_settings(self, **changes: Any) -> None: ...
    def request_reconstruction(self) -> None: ...


def frustum_lines(camera: Camera, depth: float) -> np.ndarray:
    """Line segments ``(20, 3)`` (pairs, our world) of a camera's viewing pyramid ``depth`` deep,
    with a triangle on the image's top edge."""
    w = camera.width or 2 * camera.cx
    h = camera.height or 2 * camera.cy
    c = camera.centre
    corners = []
    for u, v in ((0, 0), (w, 0), (w, h), (0, h)):
        ray = np.array([(u - camera.cx) / camera.f, (v - camera.cy) / camera.f, 1.0])
        corners.append(c + depth * (camera.R.T @ ray))
    seg = []
    for k in range(4):
        seg += [c, corners[k], corners[k], corners[(k + 1) % 4]]
    # A small triangle on the image's top edge says which way is up in the picture.
    tl, tr, bl = corners[0], corners[1], corners[3]
    apex = (tl + tr) / 2 + 0.3 * (tl - bl)
    a, b = tl + 0.3 * (tr - tl), tl + 0.7 * (tr - tl)
    seg += [a, apex, apex, b]
    return np.array(seg)


@dataclass(frozen=True, slots=True)
class BvhPreview:
    """A BVH file ready to play: positions ``(F, J, 3)`` metres, Y up; bones ``(B, 2)``."""

    path: Path
    positions: np.ndarray
    bones: np.ndarray
    fps: float

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])


def load_bvh_preview(path: str | Path) -> BvhPreview:
    """Any BVH for preview: a human one as our 16 joints (``motion_io.load_motion``: metres,
    floor at 0); any other skeleton with all its joints, its size guessed from its extent."""
    from tbha_core.motion_io import load_motion

    path = Path(path)
    try:
        motion = load_motion(path)
        return BvhPreview(path, motion.positions, np.array(BONES), motion.fps)
    except TbhaError as exc:
        log.info("%s is not a human skeleton we know (%s); showing its own joints", path, exc)
    bvh = read_bvh(path)  # raises BvhError naming the line
    pos = forward_kinematics(bvh)
    extent = float(np.nanmax(np.ptp(pos.reshape(-1, 3), axis=0))) if pos.size else 1.0
    scale = 0.01 if extent > 20 else (0.0254 if extent > 4 else 1.0)  # cm, inches, metres
    pos = pos * scale
    pos[..., 1] -= np.nanmin(pos[..., 1])
    bones = np.array([(p, j) for j, p in enumerate(bvh.parents) if p >= 0], dtype=int).reshape(
        -1, 2
    )
    return BvhPreview(path, pos, bones, float(bvh.fps))


class View3D(QtWidgets.QWidget):
    """3D stick figure of the current frame with the camera, and the reconstruction's priors.

    Also plays any BVH file (``open_bvh``) in the same view, with its own play controls.
    """

    bvhLoaded = QtCore.Signal(str)
    errorOccurred = QtCore.Signal(str)

    def __init__(self, adapter: View3DSource, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.adapter = adapter
        self.bvh: BvhPreview | None = None
        self._bvh_row = 0
        self._has_points = False
        self._build_view()
        self._build_panel()
        # The controls sit beside the view in a wide widget, below it in a tall dock.
        self.splitter = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        self.splitter.setChildrenCollapsible(False)
        self.splitter.addWidget(self.view)
        self.splitter.addWidget(self.panel)
        self.splitter.setStretchFactor(0, 1)
        self.splitter.setStretchFactor(1, 0)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.splitter)
        self._play_timer = QtCore.QTimer(self)
        self._play_timer.timeout.connect(self._advance_bvh)
        adapter.frameChanged.connect(self._on_frame)
        adapter.pointsChanged.connect(self._on_points)
        adapter.settingsChanged.connect(self._on_settings)
        adapter.videoChanged.connect(self._on_video)
        self._on_settings()
        self._on_points()

    def resizeEvent(self, event: QtGui.QResizeEvent) -> None:
        wide = event.size().width() > 1.3 * event.size().height()
        orientation = QtCore.Qt.Orientation.Horizontal if wide else QtCore.Qt.Orientation.Vertical
        if self.splitter.orientation() != orientation:
            self.splitter.setOrientation(orientation)
        super().resizeEvent(event)

    # -- construction ----------------------------------------------------------------------
    def _build_view(self) -> None:
        self.view = gl.GLViewWidget()
        self.view.setMinimumSize(240, 240)
        self.view.setBackgroundColor(pg.mkColor(30, 32, 38))
        self.grid = gl.GLGridItem(color=(255, 255, 255, 60))
        self.grid.setSize(10, 10)
        self.grid.setSpacing(0.5, 0.5)
        self.view.addItem(self.grid)
        self.figure = gl.GLGraphItem(edgeColor=BONE_COLOUR, edgeWidth=3.0)
        self.figure.setGLOptions("opaque")
        self.view.addItem(self.figure)
        self.frustum = gl.GLLinePlotItem(mode="lines", color=CAMERA_COLOUR, width=2.0)
        self.frustum.setGLOptions("opaque")  # the default is additive: colours would shift
        self.view.addItem(self.frustum)
        self.reset_view()

    def _build_panel(self) -> None:
        self.panel = QtWidgets.QWidget()
        form = self._form = QtWidgets.QFormLayout(self.panel)
        self.height_spin = QtWidgets.QDoubleSpinBox(
            decimals=2,
            minimum=0.5,
            maximum=2.8,
            singleStep=0.01,
            suffix=" m",
            keyboardTracking=False,
        )
        self.height_spin.setToolTip("Actor's stature: scales the bone-length prior")
        form.addRow("Actor height", self.height_spin)
        self.lens_combo = QtWidgets.QComboBox()
        self.lens_combo.addItems(["Automatic", "Field of view", "Focal length"])
        self.lens_combo.setToolTip(
            "Prior on the camera's focal length (a phone's default if automatic)"
        )
        form.addRow("Lens", self.lens_combo)
        self.hfov_spin = QtWidgets.QDoubleSpinBox(
            decimals=1, minimum=1.0, maximum=170.0, value=60.0, suffix=" °", keyboardTracking=False
        )
        self.hfov_spin.setToolTip("Horizontal field of view over the image width")
        form.addRow("Field of view", self.hfov_spin)
        self.focal_spin = QtWidgets.QDoubleSpinBox(
            decimals=1,
            minimum=1.0,
            maximum=2000.0,
            value=28.0,
            suffix=" mm",
            keyboardTracking=False,
        )
        form.addRow("Focal length", self.focal_spin)
        self.sensor_spin = QtWidgets.QDoubleSpinBox(
            decimals=2, minimum=0.0, maximum=100.0, value=0.0, suffix=" mm", keyboardTracking=False
        )
        self.sensor_spin.setSpecialValueText("35 mm equiv.")
        self.sensor_spin.setToolTip(
            "Sensor width along the image's long side; 0 = focal is 35 mm-equivalent"
        )
        form.addRow("Sensor width", self.sensor_spin)
        self.focal_label = QtWidgets.QLabel(wordWrap=True)
        form.addRow(self.focal_label)
        # how far the camera looks down, as the reconstruction measured it (tbha_core.vertical)
        self.pitch_label = QtWidgets.QLabel(wordWrap=True)
        form.addRow(self.pitch_label)
        self.legend = QtWidgets.QLabel(
            "<span style='color:#5bf'>●</span> joint &nbsp; "
            "<span style='color:#f70'>●</span> depth ambiguous / bone adjusted"
        )
        form.addRow(self.legend)
        self.reset_button = QtWidgets.QPushButton("Reset view")
        self.reset_button.clicked.connect(self.reset_view)
        form.addRow(self.reset_button)
        self.rebuild_button = QtWidgets.QPushButton("Rebuild 3D")
        self.rebuild_button.setToolTip("Calibrate and reconstruct again from the current tracks")
        self.rebuild_button.clicked.connect(lambda: self.adapter.request_reconstruction())
        form.addRow(self.rebuild_button)
        self.open_bvh_button = QtWidgets.QPushButton("Open BVH…")
        self.open_bvh_button.clicked.connect(self._browse_bvh)
        form.addRow(self.open_bvh_button)
        self.bvh_box = QtWidgets.QGroupBox("BVH preview")
        b = QtWidgets.QGridLayout(self.bvh_box)
        self.play_button = QtWidgets.QToolButton(text="Play", checkable=True)
        self.play_button.toggled.connect(self._toggle_play)
        self.bvh_slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.bvh_slider.valueChanged.connect(self._show_bvh_row)
        self.bvh_label = QtWidgets.QLabel()
        self.close_bvh_button = QtWidgets.QPushButton("Back to session")
        self.close_bvh_button.clicked.connect(self.close_bvh)
        b.addWidget(self.play_button, 0, 0)
        b.addWidget(self.bvh_slider, 0, 1)
        b.addWidget(self.bvh_label, 1, 0, 1, 2)
        b.addWidget(self.close_bvh_button, 2, 0, 1, 2)
        self.bvh_box.setVisible(False)
        form.addRow(self.bvh_box)
        self.message = QtWidgets.QLabel(wordWrap=True)
        self.message.setStyleSheet("color: #c33")
        form.addRow(self.message)
        self.height_spin.valueChanged.connect(self._height_edited)
        self.lens_combo.currentIndexChanged.connect(self._lens_edited)
        for spin in (self.hfov_spin, self.focal_spin, self.sensor_spin):
            spin.valueChanged.connect(self._lens_edited)

    # -- the session -> the view -----------------------------------------------------------
    def _on_settings(self) -> None:
        s = self.adapter.settings
        editors = (
            self.height_spin,
            self.lens_combo,
            self.hfov_spin,
            self.focal_spin,
            self.sensor_spin,
        )
        for w in editors:
            w.blockSignals(True)
        try:
            self.height_spin.setValue(float(s.height))
            if s.hfov_deg is not None:
                self.lens_combo.setCurrentIndex(1)
                self.hfov_spin.setValue(float(s.hfov_deg))
            elif s.focal_mm is not None:
                self.lens_combo.setCurrentIndex(2)
                self.focal_spin.setValue(float(s.focal_mm))
                self.sensor_spin.setValue(float(s.sensor_mm or 0.0))
            else:
                self.lens_combo.setCurrentIndex(0)
        finally:
            for w in editors:
                w.blockSignals(False)
        self._show_lens_editors()
        self._update_focal_label()

    def _on_points(self) -> None:
        pts = self.adapter.points
        line = pts.meta.get("camera_pitch_line", "") if pts is not None else ""
        self.pitch_label.setText(str(line)[:1].upper() + str(line)[1:])
        if self.bvh is None:
            if not self._has_points and self.adapter.points is not None:
                self.reset_view()  # first result: frame it
            self._has_points = self.adapter.points is not None
            self._draw_session_frame()
            self._draw_camera()

    def _on_video(self) -> None:
        self._update_focal_label()

    def _on_frame(self, _frame: int) -> None:
        if self.bvh is None:
            self._draw_session_frame()

    def _session_camera(self) -> Camera | None:
        pts = self.adapter.points
        return pts.camera if pts is not None and pts.camera is not None else self.adapter.camera

    def _draw_session_frame(self) -> None:
        pts = self.adapter.points
        row = self._row_of(pts, self.adapter.frame) if pts is not None else None
        if pts is None or row is None:
            self._draw_figure(np.full((N_JOINTS, 3), np.nan), np.array(BONES), None)
            return
        self._draw_figure(pts.xyz[row], np.array(BONES), pts.flags[row])

    @staticmethod
    def _row_of(pts: Points3D, frame: int) -> int | None:
        i = int(np.searchsorted(pts.frames, frame))
        return i if i < pts.n_frames and pts.frames[i] == frame else None

    def _draw_figure(
        self,
        xyz: np.ndarray,
        bones: np.ndarray,
        flags: np.ndarray | None,
        colour: tuple[float, float, float, float] = JOINT_COLOUR,
    ) -> None:
        ok = np.all(np.isfinite(xyz), axis=1)
        index = np.cumsum(ok) - 1
        keep = [(index[a], index[b]) for a, b in bones if ok[a] and ok[b]]
        colours = np.tile(np.array(colour, dtype=np.float32), (len(xyz), 1))
        if flags is not None:
            colours[(flags & PointFlag.INTERPOLATED) != 0] = INTERPOLATED_COLOUR
            colours[(flags & WARNING_FLAGS) != 0] = WARNING_COLOUR
        if not ok.any():
            self.figure.setVisible(False)
            return
        self.figure.setVisible(True)
        self.figure.setData(
            nodePositions=to_gl(xyz[ok]).astype(np.float32),
            edges=np.array(keep, dtype=np.uint32).reshape(-1, 2),
            nodeColor=colours[ok],
            nodeSize=10.0,
        )

    def _draw_camera(self) -> None:
        cam = self._session_camera()
        if cam is None or self.bvh is not None:
            self.frustum.setVisible(False)
            return
        pts = self.adapter.points
        target = (
            np.nanmedian(pts.xyz[:, 0], axis=0) if pts is not None and pts.n_frames else np.zeros(3)
        )
        dist = float(np.linalg.norm(target - cam.centre)) if np.all(np.isfinite(target)) else 3.0
        self.frustum.setData(pos=to_gl(frustum_lines(cam, float(np.clip(0.15 * dist, 0.15, 1.0)))))
        self.frustum.setVisible(True)

    def reset_view(self) -> None:
        """Look at the actor from the front right (GL's -Y is the actor's front)."""
        xyz = self.bvh.positions if self.bvh is not None else None
        if xyz is None and self.adapter.points is not None:
            xyz = self.adapter.points.xyz
        centre = np.array([0.0, 0.9, 0.0])
        if xyz is not None and np.isfinite(xyz).any():
            centre = np.nanmedian(xyz.reshape(-1, 3), axis=0)
        x, y, z = to_gl(centre)
        self.view.setCameraPosition(
            pos=QtGui.QVector3D(float(x), float(y), float(z)),
            distance=5.5,
            elevation=15.0,
            azimuth=-60.0,
        )

    # -- the view -> the session -----------------------------------------------------------
    def _write_settings(self, **changes: Any) -> None:
        try:
            self.adapter.set_settings(**changes)
        except TbhaError as exc:  # the session validates too (e.g. a height out of range)
            self.message.setText(str(exc))

    def _height_edited(self, value: float) -> None:
        self._write_settings(height=float(value))

    def _lens_values(self) -> dict[str, float | None]:
        mode = self.lens_combo.currentIndex()
        sensor = self.sensor_spin.value()
        return {
            "hfov_deg": self.hfov_spin.value() if mode == 1 else None,
            "focal_mm": self.focal_spin.value() if mode == 2 else None,
            "sensor_mm": (sensor if sensor > 0 else None) if mode == 2 else None,
        }

    def _lens_edited(self, *_: object) -> None:
        self._show_lens_editors()
        if not self._update_focal_label():
            return
        self._write_settings(**self._lens_values())

    def _show_lens_editors(self) -> None:
        mode = self.lens_combo.currentIndex()
        form = self._form
        form.setRowVisible(self.hfov_spin, mode == 1)
        form.setRowVisible(self.focal_spin, mode == 2)
        form.setRowVisible(self.sensor_spin, mode == 2)

    def _update_focal_label(self) -> bool:
        """Show the focal length the prior gives; False (and the reason) if it is invalid."""
        video = self.adapter.video
        size = (int(video.width), int(video.height)) if video is not None else None
        if not size:
            self.focal_label.setText("")
            self.message.setText("")
            return True
        try:
            prior = focal_prior(size[0], size[1], **self._lens_values())
        except TbhaError as exc:
            self.message.setText(str(exc))
            return False
        hfov = np.degrees(2 * np.arctan2(size[0] / 2, prior.focal_px))
        self.focal_label.setText(
            f"f ≈ {prior.focal_px:.0f} px (hfov {hfov:.0f}° over {size[0]} px)"
        )
        self.message.setText("")
        return True

    # -- BVH preview -----------------------------------------------------------------------
    def _browse_bvh(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, "Open BVH", "", "BVH files (*.bvh);;All files (*)"
        )
        if path:
            self.open_bvh(path)

    def open_bvh(self, path: str | Path) -> bool:
        """Preview a BVH file in this view; False (message shown) if it cannot be read."""
        try:
            preview = load_bvh_preview(path)
        except TbhaError as exc:
            self.message.setText(str(exc))
            self.errorOccurred.emit(str(exc))
            return False
        self.bvh = preview
        self.message.setText("")
        self.bvh_box.setTitle(f"BVH preview: {preview.path.name}")
        self.bvh_slider.blockSignals(True)
        self.bvh_slider.setRange(0, preview.n_frames - 1)
        self.bvh_slider.setValue(0)
        self.bvh_slider.blockSignals(False)
        self.bvh_box.setVisible(True)
        self._play_timer.setInterval(max(1, int(round(1000.0 / max(preview.fps, 1e-3)))))
        self.frustum.setVisible(False)
        self._show_bvh_row(0)
        self.reset_view()
        self.bvhLoaded.emit(str(preview.path))
        return True

    def close_bvh(self) -> None:
        """Leave BVH preview: show the session's reconstruction again."""
        self.play_button.setChecked(False)
        self.bvh = None
        self.bvh_box.setVisible(False)
        self._on_points()
        self.reset_view()

    @property
    def bvh_frame(self) -> int:
        return self._bvh_row

    def _show_bvh_row(self, row: int) -> None:
        if self.bvh is None:
            return
        self._bvh_row = int(row)
        self._draw_figure(self.bvh.positions[row], self.bvh.bones, None, BVH_COLOUR)
        self.bvh_label.setText(f"frame {row + 1} / {self.bvh.n_frames} at {self.bvh.fps:g} fps")

    def _toggle_play(self, on: bool) -> None:
        self.play_button.setText("Pause" if on else "Play")
        if on and self.bvh is not None:
            self._play_timer.start()
        else:
            self._play_timer.stop()

    def _advance_bvh(self) -> None:
        if self.bvh is not None:
            self.bvh_slider.setValue((self._bvh_row + 1) % self.bvh.n_frames)

    # -- pictures --------------------------------------------------------------------------
    def render_image(self) -> np.ndarray:
        """The 3D view as it is drawn now: ``(H, W, 4)`` uint8 RGBA."""
        img = self.view.grabFramebuffer().convertToFormat(QtGui.QImage.Format.Format_RGBA8888)
        w, h = img.width(), img.height()
        buf = np.frombuffer(img.constBits(), dtype=np.uint8, count=img.sizeInBytes())
        return buf.reshape(h, img.bytesPerLine())[:, : 4 * w].reshape(h, w, 4).copy()
