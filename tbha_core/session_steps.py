"""The steps of the session file's schema (:data:`tbha_core.session_file.MIGRATIONS`).

Each step takes the parsed JSON of one version (a private copy) and returns the next
version's. A released step is never edited: it must read the files that version wrote the
same way for ever, so it depends on nothing that may change (the rules it applies are
copied in, not imported). What each version holds: :mod:`tbha_core.session_file`.
"""

from __future__ import annotations

from typing import Any

N_JOINTS = 16  # the joints of every version so far (tbha_core.skeleton.JOINTS)


def v1_to_v2(d: dict[str, Any]) -> dict[str, Any]:
    """Version 1 -> 2: the 3D points get each joint's confidence, as version 1's
    reconstruction computed it and then dropped on saving (``tbha_core.points`` of TBHA 0.1.0,
    copied here so that later changes to that rule do not change old files): the tracks'
    confidence of the joint in that frame (1 where the file's tracks are not the ones the
    points were built from, ``points_stale``, or lack the frame), 0.3 where the joint was
    filled in (flag 4), halved for each doubt (flags 1 and 2), 0 where its position is null.

    Points this step cannot read are left as they are, for the decoder to say what is wrong
    with them (it checks frames, xyz and flags before the confidence).
    """
    points = d.get("points")
    if not isinstance(points, dict):
        return d  # no 3D (null), or damage the decoder reports
    frames, xyz, flags = (points.get(k) for k in ("frames", "xyz", "flags"))
    if not (isinstance(frames, list) and isinstance(xyz, list) and isinstance(flags, list)):
        return d
    if not len(frames) == len(xyz) == len(flags):
        return d
    by_frame: dict[float, Any] = {}
    tracks = d.get("tracks")
    if isinstance(tracks, dict) and not d.get("points_stale"):
        t_frames, t_conf = tracks.get("frames"), tracks.get("confidence")
        if isinstance(t_frames, list) and isinstance(t_conf, list):
            if len(t_frames) == len(t_conf):
                pairs = zip(t_frames, t_conf, strict=True)
                by_frame = {f: c for f, c in pairs if _number(f)}
    rows = []
    for frame, xyz_row, flag_row in zip(frames, xyz, flags, strict=True):
        if not (isinstance(xyz_row, list) and len(xyz_row) == 3 * N_JOINTS):
            return d
        if not (isinstance(flag_row, list) and len(flag_row) == N_JOINTS):
            return d
        base = by_frame.get(frame) if _number(frame) else None
        if not (isinstance(base, list) and len(base) == N_JOINTS):
            base = [1.0] * N_JOINTS
        row = []
        for j, (flag, c) in enumerate(zip(flag_row, base, strict=True)):
            if isinstance(flag, float) and flag.is_integer():
                flag = int(flag)  # as the decoder reads it
            if isinstance(flag, bool) or not isinstance(flag, int):
                return d
            value = 0.3 if flag & 4 else (float(c) if _number(c) and 0 <= c <= 1 else 1.0)
            value *= (0.5 if flag & 1 else 1.0) * (0.5 if flag & 2 else 1.0)
            known = all(v is not None for v in xyz_row[3 * j : 3 * j + 3])
            row.append(value if known else 0.0)
        rows.append(row)
    points["confidence"] = rows
    return d


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)
