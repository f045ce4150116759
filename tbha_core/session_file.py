"""The session file (``.tbha``): reading, migrating, writing, and the recovery copies.

UTF-8 JSON, human-readable, one frame per line in the arrays::

    {"format": "tbha-session", "version": 2, "app_version": "0.1.0", "saved": "...",
     "video": {"path": "clip.mp4", "n_frames": 300, "fps": 30.0, "width": 1920, ...},
     "suit": {...}, "range": {"start": 0, "end": 300 | null},
     "labels": {"hip": [x, y] | null, ...} | null,
     "corrections": {"57": {"l_hand": [x, y]}, ...},
     "settings": {"height": 1.75, "focal_mm": null, ..., "tracker": {...}},
     "tracks": {"frames": [...], "x": [[16 values]...], "y": ..., "confidence": ...,
                "state": ["tttmtt...", ...], "area": [[16 values]...]} | null,
     "points": {"frames": [...], "xyz": ..., "flags": ..., "confidence": ...,
                "bone_lengths": [...], ...} | null,
     "points_stale": false, "camera": {...} | null,
     "view": {"frame": 12}}

A recovery copy is the same document with ``"recovery": {"session_path": ... | null}``.

Versions. ``version`` is the schema version (:data:`SCHEMA_VERSION`). A file of an older
version is brought up to date on reading by the chain :data:`MIGRATIONS` (``MIGRATIONS[v]``
turns a version-``v`` document into version ``v + 1``; the steps run in order), in memory
only: the file on disk keeps its version until the session is saved, which writes the current
one. A file of a newer version is refused with a message that says to update TBHA. To change
the schema: raise :data:`SCHEMA_VERSION`, add the step from the previous version (a function
of the parsed JSON, never edited once released), and commit a file written by the previous
version under ``tests/data/sessions/`` (the tests load every file there).

* Version 1: the first schema.
* Version 2: the 3D points keep each joint's confidence (``"points": {"confidence": [[16
  values in 0..1] per frame]}``, :attr:`Points3D.confidence`). A version-1 file had none:
  :func:`tbha_core.session_steps.v1_to_v2` gives it the confidence its reconstruction
  had computed. The tracks' ``"area"`` (each tracked block's area in pixels,
  :attr:`Tracks2D.area`) is optional within version 2: a file without it reads as tracks
  whose areas are unknown, and a reader that does not know it passes it by.

The decoders here check every value they take (type, range, shape) and raise ``ValueError``
with a short, one-line reason; :meth:`tbha_core.session.Session.from_dict` prefixes the file
and the section.
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tbha_core._version import __version__
from tbha_core.atomic import write_text
from tbha_core.camera import Camera
from tbha_core.errors import SessionError
from tbha_core.points import Points3D
from tbha_core.session_steps import v1_to_v2
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS
from tbha_core.tracks import JointState, Tracks2D

if TYPE_CHECKING:
    from tbha_core.session import Session

log = logging.getLogger(__name__)

SCHEMA_VERSION = 2
SUFFIX = ".tbha"
FORMAT = "tbha-session"

#: A schema step: the parsed JSON of version v (a private copy) -> the JSON of version v + 1.
Migration = Callable[[dict[str, Any]], dict[str, Any]]


#: ``MIGRATIONS[v]`` turns a version-``v`` document into version ``v + 1``. See the module
#: docstring for how to add one.
MIGRATIONS: dict[int, Migration] = {1: v1_to_v2}

#: Corrections: video frame -> joint index -> (x, y) pixels.
Corrections = dict[int, dict[int, tuple[float, float]]]

STATE_LETTER = {
    JointState.TRACKED: "t",
    JointState.MISSING: "m",
    JointState.CORRECTED: "c",
    JointState.INTERPOLATED: "i",
}
LETTER_STATE = {v: k for k, v in STATE_LETTER.items()}


# -- the file --------------------------------------------------------------------------------
def read_session_file(path: Path) -> dict[str, Any]:
    """The JSON of a session file, header checked and migrated to :data:`SCHEMA_VERSION`."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SessionError(f"session file {path} does not exist") from None
    except IsADirectoryError:
        raise SessionError(f"{path} is a folder; choose a session file ({SUFFIX})") from None
    except OSError as exc:
        raise SessionError(f"cannot read session file {path}: {exc.strerror or exc}") from None
    try:
        content = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SessionError(f"{path} is not a TBHA session (not UTF-8 text)") from None
    try:
        data = json.loads(content)
    except json.JSONDecodeError as exc:
        raise SessionError(
            f"{path} line {exc.lineno}: not valid JSON ({exc.msg}); the file was edited or damaged"
        ) from None
    except RecursionError:
        raise SessionError(f"{path} is not a TBHA session (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer of thousands of digits
        raise SessionError(
            f"{path}: not valid JSON ({short(str(exc), 60)}); the file was edited or damaged"
        ) from None
    if not isinstance(data, dict):
        raise SessionError(f"{path} is not a TBHA session (expected a JSON object)")
    return migrate(data, str(path))


def check_header(d: Mapping[str, Any], where: str) -> int:
    """The document's schema version; :class:`SessionError` if it is not a session we read."""
    if not isinstance(d, Mapping) or d.get("format") != FORMAT:
        raise SessionError(f'{where} is not a TBHA session (no "format": "{FORMAT}")')
    version = d.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise SessionError(f'{where}: "version" must be a positive integer, got {short(version)}')
    if version > SCHEMA_VERSION:
        app = d.get("app_version", "?")
        app = app[:20] if isinstance(app, str) and app.isprintable() else short(app, 20)
        raise SessionError(
            f"{where} was written by a newer TBHA ({app}, session version "
            f"{short(version, 20)}); this is TBHA {__version__} (version {SCHEMA_VERSION}): "
            "update TBHA to open it"
        )
    return version


def document_header() -> dict[str, Any]:
    """The first keys of a document this TBHA writes: format, schema version, app version."""
    return {"format": FORMAT, "version": SCHEMA_VERSION, "app_version": __version__}


def migrate(d: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``d`` brought to :data:`SCHEMA_VERSION` by the :data:`MIGRATIONS` chain (a new dict;
    ``d`` is not changed). A current document comes back as a shallow copy."""
    version = check_header(d, where)
    doc = dict(d)
    while version < SCHEMA_VERSION:
        step = MIGRATIONS.get(version)
        if step is None:
            raise SessionError(
                f"{where}: this TBHA cannot read session version {version} "
                f"(no update from it to version {version + 1})"
            )
        try:
            doc = step(copy.deepcopy(doc))
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            raise SessionError(
                f"{where}: cannot update it from session version {version}: "
                f"{_one_line(str(exc))}; the file was edited or damaged"
            ) from None
        version += 1
        doc["version"] = version
    return doc


def dumps(d: Mapping[str, Any]) -> str:
    """JSON with nested objects indented and each list of numbers (a frame) on one line."""
    return _dump(d, 0) + "\n"


def write_session_file(path: str | os.PathLike[str], d: Mapping[str, Any]) -> None:
    """Write the document ``d`` to ``path`` atomically (an old file is replaced only when done)."""
    write_text(path, dumps(d))


def _dump(obj: Any, level: int) -> str:
    pad, inner = "  " * level, "  " * (level + 1)
    if isinstance(obj, Mapping):
        if not obj:
            return "{}"
        items = [f"{inner}{json.dumps(str(k))}: {_dump(v, level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, (list, tuple)):
        if all(not isinstance(x, (Mapping, list, tuple)) for x in obj):
            return json.dumps(list(obj), allow_nan=False)
        if not obj:
            return "[]"
        return "[\n" + ",\n".join(inner + _dump(x, level + 1) for x in obj) + "\n" + pad + "]"
    return json.dumps(obj, allow_nan=False)


# -- checked values ----------------------------------------------------------------------------
def short(value: object, limit: int = 40) -> str:
    """A short, one-line rendering of a value for a message (any size, any nesting)."""
    try:
        text = repr(value)
    except (RecursionError, ValueError):  # deep nesting; an int too long to print
        return "a value too large to show"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _one_line(text: str, limit: int = 80) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def obj(v: Any, what: str) -> Mapping[str, Any]:
    if not isinstance(v, Mapping):
        raise ValueError(f"{what} must be an object {{...}}, got {short(v)}")
    return v


def seq(v: Any, what: str, n: int | None = None) -> Sequence[Any]:
    if not isinstance(v, (list, tuple)):
        raise ValueError(f"{what} must be a list [...], got {short(v)}")
    if n is not None and len(v) != n:
        raise ValueError(f"{what} must have {n} entries, got {len(v)}")
    return v


def integer(v: Any, what: str, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        else:
            raise ValueError(f"{what} must be a whole number, got {short(v)}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        span = f"{lo if lo is not None else '-inf'}..{hi if hi is not None else 'inf'}"
        raise ValueError(f"{what} must be in {span}, got {short(v)}")
    return int(v)


def real(
    v: Any, what: str, lo: float | None = None, hi: float | None = None, positive: bool = False
) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{what} must be a number, got {short(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise ValueError(f"{what} is too large, got {short(v)}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be a finite number, got {short(v)}")
    if positive and not x > 0:
        raise ValueError(f"{what} must be positive, got {short(v)}")
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise ValueError(f"{what} must be in {lo}..{hi}, got {short(v)}")
    return x


def string(v: Any, what: str) -> str:
    if not isinstance(v, str) or not v:
        raise ValueError(f"{what} must be a non-empty text, got {short(v)}")
    return v


def xy_pair(v: Any, what: str) -> tuple[float, float]:
    p = seq(v, what, 2)
    return (real(p[0], what), real(p[1], what))


def frame_key(key: Any, what: str) -> int:
    """A frame number written as an object key ("57")."""
    if not isinstance(key, str) or not key.isascii() or not key.strip().isdigit():
        raise ValueError(f"{what}: {short(key)} is not a frame number")
    return int(key)


def _rows(rows: Any, n: int, width: int, what: str, allow_null: bool = True) -> np.ndarray:
    """(n, width) floats from n lists of ``width`` numbers (null = NaN where allowed)."""
    rows = seq(rows, what, n)
    out = np.full((n, width), np.nan)
    for r, row in enumerate(seq(x, f"{what} row {i}", width) for i, x in enumerate(rows)):
        for c, v in enumerate(row):
            if v is None and allow_null:
                continue
            out[r, c] = real(v, f"{what}[{r}][{c}]")
    return out


# -- codecs of the parts ---------------------------------------------------------------------------
def portable_path(p: Path, base_dir: Path | None) -> str:
    p = Path(os.path.abspath(p))
    if base_dir is not None:
        try:
            return p.relative_to(base_dir).as_posix()
        except ValueError:
            pass
    return str(p)


def xy_or_none(p: np.ndarray) -> list[float] | None:
    return [float(p[0]), float(p[1])] if np.all(np.isfinite(p)) else None


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def labels_to_dict(labels: np.ndarray) -> dict[str, list[float] | None]:
    return {n: xy_or_none(labels[j]) for j, n in enumerate(JOINTS)}


def labels_from_dict(d: Any) -> np.ndarray:
    d = obj(d, "labels")
    unknown = [k for k in d if k not in INDEX]
    if unknown:
        raise ValueError(f"unknown joint(s) {', '.join(short(k) for k in unknown[:5])}")
    xy = np.full((N_JOINTS, 2), np.nan)
    for name, p in d.items():
        if p is not None:
            xy[INDEX[name]] = xy_pair(p, f"label of {name}")
    xy.setflags(write=False)
    return xy


def corrections_to_dict(corrections: Corrections) -> dict[str, dict[str, list[float]]]:
    return {
        str(f): {JOINTS[j]: [p[0], p[1]] for j, p in sorted(row.items())}
        for f, row in sorted(corrections.items())
        if row
    }


def corrections_from_dict(d: Any, n_frames: int) -> Corrections:
    out: Corrections = {}
    for f, row in obj(d, "corrections").items():
        frame = frame_key(f, "corrections")
        if n_frames and not 0 <= frame < n_frames:
            raise ValueError(f"frame {frame} is outside the video (0..{n_frames - 1})")
        for name, p in obj(row, f"frame {frame}").items():
            if name not in INDEX:
                raise ValueError(f"frame {frame}: unknown joint {short(name)}")
            out.setdefault(frame, {})[INDEX[name]] = xy_pair(p, f"frame {frame}: {name}")
    return out


def tracks_to_dict(t: Tracks2D) -> dict[str, Any]:
    states = ["".join(STATE_LETTER[JointState(int(s))] for s in row) for row in t.state]
    out: dict[str, Any] = {
        "joints": list(JOINTS),
        "image_size": [int(v) for v in t.image_size],
        "fps": t.fps,
        "state_letters": {v: k.label for k, v in STATE_LETTER.items()},
        "frames": [int(f) for f in t.frames],
        "x": [[_num(v) for v in row] for row in t.xy[:, :, 0]],
        "y": [[_num(v) for v in row] for row in t.xy[:, :, 1]],
        "confidence": [[float(v) for v in row] for row in t.confidence],
        "state": states,
    }
    if t.area is not None:
        out["area"] = [[_num(round(float(v), 1)) for v in row] for row in t.area]
    return out


def _frames(v: Any, n_frames: int, what: str) -> np.ndarray:
    hi = n_frames - 1 if n_frames else None
    frames = np.array(
        [integer(f, f"{what} frame", 0, hi) for f in seq(v, f"{what} frames")], dtype=np.int64
    )
    if frames.size > 1 and np.any(np.diff(frames) <= 0):
        raise ValueError(f"{what} frames must be strictly increasing")
    return frames


def tracks_from_dict(d: Any, n_frames: int = 0) -> Tracks2D:
    """``n_frames``: the video's length (frames must lie in it), 0 if there is no video."""
    d = obj(d, "tracks")
    if list(seq(d.get("joints", JOINTS), "joints")) != list(JOINTS):
        raise ValueError("joints are not TBHA's 16 joints in TBHA's order")
    frames = _frames(d["frames"], n_frames, "tracks")
    n = len(frames)
    x = _rows(d["x"], n, N_JOINTS, "x")
    y = _rows(d["y"], n, N_JOINTS, "y")
    if np.any(np.isnan(x) != np.isnan(y)):
        raise ValueError("x and y must be known (or null) together")
    conf = _rows(d["confidence"], n, N_JOINTS, "confidence", allow_null=False)
    if np.any((conf < 0) | (conf > 1)):
        raise ValueError("confidence must lie in 0..1")
    rows = seq(d["state"], "state", n)
    state = np.zeros((n, N_JOINTS), np.uint8)
    for r, s in enumerate(rows):
        if not isinstance(s, str) or len(s) != N_JOINTS:
            raise ValueError(f"state row {r} must be a text of 16 letters, got {short(s)}")
        for j, ch in enumerate(s):
            if ch not in LETTER_STATE:
                raise ValueError(f"state row {r}: unknown letter {ch!r} (t, m, c, i)")
            state[r, j] = LETTER_STATE[ch]
    w, h = seq(d.get("image_size", (0, 0)), "image_size", 2)
    size = (integer(w, "image width", 0), integer(h, "image height", 0))
    fps = real(d.get("fps", 30.0), "tracks fps", positive=True)
    area = None
    if d.get("area") is not None:
        area = _rows(d["area"], n, N_JOINTS, "area")
        if np.any(area < 0):
            raise ValueError("area must not be negative")
    return Tracks2D(frames, np.stack([x, y], axis=-1), conf, state, size, fps, area=area)


def show_corrections(tracks: Tracks2D, corrections: Corrections) -> Tracks2D:
    """``tracks`` with every correction on a tracked frame shown there (state corrected), as
    :meth:`Session.set_correction` shows a new one. A file's tracks normally show them all
    already; corrections made while a re-tracking ran and saved before it ended may not."""
    for frame, row in sorted(corrections.items()):
        if frame not in tracks.frames:
            continue
        r = tracks.row_of(frame)
        for j, p in sorted(row.items()):
            if tracks.state[r, j] != JointState.CORRECTED or tuple(tracks.xy[r, j]) != p:
                tracks = tracks.with_joint(frame, j, p, JointState.CORRECTED)
    return tracks


def points_to_dict(p: Points3D) -> dict[str, Any]:
    meta = {
        k: v
        for k, v in p.meta.items()
        if isinstance(v, (int, float, str, bool))
        and not (isinstance(v, float) and not math.isfinite(v))
    }
    return {
        "joints": list(JOINTS),
        "units": "m, world frame, Y up",
        "fps": p.fps,
        "frames": [int(f) for f in p.frames],
        "xyz": [[_num(v) for v in row.reshape(-1)] for row in p.xyz],
        "flags": [[int(v) for v in row] for row in p.flags],
        "confidence": [[float(v) for v in row] for row in p.confidence],
        "bone_lengths": [float(v) for v in p.bone_lengths],
        "meta": meta,
    }


def points_from_dict(d: Any, camera: Camera | None, n_frames: int = 0) -> Points3D:
    d = obj(d, "points")
    frames = _frames(d["frames"], n_frames, "points")
    n = len(frames)
    xyz = _rows(d["xyz"], n, N_JOINTS * 3, "xyz").reshape(n, N_JOINTS, 3)
    flags = np.array(
        [
            [integer(v, "flag", 0, 255) for v in seq(row, "flags row", N_JOINTS)]
            for row in seq(d["flags"], "flags", n)
        ],
        dtype=np.uint8,
    )
    conf = _rows(d["confidence"], n, N_JOINTS, "confidence", allow_null=False)
    if np.any((conf < 0) | (conf > 1)):
        raise ValueError("confidence must lie in 0..1")
    bones = np.array(
        [real(v, "bone length", lo=0.0) for v in seq(d["bone_lengths"], "bone_lengths", N_JOINTS)]
    )
    meta: dict[str, object] = {}
    for k, v in obj(d.get("meta") or {}, "meta").items():
        if isinstance(v, float) and not math.isfinite(v):
            continue
        if not isinstance(v, (str, int, float, bool)):
            raise ValueError(f"meta {short(k)} must be a number or a text, got {short(v)}")
        meta[str(k)] = v
    fps = real(d.get("fps", 30.0), "points fps", positive=True)
    return Points3D(
        frames,
        xyz.reshape(n, N_JOINTS, 3),
        flags.reshape(n, N_JOINTS),
        bones,
        camera,
        fps,
        meta,
        conf.reshape(n, N_JOINTS),
    )


def camera_from_dict(d: Any) -> Camera:
    d = obj(d, "camera")
    rotation = np.array(
        [
            [real(v, "R") for v in seq(row, "R row", 3)]
            for row in seq(d.get("R", np.eye(3).tolist()), "R", 3)
        ]
    )
    t = np.array([real(v, "t") for v in seq(d.get("t", [0, 0, 0]), "t", 3)])
    method = d.get("method", "unknown")
    rms = d.get("rms_px")
    return Camera(
        f=real(d["f"], "f", positive=True),
        cx=real(d["cx"], "cx"),
        cy=real(d["cy"], "cy"),
        R=rotation,
        t=t,
        width=integer(d.get("width", 0), "width", 0),
        height=integer(d.get("height", 0), "height", 0),
        kappa1=real(d.get("kappa1", 0.0), "kappa1"),
        method=method if isinstance(method, str) else short(method),
        rms_px=float("nan") if rms is None else real(rms, "rms_px", lo=0.0),
    )


# -- recovery copies ---------------------------------------------------------------------
def recovery_name(session: Session) -> str:
    """File name of the session's recovery copy: one per session file (or video if untitled)."""
    key = session.path or (session.video.path if session.video else None)
    name = str(Path(os.path.abspath(key))) if key is not None else "untitled"
    return hashlib.sha1(name.encode("utf-8")).hexdigest()[:16] + SUFFIX


def write_recovery(session: Session, folder: str | os.PathLike[str]) -> Path:
    """Write the session's unsaved state to ``folder/recovery_name`` atomically; returns the
    path. The copy keeps the video path absolute and names the session file it belongs to;
    it does not make the session clean."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    d = session.to_dict(base_dir=None)
    d["recovery"] = {"session_path": None if session.path is None else str(session.path.resolve())}
    target = folder / recovery_name(session)
    write_session_file(target, d)
    return target


def recovery_of(d: Mapping[str, Any]) -> tuple[bool, Path | None]:
    """(is a recovery copy, the session file it belongs to) of a session document."""
    rec = d.get("recovery")
    if rec is None:
        return False, None
    sp = obj(rec, "recovery").get("session_path")
    return True, None if sp is None else Path(string(sp, "recovery session_path"))


@dataclass(frozen=True, slots=True)
class RecoveryFile:
    """A recovery copy found on disk: what it belongs to and whether it is worth offering."""

    path: Path
    session_path: Path | None
    video_path: Path | None
    written: float  # mtime, seconds since the epoch

    @property
    def newer_than_session(self) -> bool:
        """True unless the session file it belongs to was saved after it."""
        if self.session_path is None or not self.session_path.exists():
            return True
        return self.written > self.session_path.stat().st_mtime


def find_recovery(folder: str | os.PathLike[str]) -> Iterator[RecoveryFile]:
    """Recovery copies in ``folder``, newest first (unreadable ones are skipped and logged)."""
    folder = Path(folder)
    if not folder.is_dir():
        return iter(())
    found = []
    for p in folder.glob("*" + SUFFIX):
        try:
            data = read_session_file(p)
            _, session_path = recovery_of(data)
            video = data.get("video")
            vp = None if video is None else string(obj(video, "video").get("path"), "video path")
            found.append(RecoveryFile(p, session_path, Path(vp) if vp else None, p.stat().st_mtime))
        except (SessionError, OSError, ValueError) as exc:
            log.warning("skipping unreadable recovery file %s: %s", p, exc)
    found.sort(key=lambda r: -r.written)
    return iter(found)
