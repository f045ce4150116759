"""tbha_core.video on two real files (tests/data/video) and on bad files made in tmp_path."""

from __future__ import annotations

import logging
import random
import threading
import time
import wave
from pathlib import Path

import cv2
import numpy as np
import pytest
from corpus.makers import rotated_copy, variable_rate_copy  # MP4 box edits, shared

from tbha_core import video as video_mod
from tbha_core.errors import VideoError
from tbha_core.video import Video, VideoInfo, open_video, probe

DATA = Path(__file__).parent / "data" / "video"
CAM01 = DATA / "pose2sim" / "cam01.mp4"  # H.264, portrait, 60 fps, index at the end
DEMO = DATA / "sports2d" / "demo.mp4"  # VP9 + AAC, 30 fps, index at the start


def straight_decode(path: Path) -> list[np.ndarray]:
    """Ground truth: every frame of a plain OpenCV read loop from the start."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


@pytest.fixture(scope="module")
def truth() -> dict[Path, list[np.ndarray]]:
    return {CAM01: straight_decode(CAM01), DEMO: straight_decode(DEMO)}


# -- MP4 box surgery, to make rotated and variable-frame-rate variants --------------------
def write_video(path: Path, n: int, fourcc: str = "MJPG", size: tuple[int, int] = (64, 48)) -> None:
    """A synthetic clip whose frame k is uniformly grey level 20*k (identifiable)."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25, size)
    assert w.isOpened()
    for k in range(n):
        w.write(np.full((size[1], size[0], 3), (20 * k) % 256, np.uint8))
    w.release()


# -- the two real files ---------------------------------------------------------------------
def test_phone_clip_metadata_portrait_upright() -> None:
    with open_video(CAM01) as v:
        assert (v.n_frames, v.fps, v.width, v.height) == (100, 60.0, 1080, 1920)
        assert v.duration == pytest.approx(100 / 60)
        assert v.frame(0).shape == (1920, 1080, 3)
        assert v.info.codec == "h264" and v.info.rotation == 0 and not v.info.truncated


def test_vp9_clip_with_audio_metadata() -> None:
    info = probe(DEMO)
    assert isinstance(info, VideoInfo)
    assert (info.n_frames, info.fps, info.width, info.height) == (230, 30.0, 1768, 994)
    assert info.codec == "VP90" and info.constant_rate and info.fps_known
    assert info.duration == pytest.approx(230 / 30)


@pytest.mark.parametrize("path", [CAM01, DEMO], ids=["h264", "vp9"])
def test_random_access_equals_straight_decode(path: Path, truth: dict) -> None:
    frames = truth[path]
    with open_video(path) as v:
        assert v.n_frames == len(frames)
        order = list(range(len(frames)))
        random.Random(7).shuffle(order)
        sample = order[:15] + [len(frames) - 1, 0, 1, 2, 10]  # plus forward steps
        for i in sample:
            got = v.frame(i)
            assert got.dtype == np.uint8 and got.shape == (v.height, v.width, 3)
            assert np.array_equal(got, frames[i]), f"frame {i}"


@pytest.mark.parametrize("path", [CAM01, DEMO], ids=["h264", "vp9"])
def test_iter_frames_equals_straight_decode(path: Path, truth: dict) -> None:
    frames = truth[path]
    with open_video(path) as v:
        got = list(v.iter_frames())
        assert [i for i, _ in got] == list(range(len(frames)))
        assert all(np.array_equal(f, frames[i]) for i, f in got)
        start, stop = len(frames) // 3, len(frames) // 3 + 7
        part = list(v.iter_frames(start, stop, prefetch=0))
        assert [i for i, _ in part] == list(range(start, stop))
        assert all(np.array_equal(f, frames[i]) for i, f in part)


@pytest.mark.parametrize(
    ("suffix", "fourcc"),
    [(".avi", "MJPG"), (".avi", "XVID"), (".mp4", "mp4v"), (".mov", "mp4v"), (".webm", "VP80"),
     (".webm", "VP90"), (".mkv", "FFV1")],
)  # fmt: skip
def test_containers_and_codecs_cv2_can_write(tmp_path: Path, suffix: str, fourcc: str) -> None:
    path = tmp_path / f"clip{suffix}"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25, (96, 64))
    if not w.isOpened():
        pytest.skip(f"this OpenCV cannot write {fourcc} in {suffix}")
    for k in range(40):
        img = np.full((64, 96, 3), (6 * k) % 256, np.uint8)
        cv2.putText(img, str(k), (4, 50), cv2.FONT_HERSHEY_SIMPLEX, 1.5, (255, 255, 255), 3)
        w.write(img)
    w.release()
    frames = straight_decode(path)
    with open_video(path) as v:
        assert v.n_frames == len(frames) == 40 and (v.width, v.height) == (96, 64)
        order = list(range(40))
        random.Random(3).shuffle(order)
        for i in order:
            assert np.array_equal(v.frame(i), frames[i]), f"frame {i}"


def test_inexact_seeks_are_corrected(monkeypatch: pytest.MonkeyPatch, truth: dict) -> None:
    """If OpenCV lands early or late, the timestamp check notices and reads forward."""
    frames = truth[DEMO]
    v = open_video(DEMO, cache_frames=0)
    real = video_mod._Decoder.seek_read
    lands = {}

    def sloppy(self: video_mod._Decoder, i: int) -> np.ndarray | None:
        miss = lands.setdefault(i, random.Random(i).choice([-3, -1, 1, 2]))
        frame = real(self, min(max(0, i + miss), len(frames) - 1))
        self.next = i + 1  # claims it hit i
        return frame

    monkeypatch.setattr(video_mod._Decoder, "seek_read", sloppy)
    for i in [200, 17, 150, 3, 229, 90, 45]:
        assert np.array_equal(v.frame(i), frames[i]), f"frame {i}"
    v.close()


def test_rotation_flag_is_applied(tmp_path: Path, truth: dict) -> None:
    rotated = tmp_path / "rotated.mp4"
    rotated_copy(CAM01, rotated)
    with open_video(rotated) as v:
        assert (v.width, v.height, v.info.rotation) == (1920, 1080, 90)
        for i in (0, 57):
            upright = cv2.rotate(truth[CAM01][i], cv2.ROTATE_90_CLOCKWISE)
            assert np.array_equal(v.frame(i), upright)


def test_variable_frame_rate_is_exact(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    src, vfr = tmp_path / "cfr.mp4", tmp_path / "vfr.mp4"
    write_video(src, 10, fourcc="mp4v")
    variable_rate_copy(src, vfr)
    frames = straight_decode(vfr)
    with caplog.at_level(logging.WARNING), open_video(vfr) as v:
        assert v.n_frames == len(frames) == 10
        assert not v.info.constant_rate
        for i in [9, 3, 7, 1, 8, 0, 5]:
            assert np.array_equal(v.frame(i), frames[i]), f"frame {i}"
    assert "variable frame rate" in caplog.text


@pytest.mark.parametrize("path", [CAM01, DEMO], ids=["h264", "vp9"])
@pytest.mark.parametrize("header", [-1, 1, 37, 231, 5000, float("nan")])
def test_frame_count_does_not_trust_the_header(
    path: Path, header: float, monkeypatch: pytest.MonkeyPatch, truth: dict
) -> None:
    """Whatever the container claims, n_frames is what decodes."""
    real = video_mod._Decoder.prop

    def lying(self: video_mod._Decoder, prop_id: int) -> float:
        return header if prop_id == cv2.CAP_PROP_FRAME_COUNT else real(self, prop_id)

    monkeypatch.setattr(video_mod._Decoder, "prop", lying)
    with open_video(path) as v:
        assert v.n_frames == len(truth[path])
        assert v.info.truncated == (header > len(truth[path]))
        last = len(truth[path]) - 1
        assert np.array_equal(v.frame(last), truth[path][last])


def test_unknown_frame_rate_falls_back_to_30(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    real = video_mod._Decoder.prop

    def no_fps(self: video_mod._Decoder, prop_id: int) -> float:
        return 0.0 if prop_id == cv2.CAP_PROP_FPS else real(self, prop_id)

    monkeypatch.setattr(video_mod._Decoder, "prop", no_fps)
    with caplog.at_level(logging.WARNING):
        info = probe(DEMO)
    assert info.fps == 30.0 and not info.fps_known and info.n_frames == 230
    assert "frame rate" in caplog.text


# -- cache, threads, lifetime ---------------------------------------------------------------
def test_cache_is_bounded_by_frames_and_megabytes() -> None:
    with open_video(CAM01, cache_frames=5) as v:
        for i in range(0, 40, 3):
            v.frame(i)
        assert v.cached_frames == v.cache_capacity == 5
    frame_mb = 1768 * 994 * 3 / 2**20
    with open_video(DEMO, cache_mb=3 * frame_mb + 0.1) as v:
        for i in range(10):
            v.frame(i)
        assert v.cache_capacity == v.cached_frames == 3
        assert v.cache_nbytes <= (3 * frame_mb + 0.1) * 2**20
    with open_video(DEMO) as v:  # default: about 256 MB
        assert v.cache_capacity == int(256 * 2**20) // (1768 * 994 * 3)


def test_cached_frames_are_read_only() -> None:
    with open_video(CAM01) as v:
        with pytest.raises(ValueError):
            v.frame(3)[0, 0, 0] = 1
        _, fresh = next(iter(v.iter_frames()))
        fresh[0, 0, 0] = 1  # iter_frames gives writeable copies


def test_frame_from_one_thread_while_another_iterates(truth: dict) -> None:
    frames = truth[CAM01]
    errors: list[str] = []
    with open_video(CAM01, cache_frames=2) as v:

        def work() -> None:
            for i, f in v.iter_frames():
                if not np.array_equal(f, frames[i]):
                    errors.append(f"iter {i}")

        worker = threading.Thread(target=work)
        worker.start()
        for i in [90, 5, 60, 30, 99, 1]:
            if not np.array_equal(v.frame(i), frames[i]):
                errors.append(f"frame {i}")
        worker.join()
    assert errors == []


def test_leaving_iteration_early_stops_the_decoder_thread() -> None:
    with open_video(DEMO) as v:
        for i, _ in v.iter_frames(prefetch=2):
            if i == 3:
                break
    assert not [t for t in threading.enumerate() if t.name.startswith("decode:")]


def test_every_prefetch_hands_over_every_frame_and_stays_bounded(
    truth: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The decoder sleeps while ``prefetch`` frames wait and is woken at half of them: each
    queue length hands over every frame in order (at 1, a wake-up at ``max(1, prefetch //
    2)`` frames left would never come) and the decoder is never further ahead of the
    consumer than ``prefetch`` frames queued and the one it has in hand."""
    frames = truth[DEMO][:24]
    decoded = [0]
    read = video_mod._Decoder.read

    def counting(self: video_mod._Decoder) -> np.ndarray | None:
        decoded[0] += 1
        return read(self)

    monkeypatch.setattr(video_mod._Decoder, "read", counting)
    with open_video(DEMO) as v:
        for prefetch in (1, 2, 3, 8):
            got: list[tuple[int, np.ndarray]] = []
            ahead: list[int] = []
            decoded[0] = 0

            def consume(
                prefetch: int = prefetch,
                got: list[tuple[int, np.ndarray]] = got,
                ahead: list[int] = ahead,
            ) -> None:
                for i, f in v.iter_frames(0, len(frames), prefetch=prefetch):
                    time.sleep(0.02)  # a consumer slower than the decoder (5 ms a frame)
                    ahead.append(decoded[0] - (i + 1))
                    got.append((i, f))

            worker = threading.Thread(target=consume, daemon=True)
            worker.start()
            worker.join(timeout=30)
            assert not worker.is_alive(), f"prefetch={prefetch}: the hand-over hung"
            assert [i for i, _ in got] == list(range(len(frames))), f"prefetch={prefetch}"
            assert all(np.array_equal(f, frames[i]) for i, f in got)
            assert max(ahead) <= prefetch + 1, f"prefetch={prefetch}: {max(ahead)} ahead"


def test_bad_indices_and_closed_video() -> None:
    v = open_video(CAM01)
    for bad in (100, -1, 10_000):
        with pytest.raises(VideoError, match="past the end"):
            v.frame(bad)
    with pytest.raises(VideoError, match="outside"):
        list(v.iter_frames(50, 101))
    v.close()
    with pytest.raises(VideoError, match="closed"):
        v.frame(1)


# -- bad files ------------------------------------------------------------------------------
def _one_line_error(path: Path, match: str) -> VideoError:
    with pytest.raises(VideoError, match=match) as err:
        open_video(path)
    assert "\n" not in str(err.value)
    with pytest.raises(VideoError):
        probe(path)
    return err.value


def test_missing_file_and_folder(tmp_path: Path) -> None:
    _one_line_error(tmp_path / "nope.mp4", "not found")
    _one_line_error(tmp_path, "is a folder")


def test_zero_byte_garbage_text_and_image(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    _one_line_error(empty, "empty")
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(np.random.default_rng(0).bytes(20_000))
    _one_line_error(garbage, "cannot open")
    text = tmp_path / "notes.txt"  # FFmpeg would "play" this as ANSI art
    text.write_text("hello\n" * 200)
    _one_line_error(text, "text file")
    image = tmp_path / "still.png"
    cv2.imwrite(str(image), np.zeros((8, 8, 3), np.uint8))
    _one_line_error(image, "still image")


def test_audio_only_and_zero_frame_files(tmp_path: Path) -> None:
    audio = tmp_path / "sound.wav"
    with wave.open(str(audio), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(8000)
        w.writeframes(b"\0\0" * 8000)
    _one_line_error(audio, "cannot open")
    zero = tmp_path / "zero.avi"
    write_video(zero, 0)
    _one_line_error(zero, "no video frames")


def test_one_frame_avi_loads(tmp_path: Path) -> None:
    one = tmp_path / "one.avi"
    write_video(one, 1)
    with open_video(one) as v:
        assert (v.n_frames, v.width, v.height, v.info.codec) == (1, 64, 48, "MJPG")
        assert v.frame(0).shape == (48, 64, 3)
        assert [i for i, _ in v.iter_frames()] == [0]
        with pytest.raises(VideoError, match="past the end"):
            v.frame(1)


def test_truncated_mp4_index_at_start(
    tmp_path: Path, truth: dict, caplog: pytest.LogCaptureFixture
) -> None:
    """Cut mid-stream: it opens, reports the frames that decode and warns."""
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(DEMO.read_bytes()[: DEMO.stat().st_size // 2])
    decodable = len(straight_decode(cut))
    assert 0 < decodable < 230
    with caplog.at_level(logging.WARNING):
        v = open_video(cut)
    assert "truncated" in caplog.text
    assert v.n_frames == decodable and v.info.reported_frames == 230 and v.info.truncated
    assert np.array_equal(v.frame(decodable - 1), truth[DEMO][decodable - 1])
    assert len(list(v.iter_frames())) == decodable
    with pytest.raises(VideoError, match="truncated"):
        v.frame(decodable)
    v.close()


def test_truncated_mp4_index_at_end(tmp_path: Path) -> None:
    """Cut before its index (moov) is written: cannot open at all."""
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(CAM01.read_bytes()[: CAM01.stat().st_size // 2])
    _one_line_error(cut, "cannot open")


def test_video_class_is_what_open_video_returns() -> None:
    v = open_video(CAM01)
    assert isinstance(v, Video) and len(v) == 100 and "1080x1920" in repr(v)
    v.close()
