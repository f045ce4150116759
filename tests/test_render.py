"""The synthetic suit-video renderer: its truth must be exactly what it drew."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tbha_core.errors import Cancelled, InputError, OutputError
from tbha_core.motion import Motion
from tbha_core.progress import CancelToken
from tbha_core.render import (
    MOTIONS,
    CameraSettings,
    EffectsSettings,
    LightSettings,
    Renderer,
    RenderSettings,
    load_truth,
    procedural_motion,
    render_clip,
    render_frame,
    scale_proportions,
    truth_path_for,
)
from tbha_core.render.body import estimate_height
from tbha_core.skeleton import INDEX, JOINTS, bone_lengths_from_positions, rest_pose

try:
    from tbha_core.suit import default_suit

    SUIT = default_suit()
except ImportError:  # the suit module is written concurrently; the default colours

    class _Suit:
        colours = {
            "red": (220, 25, 25),
            "yellow": (240, 200, 20),
            "green": (30, 160, 50),
            "blue": (20, 60, 200),
            "magenta": (215, 25, 160),
            "cyan": (25, 180, 205),
            "orange": (245, 100, 15),
            "purple": (90, 30, 190),
        }
        joints = {
            "hip": "red",
            "chest": "yellow",
            "neck": "red",
            "head": "black",
            "r_shoulder": "green",
            "r_elbow": "magenta",
            "r_hand": "orange",
            "l_shoulder": "blue",
            "l_elbow": "cyan",
            "l_hand": "purple",
            "r_hip": "green",
            "r_knee": "magenta",
            "r_foot": "orange",
            "l_hip": "blue",
            "l_knee": "cyan",
            "l_foot": "purple",
        }

    SUIT = _Suit()  # type: ignore[assignment]

CLEAN = EffectsSettings(noise_sigma=0.0, blur_sigma=0.0)
SMALL = RenderSettings(width=320, height=240, background="room", seed=3)


def _chroma(img_bgr: np.ndarray) -> np.ndarray:
    f = img_bgr[..., ::-1].astype(float)
    return f[..., :2] / np.maximum(f.sum(axis=-1, keepdims=True), 1.0)


def _colour_pixels(
    img: np.ndarray, rgb: tuple[int, int, int], centre: np.ndarray, radius: float
) -> np.ndarray:
    """(N, 2) pixel coordinates near ``centre`` whose chromaticity is that of ``rgb``."""
    want = np.array(rgb[:2], float) / sum(rgb)
    d = np.linalg.norm(_chroma(img) - want, axis=-1)
    vv, uu = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    near = (uu - centre[0]) ** 2 + (vv - centre[1]) ** 2 <= radius**2
    sel = (d < 0.06) & near & (img.max(axis=-1) > 40)
    return np.stack([uu[sel], vv[sel]], axis=1).astype(float)


@pytest.fixture(scope="module")
def wave() -> Motion:
    return procedural_motion("wave", duration=0.5, fps=10, seed=1)


def test_renders_are_deterministic(wave: Motion) -> None:
    s = SMALL.replace(
        effects=EffectsSettings(noise_sigma=3.0, jpeg_quality=60, brightness_noise=0.02),
        light=LightSettings(flicker_amp=0.1, flicker_hz=2.0),
    )
    a = Renderer(wave, s, SUIT)
    b = Renderer(wave, s, SUIT)
    for i in (0, 3):
        fa, fb = a.frame(i), b.frame(i)
        assert np.array_equal(fa.image, fb.image)
        assert np.array_equal(fa.blocks2d, fb.blocks2d)
    # Random access draws the same pixels as a fresh renderer of one frame.
    assert np.array_equal(render_frame(wave, 3, s, suit=SUIT).image, a.frame(3).image)
    assert not np.array_equal(
        a.frame(0).image, Renderer(wave, s.replace(seed=4), SUIT).frame(0).image
    )


def test_truth_projections_match_the_camera(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    truth = render_clip(wave, tmp_path / "w.mp4", SMALL, suit=SUIT)
    cam = truth.camera
    assert np.allclose(truth.joints3d, wave.positions)
    assert np.allclose(truth.joints2d, cam.project(truth.joints3d), atol=1e-9)
    assert np.allclose(truth.blocks2d, cam.project(truth.blocks3d), atol=1e-9)
    # Blocks sit on the body surface, a few centimetres from their joint centres.
    off = np.linalg.norm(truth.blocks3d - truth.joints3d, axis=-1)
    assert np.all(off[:, [j for j in range(16) if JOINTS[j] != "head"]] < 0.15)
    assert np.all(off > 0.02)
    assert cam.width == 320 and cam.height == 240
    assert cam.cx == pytest.approx(159.5) and cam.cy == pytest.approx(119.5)
    assert cam.hfov_deg == pytest.approx(60.0)


@pytest.mark.parametrize(
    "joint", ["chest", "hip", "r_shoulder", "l_shoulder", "r_knee", "l_knee", "r_hip", "neck"]
)
def test_block_pixels_centre_on_the_truth(joint: str) -> None:
    still = Motion(np.repeat(rest_pose(1.75)[None], 2, axis=0), 30.0, "tpose")
    s = RenderSettings(
        width=640,
        height=480,
        effects=CLEAN,
        background="plain",
        camera=CameraSettings.frontal(distance=3.0, height=1.2, pitch_deg=5.0),
    )
    fr = render_frame(still, 0, s, suit=SUIT)
    j = INDEX[joint]
    assert fr.visible[j] > 0.97
    rgb = SUIT.colours[SUIT.joints[joint]]
    pts = _colour_pixels(fr.image, rgb, fr.blocks2d[j], radius=20)
    assert len(pts) == pytest.approx(fr.area_px[j], rel=0.1)
    assert np.linalg.norm(pts.mean(axis=0) - fr.blocks2d[j]) < 1.0


def test_block_turned_away_is_invisible() -> None:
    turn = procedural_motion("turn", duration=2.1, fps=10, seed=0)  # 21 frames, 180 deg at 10
    fwd = np.cross(
        turn.positions[10, INDEX["l_hip"]] - turn.positions[10, INDEX["r_hip"]], [0.0, 1.0, 0.0]
    )
    assert fwd[2] < -0.9 * np.linalg.norm(fwd)  # the actor faces away from the camera
    fr = render_frame(turn, 10, SMALL.replace(effects=CLEAN), suit=SUIT)
    for name in JOINTS:
        j = INDEX[name]
        if name == "head":
            assert fr.visible[j] > 0.9  # the back of the head is all hair
            continue
        assert fr.visible[j] == 0.0
        assert fr.area_px[j] == 0
        rgb = SUIT.colours[SUIT.joints[name]]
        assert len(_colour_pixels(fr.image, rgb, fr.blocks2d[j], radius=8)) == 0
    # Frontal at the start: every block is in view.
    fr0 = render_frame(turn, 0, SMALL.replace(effects=CLEAN), suit=SUIT)
    assert np.all(fr0.visible > 0.6)


def test_a_forearm_across_the_chest_hides_part_of_its_block() -> None:
    rest = rest_pose(1.75)
    cross = rest.copy()
    chest = rest[INDEX["chest"]]
    cross[INDEX["r_elbow"]] = rest[INDEX["r_shoulder"]] + [0.05, -0.22, 0.20]
    cross[INDEX["r_hand"]] = chest + [0.0, 0.0, 0.20]
    s = RenderSettings(width=640, height=480, effects=CLEAN, background="plain")
    open_ = render_frame(Motion(rest[None], 30.0), 0, s, suit=SUIT)
    hidden = render_frame(Motion(cross[None], 30.0), 0, s, suit=SUIT)
    c = INDEX["chest"]
    assert 0.1 < hidden.visible[c] < 0.9
    rgb = SUIT.colours[SUIT.joints["chest"]]
    seen = len(_colour_pixels(hidden.image, rgb, hidden.blocks2d[c], 30))
    full = len(_colour_pixels(open_.image, rgb, open_.blocks2d[c], 30))
    assert seen / full == pytest.approx(hidden.visible[c], abs=0.05)
    assert hidden.area_px[c] == pytest.approx(seen, abs=3)


def test_foreshortening_keeps_visibility_but_shrinks_area() -> None:
    still = Motion(np.repeat(rest_pose(1.75)[None], 2, axis=0), 30.0, "tpose")
    base = RenderSettings(width=320, height=240, effects=CLEAN)
    front = render_frame(still, 0, base, suit=SUIT)
    side = render_frame(
        still, 0, base.replace(camera=CameraSettings.frontal(yaw_deg=55)), suit=SUIT
    )
    c = INDEX["chest"]
    assert side.visible[c] > 0.9
    assert side.area_px[c] < 0.8 * front.area_px[c]


def test_video_reads_back(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    for codec, ext in (("mp4v", ".mp4"), ("MJPG", ".avi")):
        out = tmp_path / f"clip{ext}"
        s = SMALL.replace(fps=10.0, effects=EffectsSettings(codec=codec))
        truth = render_clip(wave, out, s, suit=SUIT)
        cap = cv2.VideoCapture(str(out))
        assert cap.isOpened()
        n = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            assert img.shape == (240, 320, 3)
            n += 1
        assert n == truth.n_frames == wave.n_frames
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0)
        cap.release()
        assert truth_path_for(out).exists()


def test_truth_round_trips(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "rt.avi"
    s = SMALL.replace(effects=EffectsSettings(codec="MJPG", shutter=0.5, blur_samples=3))
    truth = render_clip(wave, out, s, suit=SUIT)
    back = load_truth(out)  # the video's path finds its truth
    assert np.array_equal(back.blocks2d, load_truth(str(out) + ".truth.npz").blocks2d)
    for name in ("joints3d", "joints2d", "blocks3d", "blocks2d", "visible", "area_px"):
        assert np.array_equal(getattr(back, name), getattr(truth, name))
    assert back.fps == truth.fps
    assert back.camera.to_dict() == truth.camera.to_dict()
    assert RenderSettings.from_json(back.settings) == s
    assert json.loads(back.suit)["joints"]["head"] == "black"
    with pytest.raises(InputError):
        load_truth(tmp_path / "missing.mp4")


def test_motion_blur_smears_but_truth_is_the_frame_instant(wave: Motion) -> None:
    sharp = Renderer(wave, SMALL.replace(effects=CLEAN), SUIT).frame(2)
    blurred = Renderer(
        wave,
        SMALL.replace(
            effects=EffectsSettings(noise_sigma=0, blur_sigma=0, shutter=1.0, blur_samples=4)
        ),
        SUIT,
    ).frame(2)
    assert np.array_equal(sharp.blocks2d, blurred.blocks2d)
    diff = np.abs(sharp.image.astype(int) - blurred.image.astype(int))
    assert diff.max() > 30  # the waving arm is smeared


def test_cancel_removes_the_partial_video(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    token = CancelToken()
    seen: list[int] = []

    def progress(done: int, total: int, stage: str) -> None:
        seen.append(done)
        if done == 2:
            token.cancel()

    out = tmp_path / "c.mp4"
    with pytest.raises(Cancelled):
        render_clip(wave, out, SMALL, suit=SUIT, progress=progress, cancel=token)
    assert seen == [1, 2]
    assert not out.exists() and not truth_path_for(out).exists()


def test_a_failed_render_leaves_the_earlier_video_and_truth_whole(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "clip.avi"
    s = SMALL.replace(fps=10.0, effects=EffectsSettings(codec="MJPG"))
    render_clip(wave, out, s, suit=SUIT)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(before) == ["clip.avi", "clip.avi.truth.npz"]
    token = CancelToken()
    during: list[list[str]] = []

    def progress(done: int, total: int, stage: str) -> None:
        during.append(sorted(p.name for p in tmp_path.iterdir()))
        if done == 3:
            token.cancel()

    with pytest.raises(Cancelled):
        render_clip(wave, out, s.replace(seed=7), suit=SUIT, progress=progress, cancel=token)
    # it rendered beside the target, under a name that keeps the container's extension
    partial = [n for n in during[-1] if n not in before]
    assert len(partial) == 1 and partial[0].startswith(".clip.") and partial[0].endswith(".avi")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_video_that_does_not_read_back_replaces_nothing(
    wave: Motion, tmp_path, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "clip.mp4"
    out.write_bytes(b"an earlier clip")

    class NoFrames:  # what cv2 finds in a file cut short by a full disk (no moov atom)
        def __init__(self, path: str) -> None:
            pass

        def isOpened(self) -> bool:
            return False

        def release(self) -> None:
            pass

    monkeypatch.setattr("tbha_core.render.clip.cv2.VideoCapture", NoFrames)
    with pytest.raises(OutputError, match="does not read back.*free space"):
        render_clip(wave, out, SMALL, suit=SUIT)
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    assert out.read_bytes() == b"an earlier clip"


def test_unwritable_video_is_an_output_error(wave: Motion, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(OutputError, match="does not exist; create it first"):
        render_clip(wave, tmp_path / "no" / "such" / "dir.mp4", SMALL, suit=SUIT)
    with pytest.raises(OutputError, match="with codec 'MJPG'.*MJPG with .avi"):
        render_clip(
            wave,
            tmp_path / "clip.mp3",
            SMALL.replace(effects=EffectsSettings(codec="MJPG")),
            suit=SUIT,
        )
    assert list(tmp_path.iterdir()) == []  # no temporary file left


@pytest.mark.parametrize("name", MOTIONS)
def test_procedural_motions_keep_bones_and_floor(name: str) -> None:
    m = procedural_motion(name, height=1.8, duration=2.0, fps=15, seed=2)
    assert m.positions.shape == (30, 16, 3)
    lengths = np.array([bone_lengths_from_positions(p) for p in m.positions])
    assert np.allclose(lengths, bone_lengths_from_positions(rest_pose(1.8)), atol=1e-9)
    feet = m.positions[:, [INDEX["r_foot"], INDEX["l_foot"]], 1].min(axis=1)
    assert feet.min() == pytest.approx(0.039 * 1.8, abs=1e-6)  # never through the floor
    assert np.ptp(m.positions, axis=0).max() > 0.1  # it moves
    assert not np.array_equal(
        m.positions, procedural_motion(name, height=1.8, duration=2.0, fps=15, seed=3).positions
    )


def test_scale_proportions_changes_size_and_proportions() -> None:
    m = procedural_motion("march", duration=1.0, fps=10)
    for h in (1.55, 1.95):
        tall = scale_proportions(m, height=h, limb_scale={"legs": 1.1, "arms": 0.9})
        old = bone_lengths_from_positions(m.positions)
        new = bone_lengths_from_positions(tall.positions)
        k = h / estimate_height(m.positions)
        assert new[INDEX["chest"]] == pytest.approx(old[INDEX["chest"]] * k)
        assert new[INDEX["r_knee"]] == pytest.approx(old[INDEX["r_knee"]] * k * 1.1)
        assert new[INDEX["l_hand"]] == pytest.approx(old[INDEX["l_hand"]] * k * 0.9)
        # Bone directions are kept.
        for j in (INDEX["r_knee"], INDEX["l_elbow"]):
            p = INDEX["r_hip"] if j == INDEX["r_knee"] else INDEX["l_shoulder"]
            a = m.positions[:, j] - m.positions[:, p]
            b = tall.positions[:, j] - tall.positions[:, p]
            cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
            assert np.allclose(cos, 1.0)
        feet = tall.positions[:, [INDEX["r_foot"], INDEX["l_foot"]], 1]
        assert feet.min() > 0.0
    with pytest.raises(ValueError):
        scale_proportions(m, limb_scale={"tail": 2.0})
    same = scale_proportions(m, limb_scale={"arm": 0.9, "leg": 1.1})  # singular names too
    assert np.allclose(
        same.positions, scale_proportions(m, limb_scale={"arms": 0.9, "legs": 1.1}).positions
    )


def test_settings_are_checked() -> None:
    with pytest.raises(ValueError):
        RenderSettings(background="beach")
    with pytest.raises(ValueError):
        RenderSettings(width=321)
    with pytest.raises(ValueError):
        CameraSettings(eye=(0, 1, 3))
    with pytest.raises(ValueError):
        EffectsSettings(codec="h264x")
    assert EffectsSettings(blur_samples=4).blur_samples == 5
    cam = CameraSettings.frontal(distance=3.0, yaw_deg=90.0).build(320, 240, np.zeros(3))
    assert np.allclose(cam.centre[[0, 2]], [3.0, 0.0])  # yaw 90 = on the actor's left (+X)
