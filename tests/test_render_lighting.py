"""The curtain room's two lightings: day (sun and sky through the window) and evening (the window dark,
a lamp and the ceiling light on the room side), where the curtain shows its reflection fit.

Small raw renders (64 × 48, one-sample passes, fixed seeds) in ``llvm_ad_rgb``; the session's variant
is restored after the module.
"""

from __future__ import annotations

import numpy as np
import pytest

from render_models import VALUES, write_params

PASSES = 32


def _scene(mi, transmission, reflection, lighting="evening", integrator=None):
    from weave_sim.render.render_scene import plugin_spec
    from weave_sim.render.scenes import curtain_scene

    scene = curtain_scene(mi, plugin_spec(transmission, reflection), width=64, height=48, spp=1, lighting=lighting)
    if integrator is not None:
        scene["integrator"] = integrator
    return mi.load_dict(scene)


def curtain_region(mi, transmission, reflection) -> np.ndarray:
    """The pixels that see the curtain: those whose first hit, in each of 4 one-sample passes (the
    ``aov`` integrator's ``position``), lies in the curtain's bounds (|x| < 1 m, 0.5 < z < 2.5 m,
    0.02 < y < 0.12 m: its folds, in front of the window wall at y = 0). Edge pixels, whose samples
    fall on both sides of the curtain's outline, drop out."""
    scene = _scene(mi, transmission, reflection, integrator={"type": "aov", "aovs": "p:position"})
    p = np.stack([np.asarray(mi.render(scene, seed=j, spp=1)) for j in range(4)])
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    return np.all((np.abs(x) < 1.0) & (z > 0.5) & (z < 2.5) & (y > 0.02) & (y < 0.12), axis=0)


def region_mean(mi, transmission, reflection, region) -> tuple[float, float]:
    """(mean radiance over ``region`` and the three channels, its standard error over the passes)."""
    scene = _scene(mi, transmission, reflection)
    means = np.array([np.asarray(mi.render(scene, seed=j, spp=1))[region].mean() for j in range(PASSES)])
    return float(means.mean()), float(means.std(ddof=1) / np.sqrt(PASSES))


def test01_the_evening_curtain_follows_its_reflection_fit(rgb, tmp_path):
    """Reflection amplitudes × 0, × 1 and × 2 (the reflect-lobe is linear in A_l, A_r): lit from the room,
    the curtain's mean radiance is c + k·r, c what reaches it otherwise (the night sky through it, the
    room's light that the curtain lets through twice, off the wall behind it). So the × 2 fit adds twice
    what the × 1 fit adds, within 4 standard errors of the two differences (passes independent across
    renders: conservative). Measured: c = 0.0028, c + r = 0.0163 (standard errors about 1 %)."""
    t = write_params(tmp_path, "two-lobe")
    fits = {k: write_params(tmp_path, "reflect-lobe", {n: (v * k if n.startswith("A") else v)
                                                       for n, v in VALUES["reflect-lobe"].items()}, name=f"x{k}")
            for k in (0, 1, 2)}
    region = curtain_region(rgb, t, fits[1])
    assert region.sum() > 400  # of 3072 pixels: the curtain fills a fifth of the frame
    (m0, s0), (m1, s1), (m2, s2) = (region_mean(rgb, t, fits[k], region) for k in (0, 1, 2))
    assert m1 - m0 > 20 * np.hypot(s0, s1)  # the reflection fit lights the curtain, far beyond the noise
    residual = (m2 - m0) - 2.0 * (m1 - m0)
    assert abs(residual) < 4.0 * np.sqrt(s2 ** 2 + s0 ** 2 + 4.0 * (s1 ** 2 + s0 ** 2)), (m0, m1, m2)


def test02_evening_without_a_reflection_fit_is_one_line_and_exit_2(tmp_path, capsys):
    from weave_sim.cli.main import main

    t = write_params(tmp_path, "two-lobe")
    out = tmp_path / "evening.png"
    assert main(["render", t, "-o", str(out), "--lighting", "evening", "--resolution", "16x16", "--spp", "1",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs a reflection fit" in err and "--side both" in err and len(err.splitlines()) == 1
    assert not list(tmp_path.glob("evening*"))


def test03_the_day_scene_is_unchanged_and_the_evening_has_no_sun(rgb, tmp_path):
    from weave_sim.render.render_scene import plugin_spec
    from weave_sim.render.scenes import CEILING_LIGHT, LAMP, curtain_scene

    spec = plugin_spec(write_params(tmp_path, "two-lobe"), write_params(tmp_path, "reflect-lobe"))
    day = curtain_scene(rgb, spec, width=16, height=16)
    evening = curtain_scene(rgb, spec, width=16, height=16, lighting="evening")
    assert list(day)[:5] == ["type", "integrator", "sensor", "sun", "sky"]  # the day dictionary's order kept
    assert "sun" not in evening and {"lamp", "ceiling_light", "sky"} <= set(evening)
    shared = set(day) - {"sun", "sky", "curtain"}
    assert shared and all(str(day[k]) == str(evening[k]) for k in shared)  # one room, one camera
    assert LAMP["radiance"][0] > LAMP["radiance"][2] and CEILING_LIGHT["radiance"][0] >= CEILING_LIGHT["radiance"][2]
    with pytest.raises(ValueError, match="lighting must be one of day, evening"):
        curtain_scene(rgb, spec, lighting="night")
