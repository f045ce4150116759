"""Camera calibration: Tsai's coplanar method against Willson's code, and the video path."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from tbha_core.calibration import (
    DEFAULT_HFOV_DEG,
    FocalPrior,
    _tsai_spread,
    calibrate,
    focal_prior,
    image_centre,
    measure_calibration,
    planar_pose,
    synthetic_torso_views,
    torso_plane,
)
from tbha_core.camera import Camera
from tbha_core.errors import CalibrationError, InputError
from tbha_core.skeleton import INDEX, TORSO_POINTS
from tbha_core.tracks import JointState, Tracks2D
from tbha_core.tsai import (
    TsaiResult,
    _ty_squared,
    refine_tsai,
    tsai_coplanar,
    willson_angles,
    willson_rotation,
)

DATA = Path(__file__).parent / "data" / "tsai"
STAR_I = dict(dx=0.023, dy=0.023, ncx=576, nfx=576, sx=1.0)  # Photometrics Star I
NOMINAL_CENTRE = (258.0, 204.0)
GENERATOR_CENTRE = (262.0, 212.0)  # nominal + (4, 8), csyn.c
# Willson's ccal_fo on cc_cd.dat (ccal_fo.log)
W_F, W_KAPPA1 = 258.202616, -5.948466e-04
W_T = np.array([150.043117, -74.797801, 6309.616435])
W_ANGLES = (20.022394, 5.028489, 88.004597)
W_CENTRE = (261.906202, 211.611094)
W_R_PRINTED = np.array(
    [
        [0.034685, -0.937944, 0.345047],
        [0.995547, 0.062707, 0.070382],
        [-0.087651, 0.341070, 0.935943],
    ]
)


@pytest.fixture(scope="module")
def coplanar() -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(DATA / "cc_cd.dat")
    assert data.shape == (100, 5) and np.all(data[:, 2] == 0)
    return data[:, :2], data[:, 3:5]


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return math.degrees(math.acos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1)))


def linear(coplanar: tuple[np.ndarray, np.ndarray], centre: tuple[float, float]) -> TsaiResult:
    world, uv = coplanar
    return tsai_coplanar(world, uv, cx=centre[0], cy=centre[1], **STAR_I)


# --- Willson's conventions ------------------------------------------------------------------


def test_willson_angles_are_rz_ry_rx() -> None:
    """His apply_RPY_transform: R = Rz Ry Rx; reproduces the matrix ccal_fo prints."""
    R = willson_rotation(*W_ANGLES, degrees=True)
    assert np.allclose(R, W_R_PRINTED, atol=1e-6)
    rx, ry, rz = np.radians(W_ANGLES)
    assert R[0, 0] == pytest.approx(math.cos(ry) * math.cos(rz))
    assert R[2, 0] == pytest.approx(-math.sin(ry))
    assert R[2, 1] == pytest.approx(math.cos(ry) * math.sin(rx))
    assert willson_angles(R, degrees=True) == pytest.approx(W_ANGLES)


def test_error_model_is_willsons(coplanar: tuple[np.ndarray, np.ndarray]) -> None:
    """At Willson's parameters our undistorted image-plane error is his (sse 1.161040 pix²)."""
    cpcc = np.loadtxt(DATA / "cc_cpcc.dat")
    ncx, nfx, dx, dy, _, _, cx, cy, sx, f, k1, tx, ty, tz, rx, ry, rz = cpcc[:17]
    base = linear(coplanar, (cx, cy))
    willson = dataclasses.replace(
        base, R=willson_rotation(rx, ry, rz), T=np.array([tx, ty, tz]), f=f, kappa1=k1
    )
    err = np.hypot(*willson.residuals_px(*coplanar).T)
    assert np.sum(err**2) == pytest.approx(1.161040, abs=2e-6)
    assert np.mean(err) == pytest.approx(0.094657, abs=2e-6)
    assert np.max(err) == pytest.approx(0.274092, abs=2e-6)


# --- the linear stage -----------------------------------------------------------------------


def test_linear_stage_recovers_willsons_result(coplanar: tuple[np.ndarray, np.ndarray]) -> None:
    r = linear(coplanar, GENERATOR_CENTRE)
    assert r.stage == "linear" and r.kappa1 == 0.0
    assert rotation_angle_deg(r.R, willson_rotation(*W_ANGLES, degrees=True)) < 0.1
    assert np.allclose(r.angles_deg, W_ANGLES, atol=0.1)
    assert abs(r.T[0] - W_T[0]) < 1.0 and abs(r.T[1] - W_T[1]) < 1.0  # mm; Ty < 0 (sign rule)
    assert r.tz_over_f == pytest.approx(W_T[2] / W_F, rel=0.03)  # 23.78 vs 24.44: no distortion
    assert np.allclose(r.R @ r.R.T, np.eye(3)) and np.linalg.det(r.R) > 0


def test_nominal_centre_biases_the_linear_stage(coplanar: tuple[np.ndarray, np.ndarray]) -> None:
    """Why the tests use the generator's centre: the nominal one is 4, 8 px off (0.17°, 4 mm)."""
    r = linear(coplanar, NOMINAL_CENTRE)
    assert rotation_angle_deg(r.R, willson_rotation(*W_ANGLES, degrees=True)) > 0.1
    assert abs(r.T[1] - W_T[1]) > 1.0


def test_linear_stage_intermediate_values(coplanar: tuple[np.ndarray, np.ndarray]) -> None:
    r = linear(coplanar, GENERATOR_CENTRE)
    a1, a2, a3, a4, a5 = r.a
    assert r.sr == pytest.approx(a1**2 + a2**2 + a4**2 + a5**2)
    assert r.d == pytest.approx(a1 * a5 - a4 * a2)
    written = (r.sr - math.sqrt(r.sr**2 - 4 * r.d**2)) / (2 * r.d**2)  # method.md §4
    assert r.ty_squared == pytest.approx(written, rel=1e-9)
    assert abs(r.T[1]) == pytest.approx(math.sqrt(r.ty_squared))
    assert np.allclose([r.R[0, 0], r.R[0, 1], r.T[0], r.R[1, 0], r.R[1, 1]], r.a * r.T[1])
    xd = r.sensor.to_sensor(coplanar[1])
    assert r.far_point == int(np.argmax(np.sum(xd**2, axis=1)))
    assert r.sensor.dpx == pytest.approx(0.023)


def test_ty_squared_when_d_is_zero() -> None:
    # A vanishing row of [[a1, a2], [a4, a5]]: Ty² = 1 / (sum of squares of the other row).
    assert _ty_squared(np.array([0.3, 0.4, 1.0, 0.0, 0.0]))[2] == pytest.approx(1 / 0.25)
    # ... and a vanishing column; and the formula is continuous as D -> 0.
    assert _ty_squared(np.array([0.0, 0.4, 1.0, 0.0, 0.3]))[2] == pytest.approx(1 / 0.25)
    near = _ty_squared(np.array([0.3, 0.4, 1.0, 1e-9, 0.0]))
    assert near[1] != 0 and near[2] == pytest.approx(1 / 0.25, rel=1e-6)


def test_f_sign_flip_recovers_the_camera_in_pixels() -> None:
    """Pixel units (dx = dy = 1): f in pixels; both branches of r6's sign occur and work."""
    flips = set()
    world = torso_plane()
    for true, uv in synthetic_torso_views(40, seed=3):
        r = tsai_coplanar(world, uv, cx=true.cx, cy=true.cy)
        flips.add(r.rotation_flipped)
        assert r.f == pytest.approx(true.f, rel=1e-6)
        assert np.allclose(r.R, true.R, atol=1e-6) and np.allclose(r.T, true.t, atol=1e-6)
        assert r.rms_px < 1e-6
    assert flips == {True, False}


def test_tsai_refuses_degenerate_input() -> None:
    world = torso_plane()
    true, uv = synthetic_torso_views(1, centred=True)[0]  # the chest at the image centre
    assert np.allclose(uv[TORSO_POINTS.index("chest")], (true.cx, true.cy))
    with pytest.raises(CalibrationError, match="image centre"):
        tsai_coplanar(world, uv, cx=true.cx, cy=true.cy)
    with pytest.raises(CalibrationError, match="at least 5 points"):
        tsai_coplanar(world[:4], uv[:4], cx=true.cx, cy=true.cy)
    with pytest.raises(CalibrationError, match="Zw = 0"):
        tsai_coplanar(np.column_stack([world, np.arange(5.0)]), uv, cx=true.cx, cy=true.cy)
    with pytest.raises(CalibrationError, match="NaN"):
        tsai_coplanar(world, uv * np.nan, cx=true.cx, cy=true.cy)


# --- non-linear refinement ------------------------------------------------------------------


def test_refining_f_tz_kappa1_reproduces_willsons_focal_length(
    coplanar: tuple[np.ndarray, np.ndarray],
) -> None:
    initial = linear(coplanar, GENERATOR_CENTRE)
    r = refine_tsai(*coplanar, initial)
    assert r.stage == "f-Tz-kappa1"
    assert r.f == pytest.approx(W_F, rel=0.01)  # 258.91 mm
    assert r.kappa1 == pytest.approx(W_KAPPA1, rel=0.02)
    assert r.tz_over_f == pytest.approx(W_T[2] / W_F, rel=0.001)
    assert np.array_equal(r.R, initial.R) and r.T[:2] == pytest.approx(initial.T[:2])
    assert r.rms_px < 0.12 < initial.rms_px


def test_full_optimisation_from_the_nominal_centre_reaches_willsons_minimum(
    coplanar: tuple[np.ndarray, np.ndarray],
) -> None:
    """As ccal_fo: from Willson's starting centre (258, 204) to his optimum.

    The f-Tz valley of a single plane is flat: we stop 0.6 % further along it than Willson's
    MINPACK run, at an error 1e-4 pix² smaller.
    """
    r = refine_tsai(*coplanar, linear(coplanar, NOMINAL_CENTRE), full=True)
    assert r.stage == "full"
    assert np.sum(r.residuals_px(*coplanar) ** 2) <= 1.161040
    assert r.f == pytest.approx(W_F, rel=0.01)
    assert r.tz_over_f == pytest.approx(W_T[2] / W_F, rel=0.001)
    assert r.kappa1 == pytest.approx(W_KAPPA1, rel=0.01)
    assert np.allclose(r.angles_deg, W_ANGLES, atol=0.01)
    assert np.allclose(r.T[:2], W_T[:2], atol=0.2)
    assert np.allclose((r.sensor.cx, r.sensor.cy), W_CENTRE, atol=0.3)


# --- focal-length prior ---------------------------------------------------------------------


def test_default_prior_is_65_degrees_over_the_long_side() -> None:
    landscape, portrait = focal_prior(1920, 1080), focal_prior(1080, 1920)
    expected = 960 / math.tan(math.radians(DEFAULT_HFOV_DEG / 2))
    assert landscape.focal_px == pytest.approx(expected) == portrait.focal_px
    assert landscape.source == "prior: hfov 65° over the long side (default for phone video)"
    assert landscape.tag == "hfov=65"


def test_prior_from_the_user() -> None:
    hfov = focal_prior(1280, 720, hfov_deg=60)  # over the width
    assert hfov.focal_px == pytest.approx(640 / math.tan(math.radians(30)))
    assert "--hfov" in hfov.source
    lens = focal_prior(1920, 1080, focal_mm=4.0, sensor_mm=6.4)
    assert lens.focal_px == pytest.approx(1200.0)
    assert focal_prior(1080, 1920, focal_mm=4.0, sensor_mm=6.4).focal_px == pytest.approx(1200.0)
    equivalent = focal_prior(1920, 1080, focal_mm=26)
    assert equivalent.focal_px == pytest.approx(26 / 36 * 1920)
    assert "35 mm-equivalent" in equivalent.source
    assert hfov.focal_for((640, 360)) == pytest.approx(hfov.focal_px / 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(focal_mm=26, hfov_deg=60), "not both"),
        (dict(sensor_mm=6.4), "needs --focal-mm"),
        (dict(hfov_deg=0), "--hfov"),
        (dict(hfov_deg=175), "between 1 and 170"),
        (dict(focal_mm=-3), "--focal-mm"),
        (dict(focal_mm=4, sensor_mm=float("nan")), "--sensor-mm"),
    ],
)
def test_prior_rejects_bad_values(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(InputError, match=message):
        focal_prior(1920, 1080, **kwargs)


# --- calibrating the video ------------------------------------------------------------------


def torso_tracks(
    uv_per_frame: list[np.ndarray | None], size: tuple[int, int] = (1280, 720)
) -> Tracks2D:
    """Tracks with only the five torso joints set (None: that frame's neck is missing)."""
    tracks = Tracks2D.empty(np.arange(10, 10 + len(uv_per_frame)), size, 30.0)
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    for row, uv in enumerate(uv_per_frame):
        if uv is None:
            continue
        for name, p in zip(TORSO_POINTS, uv, strict=True):
            xy[row, INDEX[name]], conf[row, INDEX[name]] = p, 1.0
            state[row, INDEX[name]] = JointState.TRACKED
    return Tracks2D(tracks.frames, xy, conf, state, size, 30.0)


def exact_prior(camera: Camera) -> FocalPrior:
    return focal_prior(camera.width, camera.height, hfov_deg=camera.hfov_deg)


def test_torso_plane_is_the_rest_pose_torso() -> None:
    p = dict(zip(TORSO_POINTS, torso_plane(1.75), strict=True))
    assert np.allclose(p["hip"], 0.0)
    assert p["neck"][1] > p["chest"][1] > 0 and p["neck"][0] == 0
    assert p["l_shoulder"][0] == pytest.approx(0.175) == -p["r_shoulder"][0]  # actor's left +X


def test_prior_path_recovers_the_camera() -> None:
    true, uv = synthetic_torso_views(1, seed=5)[0]
    cal = calibrate(torso_tracks([uv]), prior=exact_prior(true))
    assert cal.method == "prior" and cal.camera.method == f"prior:hfov={true.hfov_deg:g}"
    assert cal.frame == 10
    assert cal.camera.f == pytest.approx(true.f)
    assert (cal.camera.cx, cal.camera.cy) == image_centre(1280, 720)
    assert rotation_angle_deg(cal.camera.R, true.R) < 1e-3
    assert np.allclose(cal.camera.t, true.t, atol=1e-4)
    assert cal.rms_px < 1e-3 and cal.camera.rms_px == cal.rms_px
    assert cal.camera.centre[2] > 0  # the actor faces the camera
    assert cal.tsai_focal_px == pytest.approx(true.f, rel=1e-6)  # reported, not used
    assert cal.tsai_spread > 0.1 and cal.alternative is not None
    assert any("ambiguous" in w for w in cal.warnings)
    assert cal.report_lines()[0] == "calibration: prior on frame 10"


def test_default_prior_and_actor_seen_from_behind() -> None:
    true, uv = synthetic_torso_views(1, seed=2)[0]
    mirrored = uv.copy()
    mirrored[:, 0] = 1279 - uv[:, 0]  # left and right swap places: the actor's back
    cal = calibrate(torso_tracks([mirrored]))
    assert cal.focal_px == pytest.approx(focal_prior(1280, 720).focal_px)
    assert cal.focal_source.endswith("(default for phone video)")
    assert cal.camera.centre[2] < 0


def test_tsai_method_is_the_papers() -> None:
    true, uv = synthetic_torso_views(1, seed=7)[0]
    cal = calibrate(torso_tracks([uv]), method="tsai")
    assert cal.method == "tsai" == cal.camera.method
    assert cal.focal_px == pytest.approx(true.f, rel=0.01)
    assert rotation_angle_deg(cal.camera.R, true.R) < 1e-3
    noisy = calibrate(
        torso_tracks([uv + np.random.default_rng(0).normal(0, 1, uv.shape)]), method="tsai"
    )
    assert any("unstable" in w for w in noisy.warnings)


def test_centred_actor_fails_tsai_but_not_auto() -> None:
    true, uv = synthetic_torso_views(1, centred=True, seed=1)[0]
    tracks = torso_tracks([uv])
    with pytest.raises(CalibrationError, match="frame 10: .*image centre"):
        calibrate(tracks, method="tsai")
    cal = calibrate(tracks, prior=exact_prior(true))
    assert cal.method == "prior" and math.isnan(cal.tsai_focal_px)
    assert any("Tsai could not run" in w for w in cal.warnings)
    assert rotation_angle_deg(cal.camera.R, true.R) < 1e-3


def test_an_exactly_frontal_centred_torso_gets_its_pose() -> None:
    """A rendered actor exactly facing the camera, centred: the spine's three blocks on the
    principal point's column, the shoulders mirror images (the true block centres of
    q-squat-tall-p10's first frame, its height and the default prior's focal length, to the
    last bit). OpenCV 5.1's IPPE returns NaN poses for exactly these numbers, and finite
    ones for a focal length one bit smaller; the general solver's pose, turned about the
    spine, stands in for them, and is the pose IPPE gives there."""
    world = np.column_stack([torso_plane(1.9500000000000004), np.zeros(5)])
    uv = np.array(
        [
            [639.5, 242.38331232710047],
            [639.5, 291.5797131275068],
            [639.5, 372.2417626074939],
            [685.4975696273699, 249.6088390072229],
            [593.5024303726301, 249.6088390072229],
        ]
    )
    cx, cy = image_centre(1280, 720)
    f = 1004.5987693551939
    R, t, rms = planar_pose(world, uv, f, cx, cy)[0]
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(t)) and rms < 3.0
    assert np.all((world @ R.T + t)[:, 2] > 0)
    assert (R @ np.array([0.0, 0.0, 1.0]))[2] < -0.9  # the torso faces the camera
    R1, t1, rms1 = planar_pose(world, uv, np.nextafter(f, 0.0), cx, cy)[0]
    assert rotation_angle_deg(R, R1) < 0.01
    assert np.allclose(t, t1, atol=1e-6) and rms == pytest.approx(rms1, abs=1e-6)


def test_auto_uses_tsai_only_when_stable() -> None:
    """At 1 m, strongly turned, five points do fix f; auto then takes Tsai's."""
    views = synthetic_torso_views(20, distance=1.0, seed=1)
    world = torso_plane()
    true, uv = min(views, key=lambda v: _tsai_spread(world, v[1], v[0].cx, v[0].cy, v[0].f))
    cal = calibrate(torso_tracks([uv]), prior=focal_prior(1280, 720, hfov_deg=40))
    assert cal.method == "tsai-focal" == cal.camera.method
    assert cal.focal_px == pytest.approx(true.f, rel=1e-6)
    far_true, far_uv = synthetic_torso_views(1, seed=4)[0]  # 4 m: never stable
    far = calibrate(torso_tracks([far_uv + 0.5]), prior=focal_prior(1280, 720, hfov_deg=40))
    assert far.method == "prior" and far.tsai_spread > 0.1


def test_first_frame_with_the_whole_torso() -> None:
    views = synthetic_torso_views(3, seed=9)
    tracks = torso_tracks([None, views[1][1], views[2][1]])
    assert calibrate(tracks).frame == 11
    assert calibrate(tracks, frame=12).frame == 12
    with pytest.raises(CalibrationError, match="never four of the five visible together; fix"):
        calibrate(torso_tracks([None, None]))
    with pytest.raises(CalibrationError, match="never all five visible together; fix"):
        calibrate(torso_tracks([None, None]), method="tsai")
    with pytest.raises(CalibrationError, match="from frame 13 on"):
        calibrate(tracks, frame=13)


def test_four_torso_blocks_give_the_pose_without_tsai() -> None:
    # a fist over the chest the whole clip long (boxing): no frame shows all five blocks
    true, uv = synthetic_torso_views(1, seed=4)[0]
    tracks = torso_tracks([uv])
    xy, state = tracks.xy.copy(), tracks.state.copy()
    chest = INDEX["chest"]
    xy[:, chest], state[:, chest] = np.nan, JointState.MISSING
    hidden = Tracks2D(tracks.frames, xy, np.where(state == 0, 1.0, 0.0), state, tracks.image_size)
    cal = calibrate(hidden, prior=FocalPrior(true.f, tracks.image_size, "t", "t"))
    assert cal.method == "prior" and np.isnan(cal.tsai_focal_px)
    assert any("four" in w and "chest hidden" in w for w in cal.warnings)
    assert np.all(np.isnan(cal.image_points[TORSO_POINTS.index("chest")]))
    # the mirror ambiguity of a flat target leaves two poses; the true one is among them
    cams = [cal.camera] + ([cal.alternative] if cal.alternative is not None else [])
    assert min(rotation_angle_deg(c.R, true.R) for c in cams) < 1.0
    with pytest.raises(CalibrationError, match="never all five"):
        calibrate(hidden, method="tsai")


@pytest.mark.parametrize("far", ["l_shoulder", "r_shoulder"])
def test_a_far_shoulder_hidden_all_clip_long_still_gives_the_pose(far: str) -> None:
    # Turned 20° away, the far shoulder's block never shows: the four left are the spine's
    # three, on one line, and a shoulder. Tracked to half a pixel, they give IPPE no
    # homography and no pose; the pose and its mirror about the spine come from SQPnP. One
    # shoulder 17.5 cm off the spine holds the turn about it to a few degrees (measured on
    # these 12 views: 0.8-14.3°, median 2.3°).
    turns = []
    for seed in range(12):
        true, uv = synthetic_torso_views(1, seed=seed)[0]
        uv = uv + np.random.default_rng(seed).normal(0.0, 0.5, uv.shape)
        tracks = torso_tracks([uv])
        xy, state = tracks.xy.copy(), tracks.state.copy()
        xy[:, INDEX[far]], state[:, INDEX[far]] = np.nan, JointState.MISSING
        hidden = Tracks2D(
            tracks.frames, xy, np.where(state == 0, 1.0, 0.0), state, tracks.image_size
        )
        cal = calibrate(hidden, prior=FocalPrior(true.f, tracks.image_size, "t", "t"))
        assert cal.rms_px < 1.0 and cal.camera.centre[2] > 0
        cams = [cal.camera] + ([cal.alternative] if cal.alternative is not None else [])
        turns.append(min(rotation_angle_deg(c.R, true.R) for c in cams))
        assert min(np.linalg.norm(c.t - true.t) for c in cams) < 0.1, seed
    assert max(turns) < 20.0 and np.median(turns) < 5.0, np.round(turns, 1)


def test_bad_calls() -> None:
    uv = synthetic_torso_views(1)[0][1]
    with pytest.raises(InputError, match="unknown calibration method"):
        calibrate(torso_tracks([uv]), method="magic")
    with pytest.raises(CalibrationError, match="image size is unknown"):
        calibrate(torso_tracks([uv], size=(0, 0)))


# --- measuring the method (method.md §4's caution) ------------------------------------------


def test_measured_like_method_md() -> None:
    """200 upright torsos at ~4 m, f = 1000 px (benchmarks/calibration.py prints the figures)."""
    exact = measure_calibration(0.0)
    assert exact.tsai_focal_error < 0.01 and exact.tsai_failures == 0
    assert exact.rotation_error_deg < 1e-3
    half = measure_calibration(0.5)
    assert half.tsai_focal_error > 0.3  # measured 55 %: Tsai's f is unusable
    assert half.rotation_error_deg < 2.0  # measured 1.3°
    assert half.translation_error_m < 0.03  # measured 1.6 cm
    two = measure_calibration(2.0)
    assert two.tsai_focal_error > 0.6  # measured 84 %
    assert two.rotation_error_deg < 10.0  # measured 8.0°; a mirror pose wins 40 % of the time
    off = measure_calibration(0.5, prior_error=0.1)  # a 10 % wrong prior moves depth, not pose
    assert off.rotation_error_deg < 2.0 and 0.3 < off.translation_error_m < 0.5
