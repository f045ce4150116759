"""Fuzzing the BVH reader (``bvh.read_bvh``) and the 16-joint loader (``motion_io.load_motion``),
and the round trips through the writer (``bvh_write``).

Inputs: every BVH file of the repository (tests/data/bvh, resources/motions) and two of our
own exports, each cut to its hierarchy and three frames, mutated (see test_fuzz_common);
token soups of the format's keywords and numbers; arbitrary text. Every input is read from a
file, as a user's would be. The reader must return a valid :class:`BvhMotion` or raise
:class:`BvhError` with one line; ``load_motion`` must return a finite :class:`Motion` or raise
an :class:`InputError` with one line. Anything else fails.

Round trips (stated tolerances):

* any file the reader accepts, written by ``format_bvh`` and read again, has the same names,
  tree, channels and frame count, every value within 0.5e-6 (the 6 decimals written) and
  the frame time within 1e-9 relative;
* a generated skeleton (random tree, names with spaces and non-ASCII letters, per-joint
  channel orders, position channels anywhere, End Sites) and motion: the same, and forward
  kinematics within 1e-4 file units;
* a generated 16-joint motion (random bone lengths and directions, root path, 1-12 frames,
  any rotation order, cm/m/in) written by ``write_bvh``: the file's forward kinematics puts
  our 16 joints within 1e-5 m of the input, and ``load_motion`` gives the input back up to
  the floor's height (within 1e-5 m).
"""

from __future__ import annotations

import math
import random
import tempfile
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from bvh_helpers import our_points, random_poses
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from test_fuzz_common import (
    MUTATION_SEED,
    ODD_NUMBERS,
    Tally,
    fuzz,
    mutated_bytes,
    one_line,
    tally_report,
)

from tbha_core.bvh import BvhMotion, parse_bvh, read_bvh, world_pose
from tbha_core.bvh_write import WRITE_UNITS, format_bvh, write_bvh
from tbha_core.errors import BvhError, InputError
from tbha_core.motion_io import load_motion
from tbha_core.skeleton import BONES, prior_bone_lengths

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "tests" / "data" / "bvh").glob("*.bvh")) + [
    ROOT / "resources" / "motions" / "demo.bvh"
]
KEYWORDS = (
    "HIERARCHY", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "Frames:",
    "Frame", "Time:", "Frame Time:", "{", "}", "Xposition", "Yposition", "Zposition",
    "Xrotation", "Yrotation", "Zrotation", "xROTATION", "Wrotation", "0", "1", "3", "6", "7",
    "-1", "0.0333", "Hips", "LeftUpLeg", "Head",
)  # fmt: skip
# examples per test in the CI profile (TBHA_FUZZ=long: LONG_FACTOR times more)
N_MUTATED, N_FIELDS, N_SEMANTIC, N_SOUP, N_BYTES = 1800, 800, 1000, 600, 300
N_SKELETONS, N_WRITTEN = 300, 100
TALLY = Tally("BVH")
_report = tally_report(
    TALLY, N_MUTATED + N_FIELDS + 2 * N_SEMANTIC + N_SOUP + N_BYTES + N_SKELETONS + 2 * N_WRITTEN
)


def _cut(text: str, frames: int = 3) -> str:
    """The hierarchy and the first ``frames`` frames of a BVH file's text."""
    lines = text.splitlines()
    m = next(i for i, ln in enumerate(lines) if ln.strip().upper() == "MOTION")
    rest = [ln for ln in lines[m + 1 :] if ln.strip()]  # Frames:, Frame Time:, the frames
    data = rest[2 : 2 + frames]
    return "\n".join([*lines[: m + 1], f"Frames: {len(data)}", rest[1], *data]) + "\n"


def _our_exports(folder: Path) -> list[str]:
    rng = np.random.default_rng(3)
    points, lengths = random_poses(rng, 3)
    out = []
    for preset in ("generic", "max-biped"):
        path = folder / f"{preset}.bvh"
        write_bvh(path, points, lengths, 30.0, preset=preset)
        out.append(path.read_text(encoding="utf-8"))
    return out


@pytest.fixture(scope="module")
def workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="tbha-fuzz-bvh-") as d:
        yield Path(d)


_SEEDS: list[bytes] = []


def seeds() -> list[bytes]:
    if not _SEEDS:
        with tempfile.TemporaryDirectory() as d:
            texts = [p.read_text(encoding="latin-1") for p in SOURCES] + _our_exports(Path(d))
        _SEEDS.extend(_cut(t).encode("latin-1", errors="replace") for t in texts)
    return _SEEDS


def human_seeds() -> list[bytes]:
    """The seeds of a human skeleton (all but fairmotion's sinusoid)."""
    return [
        b for k, b in enumerate(seeds()) if k >= len(SOURCES) or SOURCES[k].stem != "sinusoidal"
    ]


def _check_read(path: Path) -> BvhMotion | None:
    bvh: BvhMotion | None = TALLY.run("read_bvh", lambda: read_bvh(path), BvhError)
    if bvh is None:
        return None
    assert bvh.n_channels == sum(len(c) for c in bvh.channels)
    again = parse_bvh(format_bvh(bvh))  # what we accept, we can write and read back
    _same_file(bvh, again)
    return bvh


def _same_file(a: BvhMotion, b: BvhMotion) -> None:
    """``b`` (read back) is ``a``: same tree and channels, values to the 6 decimals written.
    Motion is compared joint by joint: a file may list a joint's CHANNELS after its child's
    (the reader keeps each joint's own columns), which format_bvh writes in tree order."""
    assert b.names == a.names and b.parents == a.parents and b.channels == a.channels
    assert b.n_frames == a.n_frames and b.end_site_parents == a.end_site_parents
    assert math.isclose(b.frame_time, a.frame_time, rel_tol=1e-9)
    pairs = [(a.offsets, b.offsets), (a.end_site_offsets, b.end_site_offsets)]
    for j, chans in enumerate(a.channels):
        cols_a = slice(a.channel_start[j], a.channel_start[j] + len(chans))
        cols_b = slice(b.channel_start[j], b.channel_start[j] + len(chans))
        pairs.append((a.motion[:, cols_a], b.motion[:, cols_b]))
    for x, y in pairs:
        assert np.all(np.abs(x - y) <= 0.5e-6 + 1e-15 * np.abs(x))


WINDOWS = st.sampled_from([
    {}, {"start_s": 0.0}, {"duration_s": 0.0}, {"fps": 24.0}, {"units": "cm"}, {"units": "in"},
    {"start_s": -1.0}, {"start_s": math.nan}, {"duration_s": -2.0}, {"fps": 0.0},
    {"fps": math.inf}, {"units": "furlong"}, {"units": -1.0}, {"units": math.nan},
    {"start_s": 1e9}, {"duration_s": math.inf},
])  # fmt: skip


def _check_load(path: Path, options: dict[str, object]) -> None:
    motion = TALLY.run("load_motion", lambda: load_motion(path, **options), InputError)  # type: ignore[arg-type]
    if motion is not None:
        assert motion.positions.ndim == 3 and motion.positions.shape[1:] == (16, 3)
        assert motion.n_frames >= 1 and np.all(np.isfinite(motion.positions))
        assert math.isfinite(motion.fps) and motion.fps > 0


@fuzz(N_MUTATED)
@given(mutated_bytes(seeds(), KEYWORDS), WINDOWS)
def test_mutated_files(workdir: Path, data: bytes, options: dict[str, object]) -> None:
    path = workdir / "mutated.bvh"
    path.write_bytes(data)
    if _check_read(path) is not None:
        _check_load(path, options)


def _numeric_fields(text: str) -> dict[str, list[tuple[int, int]]]:
    """Where each kind of number is in a BVH text: (line, word) of every OFFSET value,
    channel count, the frame count, the frame time and the motion values."""
    fields: dict[str, list[tuple[int, int]]] = {k: [] for k in FIELD_KINDS}
    lines = text.splitlines()
    in_motion = False
    for i, line in enumerate(lines):
        words = line.split()
        if not words:
            continue
        head = words[0].upper()
        if head == "MOTION":
            in_motion = True
        elif not in_motion and head == "OFFSET":
            fields["offset"] += [(i, k) for k in range(1, len(words))]
        elif not in_motion and head == "CHANNELS":
            fields["channel count"].append((i, 1))
        elif in_motion and head == "FRAMES:":
            fields["frame count"].append((i, len(words) - 1))
        elif in_motion and head == "FRAME":
            fields["frame time"].append((i, len(words) - 1))
        elif in_motion:
            fields["motion value"] += [(i, k) for k in range(len(words))]
    return fields


FIELD_KINDS = ("offset", "channel count", "frame count", "frame time", "motion value")


def field_mutated(seeds: list[bytes]) -> st.SearchStrategy[bytes]:
    """A seed with one to three numbers of chosen kinds (every kind as often, however rare
    in the file) replaced by odd numbers: NaN, inf, huge, tiny, negative, junk."""
    texts = [b.decode("latin-1") for b in seeds]
    where = [_numeric_fields(t) for t in texts]
    one = st.tuples(st.sampled_from(FIELD_KINDS), st.integers(0, 10**6),
                    st.sampled_from(ODD_NUMBERS))  # fmt: skip

    def apply(drawn: tuple[int, list[tuple[str, int, str]]]) -> bytes:
        k = drawn[0] % len(texts)
        lines = texts[k].splitlines()
        for kind, index, value in drawn[1]:
            spots = where[k][kind]
            if spots:
                i, w = spots[index % len(spots)]
                words = lines[i].split()
                if w < len(words):
                    words[w] = value
                    lines[i] = " ".join(words)
        return ("\n".join(lines) + "\n").encode("latin-1", errors="replace")

    return st.tuples(st.integers(0, len(texts) - 1), st.lists(one, min_size=1, max_size=3)).map(
        apply
    )


@fuzz(N_FIELDS)
@given(field_mutated(seeds()), WINDOWS)
def test_odd_numbers_in_each_field(workdir: Path, data: bytes, options: dict[str, object]) -> None:
    path = workdir / "fields.bvh"
    path.write_bytes(data)
    if _check_read(path) is not None:
        _check_load(path, options)


NAME_POOL = (
    "Hips", "hip", "pelvis", "Chest", "Chest2", "Spine1", "abdomen", "chest", "Neck", "Neck1",
    "lowerneck", "Head", "head", "LeftArm", "LeftShoulder", "lShldr", "LeftUpArm", "LeftForeArm",
    "LeftHand", "lHand", "RightArm", "RightHand", "LeftUpLeg", "lThigh", "LeftLeg", "LeftFoot",
    "RightUpLeg", "RightFoot", "mixamorig:LeftHand", "Left Up Leg", "X", "End", "Site",
)  # fmt: skip
SEMANTIC = ("rename", "swap names", "zero offset", "scale offset", "scale all", "turn all",
            "constant column", "still", "far root", "no end sites")  # fmt: skip


def semantic_mutated(files: list[bytes]) -> st.SearchStrategy[bytes]:
    """A human file (read, changed as a skeleton, written again) that still parses but is
    odd as a body: joints renamed or swapped, bones of zero or absurd length, the whole
    skeleton scaled or turned, a channel stuck, a root far away, End Sites gone. What
    load_motion's joint mapping, units guess and floor must survive."""
    bvhs = [parse_bvh(b.decode("latin-1")) for b in files]

    def apply(seed: int) -> bytes:
        rng = random.Random(seed)
        b = rng.choice(bvhs)
        names, offsets, motion = list(b.names), np.array(b.offsets), np.array(b.motion)
        ends, end_offsets = b.end_site_parents, b.end_site_offsets
        for _ in range(rng.randint(1, 3)):
            kind, j = rng.choice(SEMANTIC), rng.randrange(b.n_joints)
            if kind == "rename":
                names[j] = rng.choice(NAME_POOL)
            elif kind == "swap names":
                k = rng.randrange(b.n_joints)
                names[j], names[k] = names[k], names[j]
            elif kind == "zero offset":
                offsets[j] = 0.0
            elif kind == "scale offset":
                offsets[j] *= rng.choice((-1.0, 1e-9, 1e3, 1e9))
            elif kind == "scale all":
                offsets *= rng.choice((1e-6, 0.01, 100.0, 1e6))
            elif kind == "turn all":
                offsets = offsets[:, rng.choice(((0, 2, 1), (1, 0, 2), (2, 1, 0)))]
                offsets[:, rng.randrange(3)] *= -1
            elif kind == "constant column" and motion.shape[1]:
                motion[:, rng.randrange(motion.shape[1])] = rng.choice((0.0, 90.0, 1e5, -1e5))
            elif kind == "still":
                motion[:] = 0.0
            elif kind == "far root" and motion.shape[1] >= 3:
                motion[:, :3] = rng.choice((1e6, -1e9, 1e12))
            elif kind == "no end sites":
                ends, end_offsets = (), np.zeros((0, 3))
        changed = replace(b, names=tuple(names), offsets=offsets, motion=motion,
                          end_site_parents=ends, end_site_offsets=end_offsets)  # fmt: skip
        return format_bvh(changed).encode("utf-8")

    return MUTATION_SEED.map(apply)


@fuzz(N_SEMANTIC)
@given(semantic_mutated(human_seeds()), WINDOWS)
def test_odd_skeletons(workdir: Path, data: bytes, options: dict[str, object]) -> None:
    path = workdir / "odd.bvh"
    path.write_bytes(data)
    if _check_read(path) is not None:
        _check_load(path, options)


TOKENS = st.sampled_from([*KEYWORDS, *ODD_NUMBERS[:20], "0.5", "-2.25", "12"])
SPACE = st.sampled_from([" ", "  ", "\t", "\n", "\r\n", "\r", "\n\n"])


@fuzz(N_SOUP)
@given(st.booleans(), st.lists(st.tuples(TOKENS, SPACE), max_size=80))
def test_token_soup(workdir: Path, header: bool, tokens: list[tuple[str, str]]) -> None:
    text = ("HIERARCHY\n" if header else "") + "".join(t + s for t, s in tokens)
    path = workdir / "soup.bvh"
    path.write_text(text, encoding="utf-8")
    if _check_read(path) is not None:
        _check_load(path, {})


@fuzz(N_BYTES)
@given(st.binary(max_size=200) | st.text(max_size=200).map(lambda t: t.encode("utf-8", "replace")))
def test_arbitrary_bytes(workdir: Path, data: bytes) -> None:
    path = workdir / "bytes.bvh"
    path.write_bytes(data)
    _check_read(path)
    try:  # the text form of read_bvh: a str with a line break is the file's text
        parse_bvh(data.decode("latin-1"))
    except BvhError as exc:
        one_line(exc)


# -- round trips ----------------------------------------------------------------------------------
NAME = st.text(
    alphabet=st.characters(categories=("L", "N"), include_characters="_:-.|é中"), min_size=1,
    max_size=8,
)  # fmt: skip
ORDERS = ["".join(p) for p in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")]


EDGE_VALUES = np.array([0.0, -0.0, 100.0, -100.0, 5e-7, -5e-7, 1e-12, 0.4999995, 99.9999995])


def _values(rng: np.random.Generator, shape: tuple[int, ...], scale: float) -> np.ndarray:
    """Uniform values in +-scale, some replaced by edge cases (0, -0, bounds, rounding
    halfway points of the 6 decimals written)."""
    v = rng.uniform(-scale, scale, size=shape)
    edge = rng.random(shape) < 0.1
    v[edge] = rng.choice(EDGE_VALUES * (scale / 100.0), size=int(edge.sum()))
    return v


_NAME_CHARS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_:-.|é中"


@st.composite
def skeletons(draw: st.DrawFn) -> BvhMotion:
    """A random BVH skeleton in the reader's (depth-first) order, with a random motion.

    Hypothesis draws the sizes and a seed; the tree (several roots possible), the names
    (spaces and non-ASCII letters included), each joint's channels (any rotation order, any
    subset, position channels before or after), the End Sites and the values come from a
    generator it seeds: drawing each of hundreds of choices with hypothesis would cost most
    of the test's time."""
    n, frames = draw(st.integers(1, 12)), draw(st.integers(1, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    parents, stack = [-1], [0]
    for j in range(1, n):
        depth = int(rng.integers(0, len(stack) + 1))  # 0: a new root; else under stack[d-1]
        del stack[depth:]
        parents.append(stack[-1] if stack else -1)
        stack.append(j)
    names = [
        " ".join("".join(rng.choice(list(_NAME_CHARS), int(rng.integers(1, 8))))
                 for _ in range(int(rng.integers(1, 3))))
        for _ in range(n)
    ]  # fmt: skip
    channels, starts, column = [], [], 0
    for _ in range(n):
        rot = [f"{a}rotation" for a in ORDERS[int(rng.integers(0, 6))]][: int(rng.integers(0, 4))]
        pos = [f"{a}position" for a in "XYZ" if rng.random() < 0.3]
        chans = tuple(pos + rot) if rng.random() < 0.5 else tuple(rot + pos)
        channels.append(chans)
        starts.append(column)
        column += len(chans)
    children = {p for p in parents if p >= 0}
    ends = [j for j in range(n) if j not in children or rng.random() < 0.2]
    written: list[int] = []  # End Sites in the order format_bvh writes them: after children

    def walk(j: int) -> None:
        for c in (k for k, p in enumerate(parents) if p == j):
            walk(c)
        written.extend([j] if j in ends else [])

    for root in (k for k, p in enumerate(parents) if p < 0):
        walk(root)
    frame_time = [1 / 30, 1 / 120, 0.0083333, 1.0, float(rng.uniform(1e-3, 1.0))]
    return BvhMotion(
        names=tuple(names),
        parents=tuple(parents),
        offsets=_values(rng, (n, 3), 100.0),
        channels=tuple(channels),
        channel_start=tuple(starts),
        end_site_parents=tuple(written),
        end_site_offsets=_values(rng, (len(written), 3), 100.0),
        motion=_values(rng, (frames, column), 720.0),
        frame_time=frame_time[int(rng.integers(0, len(frame_time)))],
    )


@fuzz(N_SKELETONS)
@given(skeletons())
def test_generated_skeleton_round_trip(workdir: Path, bvh: BvhMotion) -> None:
    path = workdir / "skeleton.bvh"
    path.write_text(format_bvh(bvh), encoding="utf-8")
    back = TALLY.run("round trip: generated skeleton", lambda: read_bvh(path), BvhError)
    assert back is not None, "a file written by format_bvh must read back"
    _same_file(bvh, back)
    a, b = world_pose(bvh), world_pose(back)
    assert np.abs(a.positions - b.positions).max(initial=0) < 1e-4
    assert np.abs(a.end_sites - b.end_sites).max(initial=0) < 1e-4


@st.composite
def motions(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float]:
    """A 16-joint motion (F, 16, 3) metres with rigid bones, its bone lengths, and its fps
    (bone directions uniform on the sphere, from a generator hypothesis seeds)."""
    n = draw(st.integers(1, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lengths = prior_bone_lengths(draw(st.floats(1.5, 2.0))) * rng.uniform(0.8, 1.2, 16)
    lengths[0] = 0.0
    p = np.zeros((n, 16, 3))
    p[:, 0] = rng.uniform(-3, 3, (n, 3))
    still = draw(st.booleans())  # half the clips hold one pose in every frame
    for parent, child in BONES:
        d = rng.normal(size=(1 if still else n, 3))
        p[:, child] = p[:, parent] + d / np.linalg.norm(d, axis=1, keepdims=True) * lengths[child]
    fps = draw(st.sampled_from([24.0, 25.0, 30.0, 50.0, 60.0, 120.0]) | st.floats(5.0, 240.0))
    return p, lengths, fps


@fuzz(N_WRITTEN)
@given(motions(), st.sampled_from(ORDERS), st.sampled_from(sorted(WRITE_UNITS)))
def test_written_motion_reads_back(
    workdir: Path, motion: tuple[np.ndarray, np.ndarray, float], order: str, units: str
) -> None:
    points, lengths, fps = motion
    path = workdir / "ours.bvh"
    write_bvh(path, points, lengths, fps, units=units, rotation_order=order)
    bvh = TALLY.run("round trip: write_bvh -> read_bvh", lambda: read_bvh(path), BvhError)
    assert bvh is not None
    assert bvh.frame_time == pytest.approx(1 / fps, rel=1e-9)
    assert np.abs(our_points(bvh, units) - points).max() < 1e-5
    loaded = TALLY.run("round trip: write_bvh -> load_motion", lambda: load_motion(path),
                       InputError)  # fmt: skip
    assert loaded is not None and loaded.n_frames == len(points)
    shift = loaded.positions - points  # the same, but standing on the floor (Y = 0)
    assert np.abs(shift[..., [0, 2]]).max() < 1e-5
    assert np.ptp(shift[..., 1]) < 1e-5


def test_rotation_orders_are_all_permutations() -> None:
    # the generator's orders are scipy's six intrinsic sequences
    for order in ORDERS:
        Rotation.from_euler(order, [0.0, 0.0, 0.0])
    assert len(set(ORDERS)) == 6


def test_seeds_are_valid_files() -> None:
    # mutation starts from good files: every seed reads, and every human one (all but
    # fairmotion's sinusoid) maps onto our 16 joints
    assert len(seeds()) == len(SOURCES) + 2
    with tempfile.TemporaryDirectory() as d:
        for k, data in enumerate(seeds()):
            path = Path(d) / f"seed{k}.bvh"
            path.write_bytes(data)
            assert read_bvh(path).n_frames >= 2  # example.bvh has two
            if k >= len(SOURCES) or SOURCES[k].name != "sinusoidal.bvh":
                assert load_motion(path).n_frames >= 2
