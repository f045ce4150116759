"""Bone lengths read from the clip: an actor whose arms are shorter than the prior's, and
shins whose length their bounds cannot show.

Projected truth (tbha_core.groundtruth) of a procedural march whose arms are 0.8 of the
anthropometric prior (the CMU actors' forearms are 0.76 of it), seen by the renderer's
default frontal camera, calibrated with the default focal prior. MPJPE after one similarity.
"""

from __future__ import annotations

import numpy as np
from scenes import frontal_camera_on

from tbha_core.calibration import calibrate, focal_prior
from tbha_core.groundtruth import TrackSimulation, simulate_tracks
from tbha_core.metrics import mpjpe_mm
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.refine import RefineSettings
from tbha_core.render import procedural_motion, scale_proportions
from tbha_core.render.body import estimate_height
from tbha_core.skeleton import INDEX, PARENT


def _march(
    limb_scale: dict[str, float] | None,
    names: tuple[str, ...],
    options: ReconstructOptions | None = None,
) -> tuple[dict[str, float], float]:
    """A procedural march (limbs scaled by ``limb_scale``) reconstructed from its projected
    truth seen from the front: the bones of ``names`` over the truth's, and MPJPE."""
    m = procedural_motion("march", seed=1)
    if limb_scale:
        m = scale_proportions(m, limb_scale=limb_scale)
    height = estimate_height(m.positions)
    tracks = simulate_tracks(m, frontal_camera_on(m), TrackSimulation(seed=0))
    cal = calibrate(tracks, height=height, prior=focal_prior(1280, 720), method="prior")
    pts = reconstruct(tracks, cal.camera, height=height, options=options or ReconstructOptions())
    p = m.positions
    ratio = {}
    for name in names:
        j = INDEX[name]
        true = float(np.median(np.linalg.norm(p[:, j] - p[:, PARENT[j]], axis=-1)))
        ratio[name] = float(pts.bone_lengths[j]) / true
    return ratio, mpjpe_mm(pts.xyz, p)


def test_short_arms_are_read_from_the_clip_not_the_prior() -> None:
    ratio, err = _march({"arm": 0.8}, ("r_elbow", "r_hand", "l_elbow", "l_hand"))
    for name, r in ratio.items():
        # measured 1.02 (upper arm) and 1.00 (forearm); with the legs' floor of 0.95 of the
        # prior they were held at 1.19
        assert abs(r - 1.0) <= 0.08, name
    # measured 43 mm (80 mm with the arms held near the prior)
    assert err <= 55.0


def test_an_arm_seen_in_a_few_frames_only_keeps_the_legs_floor() -> None:
    from tbha_core.bones import BONE_GROUP_NAMES
    from tbha_core.robust import RobustSettings, _floors

    s = RobustSettings()
    arms = [g for g, n in enumerate(BONE_GROUP_NAMES) if n in ("upper arm", "forearm")]
    others = [g for g in range(len(BONE_GROUP_NAMES)) if g not in arms]
    observed = np.ones((150, 16), dtype=bool)
    floors = _floors(s, observed)
    assert np.allclose(floors[arms], s.arm_prior_floor)
    assert np.allclose(floors[others], s.prior_floor)
    # both elbows seen in 10 frames of 150 (a boxer's guard hides them): the upper arm and
    # the forearm are seen whole 20 times, fewer than arm_min_samples
    observed[10:, [INDEX["r_elbow"], INDEX["l_elbow"]]] = False
    assert np.allclose(_floors(s, observed)[arms], s.prior_floor)


def test_the_shin_follows_the_thigh_as_its_bounds_cannot_show_it(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import functools

    import tbha_core.reconstruction as rec
    from tbha_core.robust import RobustSettings

    # the rule alone: the refinement's preference for straighter knees shortens the shin a
    # little more (thigh 0.975, shin 0.952 with it)
    straight = ReconstructOptions(refine_settings=RefineSettings(sigma_knee_bend=0.0))
    ratio, err = _march(None, ("r_knee", "r_foot"), straight)
    # measured: thigh 0.974, shin 0.974 of the truth, 30.3 mm, with OpenCV 4.14; thigh
    # 0.982, shin 0.968, 30.5 mm with OpenCV 5.1 (whose pose solvers differ a little)
    assert abs(ratio["r_knee"] - 1.0) <= 0.03
    assert abs(ratio["r_foot"] / ratio["r_knee"] - 1.0) <= 0.02  # the shin follows the thigh
    assert abs(ratio["r_foot"] - 1.0) <= 0.04
    # without the rule the shin keeps the legs' floor: measured 0.947 of the truth, 39.1 mm
    # (0.952 and 36.0 mm with OpenCV 5.1, the thigh 0.984: the shin 3.3 % short of it)
    monkeypatch.setattr(
        rec, "RobustSettings", functools.partial(RobustSettings, shin_from_thigh=None)
    )
    ratio_off, err_off = _march(None, ("r_foot",), straight)
    assert ratio_off["r_foot"] <= 0.96
    assert err < err_off - 4.0
