"""A real render pair: Mitsuba's Cornell box at 4, 64 and 256 spp scored by Models 1 and 3.

Monte Carlo noise variance falls like 1/spp, so a 64 spp frame must be much closer to a 256 spp
reference than a 4 spp frame is. Magnitude distances of noise scale roughly like its variance:
(1/4 + 1/256) / (1/64 + 1/256) = 12.8; about 15 is measured at 64 x 64.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import metric_core as mc

pytestmark = pytest.mark.slow

#: The Cornell box's own field of view (mitsuba.cornell_box(): fov 39.3077 deg, square film, so
#: the horizontal field of view is the same).
CORNELL_FOV_DEG = 39.3077

#: cd/m^2 per render unit: puts the box (mean ~0.15, light ~17) at ~15 cd/m^2 mean for Model 3.
LUMINANCE_SCALE = 100.0


def _mitsuba():
    """Mitsuba with a CPU variant, through the project's adapter when it works."""
    try:
        from progressive.mitsuba import select_variant

        select_variant("auto")
        import mitsuba as mi

        if mi.variant() is not None:
            return mi
    except Exception:  # noqa: BLE001 - the adapter is being written; fall back to plain Mitsuba
        pass
    if "mitsuba" not in sys.modules:
        lib = Path(sys.prefix) / "lib" / "libLLVM.so.23.1"
        if lib.exists():
            os.environ["DRJIT_LIBLLVM_PATH"] = str(lib)
    mi = pytest.importorskip("mitsuba")
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        try:
            mi.set_variant(variant)
            return mi
        except Exception:  # noqa: BLE001
            continue
    pytest.skip("no usable Mitsuba CPU variant")


@pytest.fixture(scope="module")
def renders():
    mi = _mitsuba()
    scene_dict = mi.cornell_box()
    assert scene_dict["sensor"]["fov"] == pytest.approx(CORNELL_FOV_DEG)
    scene_dict["sensor"]["film"]["width"] = 64
    scene_dict["sensor"]["film"]["height"] = 64
    scene = mi.load_dict(scene_dict)
    images = {
        spp: np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float32)
        for spp, seed in ((4, 1), (64, 2), (256, 3))
    }
    for image in images.values():
        assert image.shape == (64, 64, 3)
        assert np.isfinite(image).all() and image.min() >= 0
    return images


@pytest.mark.parametrize("model", ["model1", "model3"])
def test_more_samples_score_closer_to_the_reference(model, renders):
    kwargs = dict(model=model, fov_deg=CORNELL_FOV_DEG, luminance_scale=LUMINANCE_SCALE)
    ref = mc.prepare(renders[256], **kwargs)
    d4 = mc.compare(ref, mc.prepare(renders[4], **kwargs))
    d64 = mc.compare(ref, mc.prepare(renders[64], **kwargs))
    assert 0 < d64 < d4
    assert d4 > 4 * d64  # expected ~13, measured ~15
    # The metric is symmetric and the prepared path is the plain one.
    assert mc.distance(renders[4], renders[256], **kwargs) == pytest.approx(d4, rel=1e-9)
