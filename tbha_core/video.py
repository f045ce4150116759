"""Reading the actor's video: metadata, exact random access and fast sequential decoding.

Anything OpenCV's FFmpeg backend reads is accepted (H.264/MP4, MOV, AVI, VP9/WebM, MPEG-4
part 2, MJPG...). Frames are ``(height, width, 3)`` uint8 **BGR**, upright: the container's
rotation (a phone's portrait flag) is applied, and ``width``/``height`` are after rotation.

Frame ``i`` is, by definition, the ``i``-th frame of a straight decode from the start.

Frame count
-----------
``CAP_PROP_FRAME_COUNT`` comes from the container and can be wrong (a truncated copy keeps
its header; some containers only estimate it). It is verified with one seek: read the last
reported frame, then read on until the decoder stops. If that seek fails (the file ends
early), a binary search over seeks finds the last frame that decodes and reads on from
there (the last few frames of a cut file decode only sequentially). Only when the count is
unknown, or the frame timestamps do not follow the frame rate (variable frame rate, where a
seek cannot be trusted), is the whole file decoded to count it.

Seeking
-------
``frame(i)`` reads forward when ``i`` is a little ahead of the decoder (cheaper than a
seek: the cost model is measured as it runs), and seeks otherwise. Every seek is checked:
the timestamp of the frame it lands on must be the one frame ``i`` has at a constant frame
rate. If the seek landed early it reads forward; if late or unidentifiable it seeks to an
earlier point (1, 4, 16 s back) and reads forward; failing that it reopens the file and
decodes from the start. Files with a variable frame rate always take that last path, so
they are exact but slow to scrub; re-encode them at a constant rate. (Limit: a file is taken
as constant-rate when its last frame's timestamp sits within a quarter frame of the grid; a
file that drops and repeats frames in between and still ends on the grid is not detected.)
On the two reference clips (H.264 with one keyframe, VP9 with four) OpenCV's own seek
lands exactly on every frame; the check costs one property read.

Threads
-------
A :class:`Video` may be shared between threads: ``frame()`` is serialised by a lock, and
``iter_frames()`` opens its own decoder, so a worker thread can iterate while the GUI thread
calls ``frame()``. Frames from ``frame()`` are read-only (they live in the cache): copy one
before drawing on it. Frames from ``iter_frames()`` are fresh and writeable. An iterator
already running keeps its own decoder, so it is not affected by ``close()``.
"""

from __future__ import annotations

import logging
import math
import operator
import os
import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from tbha_core.errors import VideoError

log = logging.getLogger(__name__)

# OpenCV's own warnings ("can't be used to capture by name"...) go straight to stderr; TBHA
# says what went wrong itself. tbha_core/__init__ sets OPENCV_LOG_LEVEL before cv2 loads, but
# cv2 may have been imported first (by an application or a test), so set it here as well.
if os.environ.get("OPENCV_LOG_LEVEL", "").upper() == "ERROR":
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)

DEFAULT_FPS = 30.0
DEFAULT_CACHE_MB = 256.0
_MAX_SANE_FRAMES = 100_000_000  # beyond this the container's count is garbage
_PTS_TOLERANCE = 0.25  # of a frame period: how far a timestamp may sit from its grid slot
_BACKOFF_SECONDS = (1.0, 4.0, 16.0)
_STILL_IMAGE_SUFFIXES = frozenset(
    {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".exr", ".jp2"}
)
_CONVERT_HINT = "convert it to MP4 (H.264), e.g. ffmpeg -i IN -c:v libx264 -pix_fmt yuv420p OUT.mp4"


@dataclass(frozen=True, slots=True)
class VideoInfo:
    """What a video file holds, as TBHA will read it.

    n_frames:        frames that actually decode (verified, see module docstring).
    fps:             frames per second (``DEFAULT_FPS`` if the file does not say).
    width, height:   pixels, after the container's rotation is applied.
    codec:           FourCC of the video stream, e.g. ``"h264"``, ``"VP90"``, ``"MJPG"``.
    reported_frames: the container's own frame count (-1 if it gives none).
    rotation:        degrees of rotation the container asked for (already applied).
    fps_known:       False if ``fps`` is the fallback.
    constant_rate:   False if timestamps do not follow ``fps`` (seeks are then slow).
    """

    path: Path
    n_frames: int
    fps: float
    width: int
    height: int
    codec: str
    reported_frames: int
    rotation: int = 0
    fps_known: bool = True
    constant_rate: bool = True

    @property
    def duration(self) -> float:
        """Seconds: ``n_frames / fps``."""
        return self.n_frames / self.fps

    @property
    def truncated(self) -> bool:
        """True if fewer frames decode than the container says (a cut or partial copy)."""
        return 0 < self.n_frames < self.reported_frames


@dataclass(frozen=True, slots=True)
class _Timing:
    """Where frame ``i``'s timestamp should be: ``pts0_ms + i * period_ms`` (if constant)."""

    pts0_ms: float
    period_ms: float
    constant_rate: bool = True

    def index_of(self, pts_ms: float) -> int | None:
        if not self.constant_rate or not math.isfinite(pts_ms):
            return None
        k = round((pts_ms - self.pts0_ms) / self.period_ms)
        off = abs(pts_ms - (self.pts0_ms + k * self.period_ms))
        return k if k >= 0 and off <= _PTS_TOLERANCE * self.period_ms else None


def _fourcc(value: float) -> str:
    code = int(value) if math.isfinite(value) and value > 0 else 0
    return "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4)).strip("\0 ") or "?"


def _as_bgr(frame: np.ndarray) -> np.ndarray:
    if frame.dtype == np.uint16:
        frame = (frame >> 8).astype(np.uint8)
    elif frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2BGR)
    return frame


def _looks_like_text(path: Path) -> bool:
    """True if the file starts with plain text (notes, JSON...), which no video does."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError:
        return False
    if head.startswith(b"YUV4MPEG2"):  # raw Y4M video starts with a text header
        return False
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:  # a character cut at the 512th byte is still text
        if exc.start < len(head) - 4:
            return False
        text = head[: exc.start].decode("utf-8")
    return bool(text) and all(c.isprintable() or c in "\t\r\n" for c in text)


def _check_path(path: Path) -> None:
    if path.suffix.lower() == ".tbha":
        raise VideoError(
            f"{path} is a TBHA session, not a video: run it with tbha run --session {path}, "
            "or open it in tbha-gui"
        )
    if not path.exists():
        raise VideoError(f"video file not found: {path}; check the path and the file name")
    if path.is_dir():
        raise VideoError(f"{path} is a folder, not a video file; choose a video file inside it")
    if not os.access(path, os.R_OK):
        raise VideoError(f"cannot read {path}: permission denied; copy it somewhere you can read")
    if path.stat().st_size == 0:
        raise VideoError(f"{path} is empty (0 bytes); copy or export the video again")
    if path.suffix.lower() in _STILL_IMAGE_SUFFIXES:
        raise VideoError(f"{path} is a still image, not a video; choose a video file (MP4, MOV...)")
    if _looks_like_text(path):
        raise VideoError(f"{path} is a text file, not a video; choose a video file (MP4, MOV...)")


def _open_capture(path: Path, threads: int = 0) -> cv2.VideoCapture:
    """Open ``path`` with FFmpeg; ``threads`` decoder threads (0 = FFmpeg's choice)."""
    try:
        params = [cv2.CAP_PROP_N_THREADS, threads] if threads > 0 else []
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, params)
        opened = cap.isOpened()
        if opened:
            # On by default in the FFmpeg backend; set it so frames are always upright.
            # (It is not accepted as an open() parameter, only as a property.)
            cap.set(cv2.CAP_PROP_ORIENTATION_AUTO, 1)
    except cv2.error:
        opened = False
    if not opened:
        raise VideoError(
            f"cannot open {path} as a video: it holds no video stream FFmpeg can read (audio "
            f"only, not a video, or damaged/incomplete: a copy cut short loses its index); "
            f"{_CONVERT_HINT}"
        )
    if _fourcc(cap.get(cv2.CAP_PROP_FOURCC)).lower() in {"ansi", "bint", "xbin", "idf"}:
        cap.release()
        raise VideoError(f"{path} is a text file, not a video; choose a video file (MP4, MOV...)")
    return cap


class _Decoder:
    """One ``cv2.VideoCapture`` that knows its position: ``next`` is the index read() returns.

    ``next == -1`` means unknown (after a failed read); the next access then seeks.
    Used by one thread at a time.
    """

    def __init__(self, path: Path, timing: _Timing | None = None, threads: int = 0) -> None:
        self.path = path
        self.timing = timing
        self._cap = _open_capture(path, threads)
        self.next = 0
        self.seek_s = 0.05  # running estimate of one seek's cost
        self.grab_s = 0.005  # running estimate of one sequential frame's cost
        self._shape: tuple[int, ...] | None = None  # of the last frame read

    def close(self) -> None:
        self._cap.release()

    def pts_ms(self) -> float:
        return float(self._cap.get(cv2.CAP_PROP_POS_MSEC))

    def prop(self, prop_id: int) -> float:
        return float(self._cap.get(prop_id))

    def read(self) -> np.ndarray | None:
        """The frame at ``next`` (and advance), or None at the end or on a decode failure."""
        try:
            # Decode into a fresh array made here, while this thread holds the GIL: left to
            # itself, OpenCV allocates the frame through numpy in the middle of the read, and
            # taking the GIL back there costs a decoding thread up to one switch interval
            # per frame while another thread computes (tbha_core.tracking).
            if self._shape is None:
                ok, frame = self._cap.read()
            else:
                ok, frame = self._cap.read(np.empty(self._shape, np.uint8))
        except cv2.error:
            ok, frame = False, None
        if not ok or frame is None or frame.size == 0:
            self.next = -1
            return None
        self.next += 1 if self.next >= 0 else 0
        self._shape = frame.shape if frame.dtype == np.uint8 else None
        return _as_bgr(frame)

    def skip(self, count: int) -> bool:
        """Decode ``count`` frames without converting them; False if the stream ended."""
        t0 = time.perf_counter()
        for _ in range(count):
            try:
                ok = self._cap.grab()
            except cv2.error:
                ok = False
            if not ok:
                self.next = -1
                return False
            self.next += 1
        if count:
            self.grab_s = 0.8 * self.grab_s + 0.2 * (time.perf_counter() - t0) / count
        return True

    def restart(self) -> None:
        """Reopen the file: the one way back to frame 0 that no container can get wrong."""
        self._cap.release()
        self._cap = _open_capture(self.path)
        self.next = 0

    def seek_read(self, i: int) -> np.ndarray | None:
        """Unverified: ask OpenCV to seek to ``i`` and read; None if that fails."""
        try:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, float(i))
        except cv2.error:
            return None
        self.next = i
        return self.read()

    def read_at(self, i: int) -> np.ndarray | None:
        """Exactly frame ``i`` (of a straight decode), or None if it does not decode."""
        if self.next == i:
            return self.read()
        ahead = i - self.next if self.next >= 0 else -1
        constant = self.timing is None or self.timing.constant_rate
        if ahead > 0 and (not constant or ahead * self.grab_s <= self.seek_s):
            return self.read() if self.skip(ahead) else None
        t0 = time.perf_counter()
        frame = self._verified_seek(i)
        self.seek_s = 0.8 * self.seek_s + 0.2 * (time.perf_counter() - t0)
        return frame

    def _verified_seek(self, i: int) -> np.ndarray | None:
        timing = self.timing
        if timing is not None and timing.constant_rate and i > 0:
            frame = self.seek_read(i)
            landed = timing.index_of(self.pts_ms()) if frame is not None else None
            if landed == i:
                return frame
            if landed is not None and landed < i:
                self.next = landed + 1
                return self.read() if self.skip(i - landed - 1) else None
            log.debug("%s: seek to frame %d landed on %s; seeking earlier", self.path, i, landed)
            for back in _BACKOFF_SECONDS:
                j = i - max(1, round(back * 1000.0 / timing.period_ms))
                if j <= 0:
                    break
                frame = self.seek_read(j)
                landed = timing.index_of(self.pts_ms()) if frame is not None else None
                if landed is not None and landed <= i:
                    self.next = landed + 1
                    if landed == i:
                        return frame
                    return self.read() if self.skip(i - landed - 1) else None
            log.info(
                "%s: seeks are inexact here; decoding from the start to frame %d", self.path, i
            )
        self.restart()
        return self.read() if self.skip(i) else None


def _count_frames(dec: _Decoder, reported: int, timing: _Timing) -> tuple[int, bool]:
    """(frames that decode, constant rate?) with as few decodes as the file allows.

    Also sets ``dec.seek_s`` from the first seek, the start of the cost model of ``read_at``.
    """
    if not 1 <= reported <= _MAX_SANE_FRAMES:
        return _count_by_decoding(dec, timing)
    last = reported - 1
    t0 = time.perf_counter()
    landed = last > 0 and dec.seek_read(last) is not None
    dec.seek_s = max(0.002, time.perf_counter() - t0)
    if not landed:
        good, bad = 0, last  # frame 0 decodes (it was read on opening); ``last`` does not
        while bad - good > 1:
            mid = (good + bad) // 2
            if dec.seek_read(mid) is None:
                bad = mid
            else:
                good = mid
        if good == 0:
            dec.restart()
            dec.skip(1)
        elif dec.seek_read(good) is None:
            return _count_by_decoding(dec, timing)
        last = good
    # The decoder has just returned frame ``last``; the last few frames of a cut file only
    # come out of a sequential read, so read on to the real end.
    pts = dec.pts_ms()
    n = last + 1
    while dec.skip(1):
        n += 1
        pts = dec.pts_ms()
    if timing.index_of(pts) == n - 1:
        return n, True
    log.info("%s: timestamps do not follow the frame rate; counting by decoding", dec.path)
    return _count_by_decoding(dec, timing)


def _count_by_decoding(dec: _Decoder, timing: _Timing) -> tuple[int, bool]:
    dec.restart()
    n, pts = 0, float("nan")
    while dec.skip(1):
        n += 1
        pts = dec.pts_ms()
    return n, n == 0 or timing.index_of(pts) == n - 1


def _inspect(path: Path) -> tuple[VideoInfo, _Decoder, np.ndarray]:
    """Open ``path``, read frame 0 and verify the frame count. Caller owns the decoder."""
    _check_path(path)
    dec = _Decoder(path)
    try:
        first = dec.read()
        if first is None:
            raise VideoError(
                f"{path} has no video frames (audio only, or empty); choose a file with video"
            )
        pts0 = dec.pts_ms()
        fps = dec.prop(cv2.CAP_PROP_FPS)
        fps_known = math.isfinite(fps) and 0.5 <= fps <= 1000.0
        if not fps_known:
            log.warning("%s does not say its frame rate; assuming %g fps", path, DEFAULT_FPS)
            fps = DEFAULT_FPS
        raw_count = dec.prop(cv2.CAP_PROP_FRAME_COUNT)
        reported = int(raw_count) if math.isfinite(raw_count) and raw_count > 0 else -1
        timing = _Timing(pts0 if math.isfinite(pts0) else 0.0, 1000.0 / fps)
        n, constant = _count_frames(dec, reported, timing)
        dec.timing = _Timing(timing.pts0_ms, timing.period_ms, constant)
        if not constant:
            log.warning(
                "%s has a variable frame rate: random access decodes from the start and will be "
                "slow; re-encode it at a constant rate for fast scrubbing",
                path,
            )
        if 0 < reported and n < reported:
            log.warning(
                "%s says it has %d frames but only %d decode; it is probably truncated (an "
                "incomplete copy or download); using the frames that decode",
                path,
                reported,
                n,
            )
        elif n != reported:
            log.info("%s: container says %d frames, %d decode", path, reported, n)
        rotation = dec.prop(cv2.CAP_PROP_ORIENTATION_META)
        info = VideoInfo(
            path=path,
            n_frames=n,
            fps=float(fps),
            width=int(first.shape[1]),
            height=int(first.shape[0]),
            codec=_fourcc(dec.prop(cv2.CAP_PROP_FOURCC)),
            reported_frames=reported,
            rotation=int(rotation) if math.isfinite(rotation) else 0,
            fps_known=fps_known,
            constant_rate=constant,
        )
    except BaseException:
        dec.close()
        raise
    return info, dec, first


def probe(path: str | os.PathLike[str]) -> VideoInfo:
    """Metadata of the video at ``path``, with a verified frame count (costs about one seek)."""
    info, dec, _ = _inspect(Path(path))
    dec.close()
    return info


class _FrameCache:
    """Least-recently-used frames, bounded in frames."""

    def __init__(self, max_frames: int) -> None:
        self.max_frames = max(0, max_frames)
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()

    def get(self, i: int) -> np.ndarray | None:
        frame = self._frames.get(i)
        if frame is not None:
            self._frames.move_to_end(i)
        return frame

    def put(self, i: int, frame: np.ndarray) -> None:
        if self.max_frames == 0:
            return
        self._frames[i] = frame
        self._frames.move_to_end(i)
        while len(self._frames) > self.max_frames:
            self._frames.popitem(last=False)

    def clear(self) -> None:
        self._frames.clear()

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def nbytes(self) -> int:
        return sum(f.nbytes for f in self._frames.values())


class Video:
    """An open video: exact random access (``frame``) and fast sequential reading.

    Use :func:`open_video` to make one; close it (or use ``with``) to free the decoder.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        cache_mb: float = DEFAULT_CACHE_MB,
        cache_frames: int | None = None,
    ) -> None:
        self._info, self._dec, first = _inspect(Path(path))
        frame_bytes = max(1, first.nbytes)
        limit = int(max(0.0, cache_mb) * 2**20) // frame_bytes
        if cache_frames is not None:
            limit = min(limit, max(0, int(cache_frames)))
        self._cache = _FrameCache(limit)
        self._lock = threading.Lock()
        self._closed = False
        first.setflags(write=False)
        self._cache.put(0, first)

    # -- metadata -------------------------------------------------------------------------
    @property
    def info(self) -> VideoInfo:
        return self._info

    @property
    def path(self) -> Path:
        return self._info.path

    @property
    def n_frames(self) -> int:
        return self._info.n_frames

    @property
    def fps(self) -> float:
        return self._info.fps

    @property
    def width(self) -> int:
        return self._info.width

    @property
    def height(self) -> int:
        return self._info.height

    @property
    def duration(self) -> float:
        return self._info.duration

    @property
    def cache_capacity(self) -> int:
        """How many frames the cache may hold."""
        return self._cache.max_frames

    @property
    def cached_frames(self) -> int:
        return len(self._cache)

    @property
    def cache_nbytes(self) -> int:
        return self._cache.nbytes

    # -- frames ---------------------------------------------------------------------------
    def _check_index(self, i: int, what: str = "frame") -> int:
        i = operator.index(i)
        n = self._info.n_frames
        if not 0 <= i < n:
            cut = ""
            if self._info.truncated:
                cut = f" (the file says {self._info.reported_frames}; it is truncated)"
            raise VideoError(
                f"{what} {i} is past the end of {self.path.name}: it has {n} frames, "
                f"0 to {n - 1}{cut}"
            )
        return i

    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` as a read-only ``(height, width, 3)`` uint8 BGR array."""
        i = self._check_index(i)
        with self._lock:
            if self._closed:
                raise VideoError(f"{self.path.name} was closed; open the video again")
            cached = self._cache.get(i)
            if cached is not None:
                return cached
            frame = self._dec.read_at(i)
            if frame is None:
                raise VideoError(
                    f"cannot decode frame {i} of {self.path}; the file may be damaged; "
                    f"export it again or {_CONVERT_HINT}"
                )
            frame.setflags(write=False)
            self._cache.put(i, frame)
            return frame

    def iter_frames(
        self, start: int = 0, stop: int | None = None, *, prefetch: int = 8
    ) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` for ``start <= index < stop`` in order, at decode speed.

        A background thread with its own decoder fills a queue of ``prefetch`` frames, so
        decoding overlaps the caller's work; ``prefetch=0`` decodes in the caller's thread.
        Frames are fresh, writeable arrays. Breaking out of the loop stops the thread.
        """
        n = self._info.n_frames
        stop = n if stop is None else operator.index(stop)
        start = operator.index(start)
        if not 0 <= start <= stop <= n:
            raise VideoError(
                f"frame range {start}..{stop} is outside {self.path.name} (0..{n}); "
                f"give 0 <= start <= stop <= {n}"
            )
        if self._closed:
            raise VideoError(f"{self.path.name} was closed; open the video again")
        timing = self._dec.timing
        if prefetch <= 0:
            return _decode_range(self.path, timing, start, stop)
        return _threaded(self.path, timing, start, stop, prefetch)

    # -- lifetime -------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._dec.close()
                self._cache.clear()

    def __enter__(self) -> Video:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __len__(self) -> int:
        return self._info.n_frames

    def __repr__(self) -> str:
        i = self._info
        return f"Video({str(i.path)!r}, {i.width}x{i.height}, {i.n_frames} frames, {i.fps:g} fps)"


def open_video(
    path: str | os.PathLike[str],
    *,
    cache_mb: float = DEFAULT_CACHE_MB,
    cache_frames: int | None = None,
) -> Video:
    """Open the video at ``path`` for reading; raises :class:`VideoError` if it cannot.

    The frame cache holds at most ``cache_mb`` megabytes and, if given, ``cache_frames``.
    """
    return Video(path, cache_mb=cache_mb, cache_frames=cache_frames)


def _decode_range(
    path: Path, timing: _Timing | None, start: int, stop: int, threads: int = 0
) -> Iterator[tuple[int, np.ndarray]]:
    dec = _Decoder(path, timing, threads)
    try:
        frame = dec.read_at(start) if start < stop else None
        for i in range(start, stop):
            if frame is None:
                raise VideoError(
                    f"decoding {path} stopped at frame {i} of {stop}; the file may be damaged "
                    f"or was changed while open; {_CONVERT_HINT}"
                )
            yield i, frame
            frame = dec.read() if i + 1 < stop else None
    finally:
        dec.close()


_DONE = object()


def _threaded(
    path: Path, timing: _Timing | None, start: int, stop: int, prefetch: int
) -> Iterator[tuple[int, np.ndarray]]:
    """Frames decoded ahead by a thread, handed over with as few thread switches as it can.

    Each time the decoding thread runs Python (a wake-up, the end of a decode) while the
    consumer computes, the consumer waits for the interpreter lock and then for the OS to
    wake it: on a two-core machine tracking ran 0.15-0.3 ms a frame slower beside the
    decoder than on frames in memory. So the decoder does not wake once a frame: when
    ``prefetch`` frames wait it sleeps until the consumer has left half of them or fewer,
    then decodes until ``prefetch`` wait again (one wake-up per half a queue of frames), and
    both sides use C-level queues. Inside ``track`` (medians of 4 x 7 runs, against a
    ``queue.Queue`` and a wake-up a frame): blur-kick 1.73 -> 1.67 ms a frame, boxing
    1.80 -> 1.77, cluttered-jacks 1.77 -> 1.77; over the tracker's step alone, boxing
    1.64 -> 1.55.
    """
    frames: queue.SimpleQueue[object] = queue.SimpleQueue()
    wake: queue.SimpleQueue[None] = queue.SimpleQueue()
    low = prefetch // 2  # the consumer wakes the decoder when this many frames still wait
    # counts only their own thread writes (the interpreter lock makes each read whole)
    made = [0]
    taken = [0]
    halt = threading.Event()

    def work() -> None:
        try:
            # One decoder thread: the consumer works on the other core, and FFmpeg's own
            # threading spends about twice the CPU per frame for no gain in throughput here
            # (720p MPEG-4: 1.14 ms of CPU per frame single-threaded, 2.30 ms threaded).
            for item in _decode_range(path, timing, start, stop, threads=1):
                while made[0] - taken[0] >= prefetch and not halt.is_set():
                    wake.get()  # a stale token only makes the loop test again
                if halt.is_set():
                    return
                frames.put(item)
                made[0] += 1
        except Exception as exc:  # handed to the consumer, re-raised there
            frames.put(exc)
        frames.put(_DONE)

    worker = threading.Thread(target=work, name=f"decode:{path.name}", daemon=True)
    worker.start()
    try:
        while True:
            item = frames.get()
            if item is _DONE:
                return
            if isinstance(item, Exception):
                raise item
            taken[0] += 1
            if made[0] - taken[0] == low:
                wake.put(None)
            yield item  # type: ignore[misc]
    finally:
        halt.set()
        wake.put(None)
        worker.join()
