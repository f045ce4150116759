"""The camera's pitch from the room's vertical lines (tbha_core.vertical), on rendered rooms
whose camera is known."""

from __future__ import annotations

import numpy as np
import pytest

from tbha_core.camera import Camera
from tbha_core.render import CameraSettings, Renderer, RenderSettings, procedural_motion
from tbha_core.torso_ambiguity import up_from_pitch
from tbha_core.vertical import DEFAULT_PITCH_DEG, actor_box, camera_pitch, find_vertical

SIZE = (640, 360)


def _room(background: str, pitch: float, roll: float = 0.0):  # type: ignore[no-untyped-def]
    camera = CameraSettings(pitch_deg=pitch, height=1.2 if pitch < 10 else 2.3, roll_deg=roll)
    settings = RenderSettings(width=SIZE[0], height=SIZE[1], background=background, camera=camera)
    renderer = Renderer(procedural_motion("wave", height=1.75, duration=0.2), settings, None)
    frame = renderer.frame(0)
    up = np.asarray(renderer.camera.R) @ np.array([0.0, 1.0, 0.0])  # the world's up, camera
    return frame, renderer.camera, up


@pytest.mark.parametrize("background", ["room", "cluttered"])
@pytest.mark.parametrize("pitch", [5.0, 20.0])
def test_the_rooms_verticals_give_the_cameras_pitch(background: str, pitch: float) -> None:
    frame, cam, up = _room(background, pitch)
    found = find_vertical(frame.image, cam.f, cam.cx, cam.cy, actor_box(frame.blocks2d, SIZE))
    assert found is not None
    true_pitch = float(np.degrees(np.arcsin(-up[2])))
    assert abs(true_pitch - pitch) < 1e-6  # the renderer's camera is what was asked for
    assert abs(found.pitch_deg - pitch) < 0.5, found
    assert abs(found.roll_deg) < 0.5 and found.lines >= 10
    assert np.degrees(np.arccos(np.clip(found.up @ up, -1, 1))) < 0.5
    # a focal length 10 % short reads the pitch short by as much (its tangent scales)
    short = find_vertical(frame.image, 0.9 * cam.f, cam.cx, cam.cy, actor_box(frame.blocks2d, SIZE))
    assert short is not None
    expect = np.degrees(np.arctan(0.9 * np.tan(np.radians(found.pitch_deg))))
    assert abs(short.pitch_deg - expect) < 0.3


def test_a_rolled_camera_shows_its_roll() -> None:
    frame, cam, up = _room("room", 10.0, roll=4.0)
    found = find_vertical(frame.image, cam.f, cam.cx, cam.cy, actor_box(frame.blocks2d, SIZE))
    assert found is not None
    assert np.degrees(np.arccos(np.clip(found.up @ up, -1, 1))) < 0.5
    assert 3.0 < abs(found.roll_deg) < 5.0 and abs(found.pitch_deg - 10.0) < 0.7
    # the reconstruction's up from the two angles is the camera's (one convention for both)
    rebuilt = up_from_pitch(found.pitch_deg, found.roll_deg)
    assert np.degrees(np.arccos(np.clip(rebuilt @ up, -1, 1))) < 0.5


def test_a_plain_wall_leaves_the_prior() -> None:
    frame, cam, _ = _room("plain", 20.0)
    assert (
        find_vertical(frame.image, cam.f, cam.cx, cam.cy, actor_box(frame.blocks2d, SIZE)) is None
    )
    pitch, roll, line = camera_pitch(frame.image, frame.blocks2d, cam)
    assert (
        pitch is None
        and roll == 0.0
        and f"{DEFAULT_PITCH_DEG:.1f}° down (assumed" in line
        and "--pitch" in line
    )
    noise = np.random.default_rng(1).integers(0, 255, (360, 640, 3), dtype=np.uint8)
    assert find_vertical(noise, cam.f, cam.cx, cam.cy) is None


def test_the_actors_own_edges_are_left_out() -> None:
    """Before a plain wall the suit's long edges (legs, trunk) are the only steep lines, and
    they do not meet where the room's verticals would: the actor's box must keep them out."""
    frame, cam, _ = _room("plain", 20.0)
    edges = find_vertical(frame.image, cam.f, cam.cx, cam.cy, None)
    assert edges is not None and abs(edges.pitch_deg - 20.0) > 3.0  # what they would say
    assert (
        find_vertical(frame.image, cam.f, cam.cx, cam.cy, actor_box(frame.blocks2d, SIZE)) is None
    )


def test_a_given_pitch_is_taken_as_given() -> None:
    cam = Camera(f=500.0, cx=320.0, cy=180.0)
    pitch, roll, line = camera_pitch(None, np.full((16, 2), np.nan), cam, 12.5)
    assert pitch == 12.5 and roll == 0.0 and line == "camera pitch 12.5° down (given)"
