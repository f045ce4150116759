"""Camera calibration of the video from the five torso blocks (method.md §4).

The paper calibrates with Tsai's coplanar method on five body points (neck, chest, hip, left
and right shoulder; :mod:`tbha_core.tsai`). Measured here (method.md §4 and
``benchmarks/calibration.py``), that fixes the focal length very badly: five points on a 40 cm
target seen almost frontally carry almost no perspective (200 torsos at 4 m, f = 1000 px:
median focal error 55 % with 0.5 px of noise, 84 % with 2 px), and an actor centred in the
frame puts a point at the image centre, which leaves 4 equations for 5 unknowns. So the
default path (``method="auto"``) takes the focal length from a :class:`FocalPrior` (the
user's lens, or a documented default for phone and camcorder video) and only the pose from
the points (median rotation error 1.3° at 0.5 px, 8° at 2 px, where the flat torso's mirror
pose wins 40 % of the time: the other pose is kept in :attr:`Calibration.alternative`); Tsai
still runs and its focal length is reported, and used only if it is plausible and stable
(see :func:`calibrate`).

World frame (ours): the torso plane of the calibration frame is Zw = 0, origin at the hip
block, Y up (hip -> neck), X toward the actor's left, +Z the way the actor faces, metres; so an
actor facing the camera puts the camera at positive Zw. The torso's world coordinates come from
:func:`tbha_core.skeleton.rest_pose` proportions.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from tbha_core.camera import Camera, look_at
from tbha_core.errors import CalibrationError, InputError
from tbha_core.skeleton import INDEX, TORSO_POINTS, rest_pose
from tbha_core.tracks import JointState, Tracks2D
from tbha_core.tsai import TsaiResult, tsai_coplanar

log = logging.getLogger(__name__)

#: Default horizontal field of view over the image's long side, degrees. A phone's main
#: camera is about 26 mm (35 mm-equivalent): 2·atan(18/26) = 69° over a 36 mm-wide frame, or
#: 67° for a 4:3 sensor whose equivalence is taken on the diagonal; 16:9 video keeps the
#: sensor's full width, and electronic stabilisation then crops 5-15 % of it (-> 60-66°).
#: Camcorders at their wide end (28-30 mm equivalent) give 62-65°. 65° sits in the middle;
#: its error for these cameras is within about ±10 % in focal length.
DEFAULT_HFOV_DEG = 65.0
#: Assumed sensor width when --focal-mm comes without --sensor-mm: a 35 mm-equivalent focal
#: length (what phones and camcorders print) is relative to a 36 mm-wide frame.
FULL_FRAME_WIDTH_MM = 36.0

#: Rule for using Tsai's focal length in method="auto": it must put the field of view over
#: the long side within PLAUSIBLE_HFOV_DEG, fit the five points within TSAI_MAX_RMS_PX, and
#: be stable: re-running Tsai with TSAI_PROBE_NOISE_PX of noise added to the points
#: (TSAI_PROBE_TRIALS times, fixed seed) must move f by at most TSAI_MAX_SPREAD (median
#: relative change; a failed run counts as an infinite change).
PLAUSIBLE_HFOV_DEG = (20.0, 120.0)
TSAI_MAX_RMS_PX = 2.0
TSAI_PROBE_NOISE_PX = 0.5
TSAI_PROBE_TRIALS = 32
TSAI_MAX_SPREAD = 0.10
#: The two planar poses (a flat target's mirror ambiguity) count as equally good when their
#: reprojection rms differ by less than this many pixels (about the tracking noise).
AMBIGUITY_MARGIN_PX = 1.0

_TORSO = np.array([INDEX[n] for n in TORSO_POINTS])
METHODS = ("auto", "tsai", "prior")


def torso_plane(height: float = 1.75) -> np.ndarray:
    """World (Xw, Yw) of the five torso points ``(5, 2)`` metres, in TORSO_POINTS order.

    Origin at the hip, Y up, X toward the actor's left; Zw = 0 for all five.
    """
    rest = rest_pose(height)
    return rest[_TORSO, :2] - rest[INDEX["hip"], :2]


def image_centre(width: int, height: int) -> tuple[float, float]:
    """Principal point of an undistorted video: the image centre, pixels (pixel-centre origin)."""
    return (width - 1) / 2.0, (height - 1) / 2.0


# --- focal-length prior ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FocalPrior:
    """A focal length known before calibration.

    focal_px:   focal length in pixels for images of ``image_size``.
    image_size: (width, height) pixels the prior was made for.
    tag:        short form for ``Camera.method``, e.g. ``"hfov=65"``.
    source:     where it came from, for the report, e.g.
                ``"prior: hfov 65° over the long side (default for phone video)"``.
    """

    focal_px: float
    image_size: tuple[int, int]
    tag: str
    source: str

    def __post_init__(self) -> None:
        if not (math.isfinite(self.focal_px) and self.focal_px > 0):
            raise ValueError(f"focal_px must be a positive number of pixels, got {self.focal_px!r}")
        if min(self.image_size) <= 0:
            raise ValueError(f"image_size must be positive, got {self.image_size!r}")

    def focal_for(self, image_size: tuple[int, int]) -> float:
        """The focal length for another resolution of the same video (scaled by the long side)."""
        return self.focal_px * max(image_size) / max(self.image_size)


def _positive(name: str, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return value


def focal_prior(
    width: int,
    height: int,
    *,
    focal_mm: float | None = None,
    sensor_mm: float | None = None,
    hfov_deg: float | None = None,
) -> FocalPrior:
    """A focal-length prior for a ``width`` × ``height`` video.

    - ``focal_mm`` (--focal-mm) with ``sensor_mm`` (--sensor-mm, the sensor's width in mm
      along the image's long side): ``focal_px = focal_mm / sensor_mm * long_side_px``.
      Without ``sensor_mm`` the focal length is taken as 35 mm-equivalent (36 mm frame).
    - ``hfov_deg`` (--hfov): field of view over the image *width* (what the GUI and
      ``Camera.hfov_deg`` show): ``focal_px = width / 2 / tan(hfov / 2)``.
    - neither: :data:`DEFAULT_HFOV_DEG` over the image's long side (phone and camcorder video).
    """
    if width <= 0 or height <= 0:
        raise InputError(f"image size must be positive, got {width} x {height}")
    _positive("--focal-mm", focal_mm)
    _positive("--sensor-mm", sensor_mm)
    _positive("--hfov", hfov_deg)
    long_side = max(width, height)
    size = (int(width), int(height))
    if hfov_deg is not None and focal_mm is not None:
        raise InputError("give either --focal-mm or --hfov, not both")
    if sensor_mm is not None and focal_mm is None:
        raise InputError("--sensor-mm needs --focal-mm (the lens focal length in mm)")
    if hfov_deg is not None:
        if not 1.0 <= hfov_deg <= 170.0:
            raise InputError(f"--hfov must be between 1 and 170 degrees, got {hfov_deg:g}")
        f = width / 2.0 / math.tan(math.radians(hfov_deg) / 2.0)
        return FocalPrior(
            f,
            size,
            f"hfov={hfov_deg:g}",
            f"prior: hfov {hfov_deg:g}° over the image width (--hfov)",
        )
    if focal_mm is not None:
        if sensor_mm is None:
            f = focal_mm / FULL_FRAME_WIDTH_MM * long_side
            return FocalPrior(
                f,
                size,
                f"focal={focal_mm:g}mm-eq",
                f"prior: focal {focal_mm:g} mm, 35 mm-equivalent (--focal-mm)",
            )
        f = focal_mm / sensor_mm * long_side
        return FocalPrior(
            f,
            size,
            f"focal={focal_mm:g}mm/{sensor_mm:g}mm",
            f"prior: focal {focal_mm:g} mm on a {sensor_mm:g} mm-wide sensor "
            "(--focal-mm, --sensor-mm)",
        )
    f = long_side / 2.0 / math.tan(math.radians(DEFAULT_HFOV_DEG) / 2.0)
    return FocalPrior(
        f,
        size,
        f"hfov={DEFAULT_HFOV_DEG:g}",
        f"prior: hfov {DEFAULT_HFOV_DEG:g}° over the long side (default for phone video)",
    )


# --- the result -----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Calibration:
    """The calibrated camera and how it was obtained (for the report).

    camera:        the camera (its ``method`` and ``rms_px`` filled).
    method:        "tsai" (the paper's), "prior" (focal prior + planar pose) or "tsai-focal"
                   (auto accepted Tsai's focal length, pose from the planar points).
    frame:         video frame index whose torso was used.
    focal_source:  where f came from, one line.
    tsai_focal_px: Tsai's focal length on these points, NaN if it could not run.
    tsai_spread:   median relative change of Tsai's f under 0.5 px noise, NaN if not run.
    image_points:  (5, 2) pixels (NaN for a block hidden on that frame), world_points: (5, 3)
                   metres, in TORSO_POINTS order.
    alternative:   the other planar-pose solution (mirror ambiguity of a flat target),
                   or None; reconstruction may test it over the sequence.
    warnings:      one line each, for the report.
    """

    camera: Camera
    method: str
    frame: int
    focal_source: str
    tsai_focal_px: float
    tsai_spread: float
    image_points: np.ndarray
    world_points: np.ndarray
    alternative: Camera | None = None
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(TORSO_POINTS)
        for name, shape in (("image_points", (n, 2)), ("world_points", (n, 3))):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    @property
    def focal_px(self) -> float:
        return self.camera.f

    @property
    def rms_px(self) -> float:
        return self.camera.rms_px

    def report_lines(self) -> list[str]:
        """Human-readable summary for the run report."""
        tsai = (
            "did not run"
            if not math.isfinite(self.tsai_focal_px)
            else (
                f"{self.tsai_focal_px:.1f} px (varies {100 * self.tsai_spread:.0f} % under "
                f"{TSAI_PROBE_NOISE_PX:g} px noise)"
            )
        )
        lines = [
            f"calibration: {self.method} on frame {self.frame}",
            f"focal length: {self.focal_px:.1f} px (hfov {self.camera.hfov_deg:.1f}° over the "
            f"width), {self.focal_source}",
            f"Tsai focal length on the torso: {tsai}",
            f"torso reprojection rms: {self.rms_px:.2f} px",
        ]
        return lines + [f"warning: {w}" for w in self.warnings]


# --- calibration of the video ---------------------------------------------------------------


def _calibration_row(tracks: Tracks2D, frame: int | None, need: int = 5) -> tuple[int, np.ndarray]:
    """The first row (from video frame ``frame``) with all five torso blocks seen, else (if
    ``need`` allows) the first with four: ``(row, seen (5,) bool)``."""
    xy = tracks.xy[:, _TORSO]
    seen = (tracks.state[:, _TORSO] != JointState.MISSING) & np.all(np.isfinite(xy), axis=-1)
    if frame is not None:
        seen &= (tracks.frames >= frame)[:, None]
    count = seen.sum(axis=1)
    for k in range(len(_TORSO), need - 1, -1):
        rows = np.flatnonzero(count >= k)
        if rows.size:
            return int(rows[0]), seen[rows[0]]
    after = "" if frame is None else f" from frame {frame} on"
    which = "all five" if need == len(_TORSO) else "four of the five"
    raise CalibrationError(
        f"the torso blocks (neck, chest, hip, left and right shoulder) are never {which} "
        f"visible together{after}; fix them on one frame in the GUI or with --tracks"
    )


def _about_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _refined_in_front(
    obj: np.ndarray,
    img: np.ndarray,
    K: np.ndarray,
    rvecs: Sequence[np.ndarray],
    tvecs: Sequence[np.ndarray],
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The poses refined by Levenberg-Marquardt that keep every point in front of the camera,
    with their rms reprojection error (px)."""
    out = []
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, None, rvec.copy(), tvec.copy())
        R, t = cv2.Rodrigues(rvec)[0], tvec.reshape(3)
        if np.all((obj @ R.T + t)[:, 2] > 0):
            proj = cv2.projectPoints(obj, rvec, tvec, K, None)[0].reshape(-1, 2)
            out.append((R, t, float(np.sqrt(np.mean(np.sum((proj - img) ** 2, axis=1))))))
    return out


def planar_pose(
    world: np.ndarray, uv: np.ndarray, f: float, cx: float, cy: float
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The poses (R, t, rms px) of planar points ``(N, 3)`` (Zw = 0) seen at ``uv`` with focal f.

    cv2.solvePnPGeneric with SOLVEPNP_IPPE (the two solutions of a plane), each refined with
    cv2.solvePnPRefineLM; best first. Solutions with a point behind the camera are dropped.
    Where IPPE gives no pose in front of the camera (four points of which three lie on a line
    have no homography), the points are posed by SOLVEPNP_SQPNP and that pose turned about
    the model's y axis (the spine's line), refined the same way.
    """
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    obj = np.ascontiguousarray(world, dtype=np.float64)
    img = np.ascontiguousarray(uv, dtype=np.float64)
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, None, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error as exc:
        raise CalibrationError(
            f"planar pose of the torso failed ({exc.msg.strip()}); "
            "check the torso blocks of the calibration frame"
        ) from None
    out = _refined_in_front(obj, img, K, rvecs[:n], tvecs[:n])
    if not out:
        # Four points, three of them on the spine's line (a far shoulder hidden all clip
        # long, the actor turned 20° away): no homography, so IPPE finds nothing; and
        # OpenCV 5.1's IPPE gave NaN poses for the five exact torso points of two rendered
        # clips' first frames (one actor exactly centred and facing the camera). The general
        # solver poses them, and the plane turned about the spine from there in eighths of a
        # turn finds the other pose that fits (the shoulders' depths mirrored).
        try:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, None, flags=cv2.SOLVEPNP_SQPNP)
        except cv2.error:
            n = 0
        if n:
            R0 = cv2.Rodrigues(rvecs[0])[0]
            turns = [R0 @ _about_y(k * math.pi / 4) for k in range(8)]
            starts = [cv2.Rodrigues(R)[0] for R in turns]
            found = _refined_in_front(obj, img, K, starts, [tvecs[0]] * len(starts))
            for R, t, rms in sorted(found, key=lambda s: s[2]):
                if all(_angle_deg(R, R2) > 5.0 for R2, _, _ in out):
                    out.append((R, t, rms))
    if not out:
        raise CalibrationError(
            "no planar pose puts the torso in front of the camera; "
            "check the torso blocks of the calibration frame"
        )
    return sorted(out, key=lambda s: s[2])


def _tsai_spread(world: np.ndarray, uv: np.ndarray, cx: float, cy: float, f0: float) -> float:
    """Median relative change of Tsai's f when TSAI_PROBE_NOISE_PX noise is added (seeded)."""
    rng = np.random.default_rng(0)
    change = []
    for _ in range(TSAI_PROBE_TRIALS):
        noisy = uv + rng.normal(0.0, TSAI_PROBE_NOISE_PX, uv.shape)
        try:
            change.append(abs(tsai_coplanar(world, noisy, cx=cx, cy=cy).f - f0) / f0)
        except CalibrationError:
            change.append(math.inf)
    return float(np.median(change))


def _hfov_long(f: float, size: tuple[int, int]) -> float:
    return math.degrees(2 * math.atan2(max(size) / 2.0, f))


def _tsai_warnings(tsai: TsaiResult, spread: float, size: tuple[int, int]) -> list[str]:
    out = []
    lo, hi = PLAUSIBLE_HFOV_DEG
    hfov = _hfov_long(tsai.f, size)
    if not lo <= hfov <= hi:
        out.append(
            f"Tsai's focal length {tsai.f:.0f} px gives an implausible field of view "
            f"({hfov:.0f}° over the long side)"
        )
    if spread > TSAI_MAX_SPREAD:
        out.append(
            f"Tsai's focal length is unstable: it varies {100 * spread:.0f} % under "
            f"{TSAI_PROBE_NOISE_PX:g} px noise; a focal prior (--hfov or --focal-mm) is safer"
        )
    if tsai.rms_px > TSAI_MAX_RMS_PX:
        out.append(f"Tsai fits the torso with {tsai.rms_px:.1f} px rms")
    return out


def calibrate(
    tracks: Tracks2D,
    *,
    height: float = 1.75,
    prior: FocalPrior | None = None,
    method: str = "auto",
    frame: int | None = None,
) -> Calibration:
    """Calibrate the camera from the five torso blocks of one frame.

    tracks: the 2D tracks (``image_size`` must be set); height: actor's stature, metres.
    frame:  first video frame to consider; the first frame from there (default: from the
            start) with all five torso blocks tracked is used.
    method: "tsai"  - the paper's Tsai on the five points, principal point at the image
                      centre; CalibrationError if degenerate (e.g. a point at the image centre).
            "prior" - f from ``prior`` (default :func:`focal_prior` for the video's size),
                      pose from the planar points (IPPE + Levenberg-Marquardt).
            "auto"  - as "prior", but Tsai also runs and its f replaces the prior's only if
                      plausible, fitting and stable (rule at :data:`TSAI_MAX_SPREAD`). With
                      five body points it practically never is.
    """
    if method not in METHODS:
        raise InputError(
            f"unknown calibration method {method!r}; expected one of {', '.join(METHODS)}"
        )
    size = (int(tracks.image_size[0]), int(tracks.image_size[1]))
    if min(size) <= 0:
        raise CalibrationError(
            "the video's image size is unknown; read the tracks with the video's size"
        )
    # Tsai needs all five points; the prior's planar pose needs four (a hand over the chest
    # the whole clip long, as in boxing, hides the fifth)
    row, seen = _calibration_row(tracks, frame, need=5 if method == "tsai" else 4)
    video_frame = int(tracks.frames[row])
    uv = np.array(tracks.xy[row, _TORSO], dtype=float)
    world = np.column_stack([torso_plane(height), np.zeros(len(_TORSO))])
    cx, cy = image_centre(*size)
    warnings: list[str] = []

    tsai: TsaiResult | None = None
    if not seen.all():
        hidden = ", ".join(TORSO_POINTS[i] for i in np.flatnonzero(~seen))
        warnings.append(
            f"no frame shows all five torso blocks: the pose is taken from four on frame "
            f"{video_frame} ({hidden} hidden) and Tsai cannot run"
        )
        uv_seen, world_seen = uv[seen], world[seen]
        uv = np.where(seen[:, None], uv, np.nan)
    else:
        uv_seen, world_seen = uv, world
        try:
            tsai = tsai_coplanar(world[:, :2], uv, cx=cx, cy=cy)
        except CalibrationError as exc:
            if method == "tsai":
                raise CalibrationError(f"Tsai on the torso of frame {video_frame}: {exc}") from None
            warnings.append(f"Tsai could not run on frame {video_frame}: {exc}")
    tsai_f, spread = math.nan, math.nan
    if tsai is not None:
        tsai_f, spread = tsai.f, _tsai_spread(world[:, :2], uv, cx, cy, tsai.f)
        tsai_problems = _tsai_warnings(tsai, spread, size)
        if method == "tsai":
            camera = Camera(
                f=tsai.f,
                cx=cx,
                cy=cy,
                R=tsai.R,
                t=tsai.T,
                width=size[0],
                height=size[1],
                method="tsai",
                rms_px=tsai.rms_px,
            )
            return Calibration(
                camera,
                "tsai",
                video_frame,
                "tsai: five torso points",
                tsai_f,
                spread,
                uv,
                world,
                None,
                tuple(tsai_problems),
            )

    prior = prior if prior is not None else focal_prior(*size)
    f, source, tag = prior.focal_for(size), prior.source, f"prior:{prior.tag}"
    used = "prior"
    if prior.image_size != size:
        source += f" (scaled from {prior.image_size[0]}x{prior.image_size[1]})"
    if tsai is not None and method == "auto":
        if not tsai_problems:
            f, source, tag, used = (
                tsai.f,
                "tsai: five torso points (stable)",
                "tsai-focal",
                "tsai-focal",
            )
        else:
            log.info("Tsai focal length %.1f px not used: %s", tsai.f, "; ".join(tsai_problems))
    poses = planar_pose(world_seen, uv_seen, f, cx, cy)
    cameras = [
        Camera(f=f, cx=cx, cy=cy, R=R, t=t, width=size[0], height=size[1], method=tag, rms_px=rms)
        for R, t, rms in poses
    ]
    camera = cameras[0]
    alternative = cameras[1] if len(cameras) > 1 else None
    if alternative is not None and alternative.rms_px - camera.rms_px < AMBIGUITY_MARGIN_PX:
        turn = _angle_deg(camera.R, alternative.R)
        warnings.append(
            f"the torso's pose is ambiguous: a mirror pose {turn:.0f}° away fits within "
            f"{alternative.rms_px - camera.rms_px:.2f} px; the whole skeleton must decide"
        )
    if camera.rms_px > 3.0:
        warnings.append(
            f"the torso reprojects with {camera.rms_px:.1f} px rms on frame {video_frame}: "
            "the actor may not stand upright there, or a torso block is misplaced"
        )
    log.info(
        "calibration: %s, f=%.1f px, rms=%.2f px, frame %d", used, f, camera.rms_px, video_frame
    )
    return Calibration(
        camera, used, video_frame, source, tsai_f, spread, uv, world, alternative, tuple(warnings)
    )


# --- measuring the method (method.md §4's caution; benchmarks/calibration.py) ---------------


def synthetic_torso_views(
    n: int,
    *,
    f: float = 1000.0,
    size: tuple[int, int] = (1280, 720),
    distance: float = 4.0,
    height: float = 1.75,
    centred: bool = False,
    seed: int = 0,
) -> list[tuple[Camera, np.ndarray]]:
    """``n`` random upright torso views: (true camera, noise-free ``(5, 2)`` torso pixels).

    The camera stands ``distance`` ± 0.5 m from the torso, at azimuth ±60° from the actor's
    front and elevation -10°..+20°, rolled ±5°, aimed at a random point up to 0.8 m beside and
    0.3 m above or below the chest (so the torso lands anywhere in the middle of the frame),
    or exactly at the chest if ``centred``. Views with a point outside the image are redrawn.
    """
    rng = np.random.default_rng(seed)
    world = np.column_stack([torso_plane(height), np.zeros(len(_TORSO))])
    chest = world[TORSO_POINTS.index("chest")]
    cx, cy = image_centre(*size)
    views: list[tuple[Camera, np.ndarray]] = []
    while len(views) < n:
        az, el = np.radians(rng.uniform(-60, 60)), np.radians(rng.uniform(-10, 20))
        d = distance + rng.uniform(-0.5, 0.5)
        offset = np.array([rng.uniform(-0.8, 0.8), rng.uniform(-0.3, 0.3), 0.0])
        aim = chest if centred else chest + offset
        eye = aim + d * np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        R_look, _ = look_at(eye, aim)
        R = cv2.Rodrigues(np.array([0.0, 0.0, np.radians(rng.uniform(-5, 5))]))[0] @ R_look
        cam = Camera(
            f=f, cx=cx, cy=cy, R=R, t=-R @ eye, width=size[0], height=size[1], method="truth"
        )
        uv = cam.project(world)
        if np.all((uv > 10) & (uv < np.array(size) - 10)):
            views.append((cam, uv))
    return views


@dataclass(frozen=True, slots=True)
class CalibrationFigures:
    """How well calibration recovers synthetic cameras at one noise level.

    tsai_focal_error:   median |f - f_true| / f_true of Tsai on the five points (failed runs
                        count as infinite); tsai_failures: how many runs raised.
    rotation_error_deg: median angle between the prior path's rotation and the truth
                        (p90 in rotation_error_p90_deg); translation_error_m: median |t - t_true|.
    wrong_branch:       fraction of views where the chosen planar pose is more than 1° farther
                        from the truth than the alternative (the flat-target mirror ambiguity).
    """

    noise_px: float
    prior_error: float
    tsai_focal_error: float
    tsai_failures: int
    rotation_error_deg: float
    rotation_error_p90_deg: float
    translation_error_m: float
    wrong_branch: float


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra @ Rb.T) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def measure_calibration(
    noise_px: float,
    *,
    n: int = 200,
    f: float = 1000.0,
    prior_error: float = 0.0,
    distance: float = 4.0,
    seed: int = 0,
) -> CalibrationFigures:
    """Run Tsai and the prior path on :func:`synthetic_torso_views` with Gaussian pixel noise.

    The prior path is given ``f * (1 + prior_error)`` as its focal length.
    """
    rng = np.random.default_rng(seed + 1)
    focal_err, rot_err, trans_err, wrong, failures = [], [], [], 0, 0
    world = np.column_stack([torso_plane(), np.zeros(len(_TORSO))])
    for true, uv in synthetic_torso_views(n, f=f, distance=distance, seed=seed):
        noisy = uv + rng.normal(0.0, noise_px, uv.shape)
        try:
            focal_err.append(
                abs(tsai_coplanar(world[:, :2], noisy, cx=true.cx, cy=true.cy).f - f) / f
            )
        except CalibrationError:
            failures += 1
            focal_err.append(math.inf)
        poses = planar_pose(world, noisy, f * (1.0 + prior_error), true.cx, true.cy)
        errs = [_angle_deg(R, true.R) for R, _, _ in poses]
        rot_err.append(errs[0])
        trans_err.append(float(np.linalg.norm(poses[0][1] - true.t)))
        wrong += int(len(errs) > 1 and errs[1] < errs[0] - 1.0)
    return CalibrationFigures(
        noise_px=noise_px,
        prior_error=prior_error,
        tsai_focal_error=float(np.median(focal_err)),
        tsai_failures=failures,
        rotation_error_deg=float(np.median(rot_err)),
        rotation_error_p90_deg=float(np.percentile(rot_err, 90)),
        translation_error_m=float(np.median(trans_err)),
        wrong_branch=wrong / n,
    )
