"""The start frame's labelling as one body (tbha_core.anatomy), on hand-made candidates."""

from __future__ import annotations

import itertools

import numpy as np

from tbha_core import anatomy
from tbha_core.anatomy import label_body
from tbha_core.blocks import Block
from tbha_core.skeleton import INDEX, JOINTS
from tbha_core.suit import default_suit


def _block(x: float, y: float, side: float = 16.0) -> Block:
    h = side / 2
    return Block((x, y), (x - h, y - h, x + h, y + h), side * side, int(side * side), 1.0, 1.0)


def _by_colour(only: tuple[str, ...] | None = None) -> dict[str, tuple[str, ...]]:
    joints = default_suit().joints
    out: dict[str, tuple[str, ...]] = {}
    for j in JOINTS:
        c = joints.get(j)
        if c and c != "black" and (only is None or c in only):
            out[c] = out.get(c, ()) + (j,)
    return out


def test_a_hidden_hip_joint_block_does_not_let_an_arm_and_a_leg_trade_blocks() -> None:
    # A rendered march's start frame (camera rolled 4°): the left hip joint's block is hidden
    # behind the raised thigh, so the left knee had nothing to hang from, and the left elbow
    # and knee (both cyan) and the left hand and foot (both purple) could swap at no cost.
    # Checked against the hip instead, the knee must lie below it.
    at = {
        "red": [(649, 200), (637, 333)],
        "yellow": [(644, 251)],
        "green": [(615, 339), (604, 198)],
        "magenta": [(604, 452), (577, 266)],
        "orange": [(596, 551), (562, 289)],
        "blue": [(697, 218)],
        "cyan": [(652, 369), (708, 287)],
        "purple": [(652, 480), (710, 348)],
    }
    cands = {c: [(_block(x, y), 1.0) for x, y in v] for c, v in at.items()}
    on_suit = np.ones((720, 1280), np.uint8)
    got = label_body(_by_colour(), cands, on_suit, scale=133.0, block=16.0)
    where = {JOINTS[j]: b.centre for j, b in got.items()}
    assert "l_hip" not in where  # its only blue candidate is the shoulder's
    assert where["l_elbow"] == (708, 287) and where["l_hand"] == (710, 348)
    assert where["l_knee"] == (652, 369) and where["l_foot"] == (652, 480)


def _cost(model: anatomy._Model, choice: dict[int, int]) -> float:
    """The labelling's cost as the module text defines it, summed joint by joint."""
    total = 0.0
    for j in model.joints:
        total += float(model.unary[j][choice[j]])
        p = model.up.get(j)
        if p is None:
            continue
        p_missing = choice[p] == len(model.cands[p])
        if p_missing and j in model.skip:
            total += float(model.skip[j][choice[model.up[p]], choice[j]])
        else:
            total += float(model.pair[j][choice[p], choice[j]])
    return total


def test_the_labelling_is_the_cheapest_one_without_a_clash(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # Same-coloured joints (hip and neck, the shoulders and hip joints) offered the same few
    # candidates, strong and weak, round a torso: every labelling the search returns must be
    # the cheapest of all those in which no two joints share a block (brute force).
    rng = np.random.default_rng(5)
    colours = ("red", "yellow", "green", "blue")
    by_colour = _by_colour(colours)
    on_suit = np.ones((720, 1280), np.uint8)
    captured: list[anatomy._Model] = []
    original = anatomy._Model.solve

    def solve(self: anatomy._Model) -> dict[int, Block]:
        captured.append(self)
        return original(self)

    monkeypatch.setattr(anatomy._Model, "solve", solve)
    for _ in range(12):
        cands = {
            c: [
                (_block(*(rng.normal([640, 300], [60, 90]))), float(rng.uniform(0.05, 1.0)))
                for _ in range(4 if c != "yellow" else 2)
            ]
            for c in colours
        }
        captured.clear()
        got = label_body(by_colour, cands, on_suit, scale=130.0, block=16.0)
        model = captured[0]
        ids = {j: [id(b) for b in model.cands[j]] for j in model.joints}
        chosen = {j: ids[j].index(id(got[j])) if j in got else len(ids[j]) for j in model.joints}
        best = np.inf
        for states in itertools.product(*(range(len(ids[j]) + 1) for j in model.joints)):
            pick = dict(zip(model.joints, states, strict=True))
            used = [ids[j][s] for j, s in pick.items() if s < len(ids[j])]
            if len(used) == len(set(used)):
                best = min(best, _cost(model, pick))
        assert _cost(model, chosen) <= best + 1e-9
        assert {INDEX["hip"], INDEX["neck"]} <= set(model.joints)
