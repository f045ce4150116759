"""Held-out cases for issue 5's suite: the same kinds of variation, other combinations.

The suite's 18 cases (``benchmarks/suite.py``) are the ones the robust method was developed
on; these 20 were made afterwards and are used only to check that a change helps beyond them
(other procedural seeds, other stretches of the real captures, camera yaw and pitch combined
with other motions, squats and kicks from the front and at an angle). ``suite3d.py --set
holdout`` measures their 3D, ``--set all`` both sets.
"""

from __future__ import annotations

from _clips import Clip, bvh_data
from suite import BASE, cam, facing_camera, proc, walk

from tbha_core.motion_io import load_motion
from tbha_core.render import LightSettings
from tbha_core.suit import Suit


def _capture(name: str, start_s: float):  # type: ignore[no-untyped-def]
    def make():  # type: ignore[no-untyped-def]
        m = load_motion(bvh_data(name), start_s=start_s, duration_s=5.0, fps=30.0)
        return facing_camera(m)

    return make


def _case(name: str, motion, settings, source: str) -> tuple[Clip, Suit | None]:  # type: ignore[no-untyped-def]
    return Clip(name, motion, settings, source), None


HOLDOUT: dict[str, tuple[Clip, Suit | None]] = {
    "h-walk-p20": _case(
        "h-walk-p20", walk, BASE.replace(camera=cam(pitch_deg=20, height=2.3)), "walk p20"
    ),
    "h-march-p15": _case(
        "h-march-p15",
        proc("march", seed=11),
        BASE.replace(camera=cam(pitch_deg=15, height=2.0)),
        "march p15",
    ),
    "h-jacks-y45": _case(
        "h-jacks-y45", proc("jacks", seed=12), BASE.replace(camera=cam(yaw_deg=45)), "jacks y45"
    ),
    "h-punch-y20": _case(
        "h-punch-y20", proc("punch", seed=13), BASE.replace(camera=cam(yaw_deg=-20)), "punch y-20"
    ),
    "h-kick": _case("h-kick", proc("kick", seed=14), BASE, "kick"),
    "h-squat": _case("h-squat", proc("squat", seed=15), BASE, "squat p5"),
    "h-wave-y30p10": _case(
        "h-wave-y30p10",
        proc("wave", seed=16),
        BASE.replace(camera=cam(yaw_deg=30, pitch_deg=10, height=1.8)),
        "wave y30 p10",
    ),
    "h-boxing-y30": _case(
        "h-boxing-y30",
        _capture("Boxing_Toes.bvh", 7.0),
        BASE.replace(camera=cam(yaw_deg=30)),
        "boxing y30 later",
    ),
    "h-turn-dim": _case(
        "h-turn-dim",
        proc("turn", seed=17),
        BASE.replace(light=LightSettings(exposure=0.6, flicker_amp=0.08, flicker_hz=1.5)),
        "turn dim",
    ),
    "h-hops-far": _case(
        "h-hops-far",
        _capture("01_01.bvh", 6.0),
        BASE.replace(camera=cam(distance=5.0)),
        "hops later far",
    ),
    "g-squat-y20": _case(
        "g-squat-y20", proc("squat", seed=21), BASE.replace(camera=cam(yaw_deg=20)), "squat y20"
    ),
    "g-march-frontal": _case("g-march-frontal", proc("march", seed=22), BASE, "march"),
    "g-wave-p15": _case(
        "g-wave-p15",
        proc("wave", seed=23),
        BASE.replace(camera=cam(pitch_deg=15, height=2.0)),
        "wave p15",
    ),
    "g-jacks-tall": _case(
        "g-jacks-tall",
        proc("jacks", height=1.9, seed=24, limb_scale={"arm": 1.05, "leg": 0.97}),
        BASE.replace(camera=cam(distance=4.5)),
        "jacks tall",
    ),
    "g-punch-frontal": _case("g-punch-frontal", proc("punch", seed=25), BASE, "punch"),
    "g-kick-y30": _case(
        "g-kick-y30", proc("kick", seed=26), BASE.replace(camera=cam(yaw_deg=30)), "kick y30"
    ),
    "g-walk-y30": _case("g-walk-y30", walk, BASE.replace(camera=cam(yaw_deg=30)), "walk y30"),
    "g-turn-p10": _case(
        "g-turn-p10",
        proc("turn", seed=27),
        BASE.replace(camera=cam(pitch_deg=10, height=1.7)),
        "turn p10",
    ),
    "g-squat-short": _case(
        "g-squat-short",
        proc("squat", height=1.6, seed=28, limb_scale={"arm": 0.95, "leg": 1.04}),
        BASE,
        "squat short",
    ),
    "g-wave-y45": _case(
        "g-wave-y45", proc("wave", seed=29), BASE.replace(camera=cam(yaw_deg=-45)), "wave y-45"
    ),
}
