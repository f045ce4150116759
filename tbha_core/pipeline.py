"""The whole pipeline of the paper's Fig. 1, video to BVH, as one plain function.

``run(video_path, settings)`` opens the video, tracks the blocks, calibrates the camera,
reconstructs the 3D skeleton and writes the requested outputs. Each stage is its own module
with its own entry point; this one only chains them and times them.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tbha_core.atomic import all_or_nothing, check_writable
from tbha_core.calibration import Calibration, calibrate, focal_prior
from tbha_core.contact import ContactOptions, lock_feet
from tbha_core.errors import InputError
from tbha_core.points import PointFlag, Points3D, write_points_csv
from tbha_core.progress import CancelToken, Progress
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.smoothing import SmoothOptions, smooth
from tbha_core.suit import Suit, default_suit, load_suit
from tbha_core.tracking import Corrections, TrackerOptions, first_frame, track
from tbha_core.tracks import Tracks2D, write_tracks_csv
from tbha_core.vertical import clip_up
from tbha_core.video import open_video

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class RunSettings:
    """Everything ``tbha run`` takes besides the video.

    height:        actor's height, metres (sets the skeleton's scale).
    focal_mm, sensor_mm, hfov_deg: the focal-length prior (see calibration.focal_prior).
    calibration:   "auto" (prior-based pose, Tsai reported), "tsai" (the paper's), "prior".
    start, end:    frame range, end exclusive (None = to the end).
    units, rotation_order, preset, tpose_frame, floor: BVH export (see bvh_write.build_bvh;
                   rotation_order None = the preset's own).
    onto:          write the motion on this character's BVH skeleton instead of a preset's
                   (tbha_core.retarget; preset, units and rotation_order are then its own).
    smoothing:     smooth the 3D joints after the reconstruction (tbha_core.smoothing);
                   None = off.
    feet:          lock the feet during their floor contacts, after smoothing
                   (tbha_core.contact); None = off.
    points_confidence: POINTS.csv gets a sixth column, each joint's confidence (0-1).
    """

    suit_path: Path | None = None
    height: float = 1.75
    focal_mm: float | None = None
    sensor_mm: float | None = None
    hfov_deg: float | None = None
    calibration: str = "auto"
    start: int = 0
    end: int | None = None
    tracker: TrackerOptions = field(default_factory=TrackerOptions)
    reconstruction: ReconstructOptions = field(default_factory=ReconstructOptions)
    units: str = "cm"
    rotation_order: str | None = None
    preset: str = "generic"
    tpose_frame: bool = False
    floor: bool = False
    onto: Path | None = None
    smoothing: SmoothOptions | None = None
    feet: ContactOptions | None = None
    points_confidence: bool = False

    def __post_init__(self) -> None:
        """Every value is checked here, before any work (a bad lens value fails in no time)."""
        if not (np.isfinite(self.height) and 0.5 <= self.height <= 2.8):
            raise InputError(
                f"--height must be the actor's height in metres (0.5–2.8), got {self.height}"
            )
        for name, v in (("focal-mm", self.focal_mm), ("sensor-mm", self.sensor_mm)):
            if v is not None and not (np.isfinite(v) and v > 0):
                raise InputError(f"--{name} must be a positive number of millimetres, got {v}")
        # The prior's own checks (ranges, combinations), on a nominal frame size.
        focal_prior(
            1920, 1080, focal_mm=self.focal_mm, sensor_mm=self.sensor_mm, hfov_deg=self.hfov_deg
        )
        if self.start < 0:
            raise InputError(f"--start must be a frame number (0 or more), got {self.start}")
        if self.end is not None and self.end <= self.start:
            raise InputError(
                f"--end ({self.end}) must be after --start ({self.start}): it is the frame to "
                "stop before"
            )


@dataclass(frozen=True, slots=True)
class RunResult:
    tracks: Tracks2D
    calibration: Calibration
    points: Points3D
    timings: dict[str, float]
    suit: Suit

    def summary(self) -> list[str]:
        """Lines for the end-of-run report."""
        t = self.tracks
        missing = t.missing.sum(axis=1)
        lines = [
            f"frames: {t.n_frames} ({int(t.frames[0])}..{int(t.frames[-1])}) at {t.fps:g} fps",
            f"joints missing per frame: mean {missing.mean():.2f}, max {int(missing.max())}, "
            f"frames with any missing: {int((missing > 0).sum())}",
        ]
        undone = t.meta.get("swaps_undone")
        if isinstance(undone, list) and undone:
            lines.append(f"identity swaps undone: {len(undone)} ({'; '.join(undone[:4])})")
        lines += self.calibration.report_lines()
        if self.points.meta.get("camera_pitch_line"):
            lines.append(str(self.points.meta["camera_pitch_line"]))
        flags = self.points.flags
        lines.append(
            f"3D: {int((flags & PointFlag.AMBIGUOUS).astype(bool).sum())} ambiguous joint-frames, "
            f"{int((flags & PointFlag.BONE_ADJUSTED).astype(bool).sum())} with a bone stretched, "
            f"{int((flags & PointFlag.MISSING).astype(bool).sum())} filled where unseen"
        )
        meta = self.points.meta
        if "smoothing_events" in meta:
            lines.append(
                f"smoothing: median cutoff {meta['smoothing_cutoff_hz_median']:.1f} Hz, "
                f"{meta['smoothing_events']} sharp events kept"
            )
        if "contacts" in meta:
            lines.append(
                f"feet: {meta['contacts']} contacts locked ({meta['contact_frames']} "
                f"foot-frames), {meta['contact_unreachable_frames']} frames out of reach"
            )
        lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.timings.items()))
        return lines


def run(
    video_path: str | Path,
    settings: RunSettings = RunSettings(),
    *,
    bvh_path: str | Path | None = None,
    tracks_path: str | Path | None = None,
    points_path: str | Path | None = None,
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
    suit: Suit | None = None,
    labels: np.ndarray | None = None,
    corrections: Corrections | None = None,
) -> RunResult:
    """Video -> tracks -> camera -> 3D points -> BVH; writes the outputs that are given.

    ``suit`` is used instead of ``settings.suit_path``; ``labels`` (16, 2) are the start
    frame's joints as a user labelled them (NaN: not visible) and ``corrections`` their fixes
    on later frames (frame -> joint -> (x, y)), as a session of the GUI holds them."""
    from tbha_core.bvh_write import write_bvh

    for out in (bvh_path, tracks_path, points_path):
        if out is not None:
            check_writable(out)
    character = None
    if settings.onto is not None:  # a character that cannot be used fails before the work
        from tbha_core.bvh import read_bvh
        from tbha_core.retarget import character_map

        character = read_bvh(settings.onto)
        character_map(character, str(settings.onto))
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    if suit is None:
        suit = load_suit(settings.suit_path) if settings.suit_path else default_suit()
    with open_video(video_path) as video:
        t = time.perf_counter()
        first = None
        if labels is not None:
            first = first_frame(video, suit, settings.start, settings.tracker)
            first = first.with_labels(labels)
        tracks = track(
            video,
            suit,
            start=settings.start,
            stop=settings.end,
            labels=first,
            corrections=corrections,
            options=settings.tracker,
            progress=progress,
            cancel=cancel,
        )
        timings["tracking"] = time.perf_counter() - t
        width, height = video.width, video.height
        if tracks.missing.all():
            raise nothing_found(video.path.name, video.frame(settings.start))
    t = time.perf_counter()
    prior = focal_prior(
        width,
        height,
        focal_mm=settings.focal_mm,
        sensor_mm=settings.sensor_mm,
        hfov_deg=settings.hfov_deg,
    )
    cal = calibrate(tracks, height=settings.height, prior=prior, method=settings.calibration)
    options = settings.reconstruction
    pitch_line = ""
    if options.method != "paper":  # the room's verticals, for the camera's pitch
        pitch, roll, pitch_line = clip_up(video_path, tracks, cal.camera, options.pitch_deg)
        options = replace(options, pitch_deg=pitch, roll_deg=roll)
    timings["calibration"] = time.perf_counter() - t
    t = time.perf_counter()
    points = reconstruct(
        tracks,
        cal.camera,
        height=settings.height,
        options=options,
        progress=progress,
        cancel=cancel,
    )
    if pitch_line:
        points.meta["camera_pitch_line"] = pitch_line  # for the report and the GUI
    timings["reconstruction"] = time.perf_counter() - t
    if settings.smoothing is not None:
        t = time.perf_counter()
        points = smooth(points, points.fps, settings.smoothing)
        timings["smoothing"] = time.perf_counter() - t
    if settings.feet is not None:
        t = time.perf_counter()
        points, _ = lock_feet(points, points.fps, settings.feet)
        timings["feet"] = time.perf_counter() - t
    with all_or_nothing():  # a failure on the last output leaves every earlier file intact
        if tracks_path is not None:
            write_tracks_csv(tracks, tracks_path)
        if points_path is not None:
            write_points_csv(points, points_path, confidence=settings.points_confidence)
        if bvh_path is not None:
            t = time.perf_counter()
            if character is not None:
                from tbha_core.bvh_write import save_bvh
                from tbha_core.retarget import retarget

                bvh = retarget(points.xyz, points.fps, character, bone_lengths=points.bone_lengths)
                save_bvh(bvh_path, bvh)
            else:
                write_bvh(
                    bvh_path,
                    points.xyz,
                    points.bone_lengths,
                    points.fps,
                    units=settings.units,
                    rotation_order=settings.rotation_order,
                    preset=settings.preset,
                    tpose_frame=settings.tpose_frame,
                    floor=settings.floor,
                )
            timings["bvh"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    return RunResult(tracks, cal, points, timings, suit)


#: Below this mean brightness (0-255) of the start frame, "nothing found" is "too dark".
DARK_MEAN = 40.0


def nothing_found(
    name: str,
    frame: np.ndarray,
    where: str = "in any frame",
    suit_hint: str = "--suit, or pick the colours in tbha-gui",
) -> InputError:
    """The error for a clip ``name`` in which no block of the suit was found ``where``.

    ``frame`` (BGR) is the start frame: if it is dark, that is what the message says.
    """
    mean = float(np.mean(frame))
    if mean < DARK_MEAN:
        return InputError(
            f"{name} is too dark to see the suit (mean brightness {mean:.0f} of 255, no "
            f"block found {where}): light the actor better or expose for the actor, then "
            "film again"
        )
    return InputError(
        f"no block of the suit was found {where} of {name}: check that the actor in the "
        f"suit is in the shot and that the suit profile matches the suit ({suit_hint})"
    )
