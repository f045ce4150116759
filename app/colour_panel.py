"""The colour-block panel: the suit's colours, picking them from the video, the live mask.

What this panel needs from the session adapter (GUI-A's ``app/session_qt.py``); the
:class:`ColourPanelSource` Protocol below says it in code:

* signals ``suitChanged()``, ``frameChanged(int)``, ``settingsChanged()``, ``videoChanged()``;
* ``suit -> tbha_core.suit.Suit``; ``set_suit(suit)`` (the only way the panel changes it);
* ``frame -> int``, ``video`` (None when no clip is open) and ``frame_image(index)``: frame
  ``index`` as BGR uint8 (H, W, 3), raising ``TbhaError`` when there is no video;
* ``settings.tracker -> TrackerOptions`` (``SessionSettings``); ``set_settings(tracker=...)``.

What the video view uses of the panel:

* ``pickingChanged(bool)``: a colour's "Pick" is armed (True) or not; while armed, a click on
  the video calls ``pick_at(x, y)`` with image pixels (origin at the top-left pixel's centre);
* ``overlayChanged()``: the mask changed (colour, tolerance, suit or frame);
  ``overlay_for(frame_bgr)`` then gives the RGBA uint8 (H, W, 4) image to draw over the frame.

Colours follow method.md §2: a click samples the fabric's white-light sRGB
(``colour.sample_fabric_rgb``) into the suit; the overlay is the membership of the tracker's
initial model of the selected colour (``tracking.initial_models`` at the tolerance), under
the frame's own white (``colour.estimate_white``). The tolerance slider previews while dragged
(``toleranceChanging``) and is written to ``TrackerOptions.tolerance`` on release
(``toleranceChanged``), like pyqtgraph's ``ColorButton`` ``sigColorChanging``/``Changed``.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any, Protocol

import cv2
import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from tbha_core.colour import (
    Chroma,
    binary_mask,
    chroma,
    estimate_white,
    membership,
    sample_fabric_rgb,
)
from tbha_core.errors import SuitError, TbhaError
from tbha_core.skeleton import JOINTS
from tbha_core.suit import BLACK, Suit, load_suit, save_suit
from tbha_core.tracking import TrackerOptions, initial_models

#: Tolerance slider: 0..100 maps to a spread factor 4 ** ((v - 50) / 50), i.e. 0.25x .. 4x.
SLIDER_STEPS = 100
#: Overlay opacity of a pixel the model selects (membership >= min_t; its outline is opaque);
#: weaker members fade out below it.
SELECTED_ALPHA = 150
#: Two worn colours closer than this in (r, g) are hard to tell apart (Suit.closest_colours).
CLOSE_COLOURS = 0.1

log = logging.getLogger(__name__)


def tolerance_to_slider(factor: float) -> int:
    v = 50.0 + 50.0 * np.log(max(factor, 1e-6)) / np.log(4.0)
    return int(np.clip(round(v), 0, SLIDER_STEPS))


def slider_to_tolerance(value: int) -> float:
    return float(4.0 ** ((value - 50) / 50.0))


class ColourPanelSource(Protocol):
    """What :class:`ColourPanel` reads from and writes to the session adapter."""

    suitChanged: Any  # Signal()
    frameChanged: Any  # Signal(int)
    settingsChanged: Any  # Signal()
    videoChanged: Any  # Signal()

    @property
    def suit(self) -> Suit: ...
    @property
    def settings(self) -> Any: ...  # .tracker: TrackerOptions
    @property
    def frame(self) -> int: ...
    @property
    def video(self) -> Any: ...
    def frame_image(self, index: int) -> np.ndarray: ...
    def set_suit(self, suit: Suit) -> None: ...
    def set_settings(self, **changes: Any) -> None: ...


def suit_colour_names(suit: Suit) -> list[str]:
    """The suit's colours in its order, plus ``black`` if a joint wears it unlisted."""
    names = list(suit.colours)
    if BLACK not in names and BLACK in suit.joints.values():
        names.append(BLACK)
    return names


class _ColourRow:
    """One colour: select (radio), swatch (editable), the joints wearing it, Pick."""

    def __init__(
        self, panel: ColourPanel, name: str, grid: QtWidgets.QGridLayout, row: int
    ) -> None:
        self.name = name
        self.select = QtWidgets.QRadioButton(name)
        self.swatch = pg.ColorButton(color=(0, 0, 0))
        self.swatch.setFixedSize(40, 22)
        self.swatch.setToolTip(f"{name}: nominal white-light colour; click to edit")
        self.joints = QtWidgets.QLabel()
        self.pick = QtWidgets.QToolButton(text="Pick", checkable=True)
        self.select.setObjectName(f"select_{name}")
        self.swatch.setObjectName(f"swatch_{name}")
        self.pick.setObjectName(f"pick_{name}")
        self.pick.setToolTip(f"Then click on a {name} block in the video to sample its colour")
        dark = name == BLACK
        self.swatch.setEnabled(not dark)
        self.pick.setEnabled(not dark)
        if dark:
            self.pick.setToolTip("The head's black is found by darkness; nothing to pick")
        for col, w in enumerate((self.select, self.swatch, self.joints, self.pick)):
            grid.addWidget(w, row, col)
        self.select.toggled.connect(lambda on: on and panel.select_colour(name))
        self.pick.toggled.connect(lambda on: panel._pick_toggled(name, on))
        self.swatch.sigColorChanging.connect(lambda b: panel._swatch_changing(name, b))
        self.swatch.sigColorChanged.connect(lambda b: panel._swatch_changed(name, b))

    def show(self, suit: Suit) -> None:
        rgb = suit.colours.get(self.name, (0, 0, 0))
        self.swatch.blockSignals(True)
        self.swatch.setColor(rgb)
        self.swatch.blockSignals(False)
        worn = suit.joints_wearing(self.name)
        self.joints.setText(", ".join(worn) if worn else "(unused)")

    def widgets(self) -> tuple[QtWidgets.QWidget, ...]:
        return (self.select, self.swatch, self.joints, self.pick)


class ColourPanel(QtWidgets.QWidget):
    """The suit's colours with live mask preview, the joint-to-colour map, suit profiles."""

    pickingChanged = QtCore.Signal(bool)
    overlayChanged = QtCore.Signal()
    selectedColourChanged = QtCore.Signal(str)
    toleranceChanging = QtCore.Signal(float)
    toleranceChanged = QtCore.Signal(float)

    def __init__(self, adapter: ColourPanelSource, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.adapter = adapter
        self._rows: dict[str, _ColourRow] = {}
        self._selected: str | None = None
        self._armed: str | None = None
        self._preview_rgb: dict[str, tuple[int, int, int]] = {}
        self._tolerance = float(adapter.settings.tracker.tolerance)
        self._cache: tuple[np.ndarray, Chroma, float] | None = None
        lay = QtWidgets.QVBoxLayout(self)
        self.colour_box = QtWidgets.QGroupBox("Block colours")
        self._grid = QtWidgets.QGridLayout(self.colour_box)
        lay.addWidget(self.colour_box)
        self.select_group = QtWidgets.QButtonGroup(self)
        self.show_mask = QtWidgets.QCheckBox("Show mask over the video", checked=True)
        self.show_mask.toggled.connect(lambda _on: self.overlayChanged.emit())
        lay.addWidget(self.show_mask)
        tol = QtWidgets.QHBoxLayout()
        tol.addWidget(QtWidgets.QLabel("Tolerance"))
        self.tolerance_slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.tolerance_slider.setObjectName("tolerance")
        self.tolerance_slider.setRange(0, SLIDER_STEPS)
        self.tolerance_slider.setPageStep(10)
        self.tolerance_slider.setToolTip(
            "Widen or narrow every colour model (preview while dragging)"
        )
        self.tolerance_label = QtWidgets.QLabel()
        tol.addWidget(self.tolerance_slider, 1)
        tol.addWidget(self.tolerance_label)
        lay.addLayout(tol)
        gaps = QtWidgets.QHBoxLayout()
        gaps.addWidget(QtWidgets.QLabel("Fill gaps up to"))
        self.fill_gaps = QtWidgets.QSpinBox()
        self.fill_gaps.setObjectName("fill_gaps")
        self.fill_gaps.setRange(0, 300)
        self.fill_gaps.setSuffix(" frames")
        self.fill_gaps.setSpecialValueText("off")
        self.fill_gaps.setToolTip(
            "A block missing for at most this many frames between two sightings is filled in "
            "(interpolated, shown violet on the timeline); longer gaps stay missing. "
            "Applies at the next Track."
        )
        self.fill_gaps.setValue(int(adapter.settings.tracker.fill_gaps))
        self.fill_gaps.valueChanged.connect(self._commit_fill_gaps)
        gaps.addWidget(self.fill_gaps, 1)
        lay.addLayout(gaps)
        self.message = QtWidgets.QLabel(wordWrap=True)
        lay.addWidget(self.message)
        self.joint_box = QtWidgets.QGroupBox("Joint colours")
        jgrid = QtWidgets.QGridLayout(self.joint_box)
        self.joint_combos: dict[str, QtWidgets.QComboBox] = {}
        for i, joint in enumerate(JOINTS):
            combo = QtWidgets.QComboBox()
            combo.setObjectName(f"joint_{joint}")
            combo.currentTextChanged.connect(lambda _t, j=joint: self._joint_edited(j))
            self.joint_combos[joint] = combo
            jgrid.addWidget(QtWidgets.QLabel(joint), i // 2, 2 * (i % 2))
            jgrid.addWidget(combo, i // 2, 2 * (i % 2) + 1)
        self.suit_error = QtWidgets.QLabel(wordWrap=True)
        self.suit_error.setStyleSheet("color: #c22")
        self.suit_error.setVisible(False)
        jgrid.addWidget(self.suit_error, 8, 0, 1, 4)
        self.revert_button = QtWidgets.QPushButton("Revert to the session's suit")
        self.revert_button.setVisible(False)
        self.revert_button.clicked.connect(self._on_suit)
        jgrid.addWidget(self.revert_button, 9, 0, 1, 4)
        lay.addWidget(self.joint_box)
        files = QtWidgets.QHBoxLayout()
        self.load_button = QtWidgets.QPushButton("Load profile…")
        self.save_button = QtWidgets.QPushButton("Save profile…")
        self.load_button.clicked.connect(self._load_profile)
        self.save_button.clicked.connect(self._save_profile)
        files.addWidget(self.load_button)
        files.addWidget(self.save_button)
        lay.addLayout(files)
        lay.addStretch(1)
        self.tolerance_slider.valueChanged.connect(self._tolerance_moved)
        self.tolerance_slider.sliderReleased.connect(self._commit_tolerance)
        adapter.suitChanged.connect(self._on_suit)
        adapter.settingsChanged.connect(self._on_settings)
        adapter.frameChanged.connect(lambda _f: self.overlayChanged.emit())
        adapter.videoChanged.connect(lambda: self.overlayChanged.emit())
        self._on_suit()
        self._on_settings()

    # -- public ----------------------------------------------------------------------------
    @property
    def selected_colour(self) -> str | None:
        return self._selected

    @property
    def picking(self) -> str | None:
        """The colour whose Pick is armed, or None."""
        return self._armed

    @property
    def tolerance(self) -> float:
        """The tolerance shown (while dragging, not yet in the session)."""
        return self._tolerance

    def select_colour(self, name: str) -> None:
        """Show ``name``'s mask in the overlay."""
        if name not in self._rows or name == self._selected:
            return
        self._selected = name
        self._rows[name].select.setChecked(True)
        self.selectedColourChanged.emit(name)
        self.overlayChanged.emit()

    @QtCore.Slot(float, float)
    def pick_at(self, x: float, y: float) -> bool:
        """Sample the armed colour from the current frame around image pixel (x, y).

        Returns True if the suit took the new colour; otherwise the reason is shown in the
        panel and picking stays armed so the user can click again.
        """
        name = self._armed
        if name is None:
            return False
        frame = self.current_image()
        if frame is None:
            self._say("Open a video first: there is no frame to pick from.", error=True)
            return False
        try:
            rgb = sample_fabric_rgb(frame, x, y)
            suit = self.adapter.suit.with_colour(name, rgb)
            initial_models(suit)  # a colour the tracker cannot use is refused here
        except (ValueError, TbhaError) as exc:
            self._say(f"{name}: {exc}", error=True)
            return False
        self._set_armed(None)
        self.adapter.set_suit(suit)
        self.select_colour(name)
        note = f"{name} sampled at ({x:.0f}, {y:.0f}): RGB {rgb[0]}, {rgb[1]}, {rgb[2]}."
        a, b, d = suit.closest_colours()
        if d < CLOSE_COLOURS:
            note += f" Warning: {a} and {b} are close (distance {d:.2f}); blocks may be confused."
        self._say(note)
        self.overlayChanged.emit()
        return True

    def current_image(self) -> np.ndarray | None:
        """The session's current frame (BGR), or None without a video."""
        if self.adapter.video is None:
            return None
        try:
            return self.adapter.frame_image(self.adapter.frame)
        except TbhaError:
            return None

    def mask_for(self, frame_bgr: np.ndarray) -> np.ndarray:
        """Soft membership ``(H, W)`` float32 of the selected colour (zeros if none)."""
        h, w = frame_bgr.shape[:2]
        if self._selected is None:
            return np.zeros((h, w), np.float32)
        model = self._model(self._selected)
        c, white = self._chroma(frame_bgr)
        return membership(model, c, white)

    def overlay_for(self, frame_bgr: np.ndarray) -> np.ndarray:
        """RGBA uint8 ``(H, W, 4)``: the selected colour's pixels tinted, the rest transparent.

        Pixels the model selects (membership >= its ``min_t``, what blob finding counts) have
        alpha >= :data:`SELECTED_ALPHA` (their outline opaque); weaker members fade out. The
        tint is the colour's complement, so it stands out over the block itself, and the
        outline tells a marked block from a real block of the tint's colour.
        """
        h, w = frame_bgr.shape[:2]
        out = np.zeros((h, w, 4), np.uint8)
        if self._selected is None or not self.show_mask.isChecked():
            return out
        model = self._model(self._selected)
        weights = self.mask_for(frame_bgr)
        mask = binary_mask(model, weights)
        edge = (mask > 0) & (cv2.erode(mask, np.ones((3, 3), np.uint8)) == 0)
        alpha = np.where(mask > 0, SELECTED_ALPHA, 0.4 * SELECTED_ALPHA * weights / model.min_t)
        alpha[edge] = 255
        out[..., :3] = self._tint(self._selected)
        out[..., 3] = np.clip(alpha, 0, 255).astype(np.uint8)
        return out

    # -- models ----------------------------------------------------------------------------
    def _preview_suit(self) -> Suit:
        suit = self.adapter.suit
        for name, rgb in self._preview_rgb.items():
            try:
                suit = suit.with_colour(name, rgb)
            except SuitError:
                pass
        return suit

    def _model(self, name: str) -> Any:
        try:
            return initial_models(self._preview_suit(), self._tolerance)[name]
        except ValueError:  # a preview colour too close to white: show the session's
            return initial_models(self.adapter.suit, self._tolerance)[name]

    def _chroma(self, frame: np.ndarray) -> tuple[Chroma, float]:
        if self._cache is not None and self._cache[0] is frame:
            return self._cache[1], self._cache[2]
        gains, white = estimate_white(frame)
        c = chroma(frame, gains)
        self._cache = (frame, c, white)
        return c, white

    def _tint(self, name: str) -> tuple[int, int, int]:
        if name == BLACK:
            return (255, 255, 0)
        r, g, b = self._preview_suit().colours[name]
        comp = np.array([255 - r, 255 - g, 255 - b], float)
        comp = comp * (255.0 / max(comp.max(), 1.0))
        return (int(comp[0]), int(comp[1]), int(comp[2]))

    # -- the session -> the panel ----------------------------------------------------------
    def _on_suit(self) -> None:
        suit = self.adapter.suit
        names = suit_colour_names(suit)
        if list(self._rows) != names:
            self._rebuild_rows(names)
        for row in self._rows.values():
            row.show(suit)
        for joint, combo in self.joint_combos.items():
            combo.blockSignals(True)
            combo.clear()
            combo.addItems(names)
            combo.setCurrentText(suit.joints[joint])
            combo.setStyleSheet("")
            combo.blockSignals(False)
        self.suit_error.setVisible(False)
        self.revert_button.setVisible(False)
        self._preview_rgb.clear()
        self.overlayChanged.emit()

    def _rebuild_rows(self, names: list[str]) -> None:
        self._set_armed(None)
        for row in self._rows.values():
            self.select_group.removeButton(row.select)
            for w in row.widgets():
                w.deleteLater()
        self._rows = {name: _ColourRow(self, name, self._grid, i) for i, name in enumerate(names)}
        for row in self._rows.values():
            self.select_group.addButton(row.select)
        keep = self._selected if self._selected in self._rows else (names[0] if names else None)
        self._selected = None
        if keep is not None:
            self.select_colour(keep)

    def _on_settings(self) -> None:
        gaps = int(self.adapter.settings.tracker.fill_gaps)
        if self.fill_gaps.value() != gaps:
            self.fill_gaps.blockSignals(True)
            self.fill_gaps.setValue(gaps)
            self.fill_gaps.blockSignals(False)
        if self.tolerance_slider.isSliderDown():
            return
        tol = float(self.adapter.settings.tracker.tolerance)
        self.tolerance_slider.blockSignals(True)
        self.tolerance_slider.setValue(tolerance_to_slider(tol))
        self.tolerance_slider.blockSignals(False)
        changed = tol != self._tolerance
        self._tolerance = tol
        self.tolerance_label.setText(f"×{tol:.2f}")
        if changed:
            self.overlayChanged.emit()

    # -- the panel -> the session ----------------------------------------------------------
    def _tolerance_moved(self, value: int) -> None:
        self._tolerance = slider_to_tolerance(value)
        self.tolerance_label.setText(f"×{self._tolerance:.2f}")
        self.toleranceChanging.emit(self._tolerance)
        self.overlayChanged.emit()
        if not self.tolerance_slider.isSliderDown():  # keyboard, wheel, click on the groove
            self._commit_tolerance()

    def _commit_tolerance(self) -> None:
        tol = slider_to_tolerance(self.tolerance_slider.value())
        tracker: TrackerOptions = self.adapter.settings.tracker
        if tol != tracker.tolerance:
            self.adapter.set_settings(tracker=replace(tracker, tolerance=tol))
        self.toleranceChanged.emit(tol)

    def _commit_fill_gaps(self, frames: int) -> None:
        tracker: TrackerOptions = self.adapter.settings.tracker
        if frames != tracker.fill_gaps:
            self.adapter.set_settings(tracker=replace(tracker, fill_gaps=int(frames)))

    def _pick_toggled(self, name: str, on: bool) -> None:
        if on:
            self._set_armed(name)
            self.select_colour(name)
            self._say(f"Click on a {name} block in the video.")
        elif self._armed == name:
            self._set_armed(None)

    def _set_armed(self, name: str | None) -> None:
        was = self._armed
        self._armed = name
        for other, row in self._rows.items():
            row.pick.blockSignals(True)
            row.pick.setChecked(other == name)
            row.pick.blockSignals(False)
        if (was is None) != (name is None):
            self.pickingChanged.emit(name is not None)

    def _swatch_changing(self, name: str, button: pg.ColorButton) -> None:
        r, g, b, _a = button.color(mode="byte")
        self._preview_rgb[name] = (r, g, b)
        self.overlayChanged.emit()

    def _swatch_changed(self, name: str, button: pg.ColorButton) -> None:
        r, g, b, _a = button.color(mode="byte")
        self._preview_rgb.pop(name, None)
        try:
            suit = self.adapter.suit.with_colour(name, (r, g, b))
            initial_models(suit)
        except (ValueError, TbhaError) as exc:
            self._say(f"{name}: {exc}", error=True)
            self._rows[name].show(self.adapter.suit)
            self.overlayChanged.emit()
            return
        self.adapter.set_suit(suit)

    def _joint_edited(self, joint: str) -> None:
        """Every combo is a draft; a valid draft becomes the session's suit, an invalid one
        shows the core's reason inline and leaves the session's suit alone."""
        suit = self.adapter.suit
        draft = {j: c.currentText() for j, c in self.joint_combos.items()}
        try:
            new = Suit(suit.name, suit.colours, draft)
        except SuitError as exc:
            self.suit_error.setText(str(exc))
            self.suit_error.setVisible(True)
            self.revert_button.setVisible(True)
            self.joint_combos[joint].setStyleSheet("QComboBox { border: 1px solid #c22; }")
            return
        self.adapter.set_suit(new)

    def _load_profile(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, "Load suit profile", "", "Suit profiles (*.json);;All files (*)"
        )
        if not path:
            return
        try:
            suit = load_suit(path)
        except TbhaError as exc:  # the panel's line for the user, the details for the log
            log.warning("cannot load suit profile %s: %s", path, exc, exc_info=True)
            self._say(str(exc), error=True)
            return
        self.adapter.set_suit(suit)
        self._say(f"Loaded suit profile {suit.name!r} from {path}")

    def _save_profile(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, "Save suit profile", f"{self.adapter.suit.name}.json", "Suit profiles (*.json)"
        )
        if not path:
            return
        if not path.lower().endswith(".json"):
            path += ".json"
        try:
            save_suit(self.adapter.suit, path)
        except TbhaError as exc:
            log.warning("cannot save suit profile %s: %s", path, exc, exc_info=True)
            self._say(str(exc), error=True)
            return
        self._say(f"Saved suit profile to {path}")

    def _say(self, text: str, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c22" if error else "")
        self.message.setText(text)
