"""The denoiser's failure cases (issue 12, part 5): the thin-geometry scene and the report.

The run needs ColorVideoVDP and minutes of rendering; these tests need neither: they render the
thin-wires scene small, and check the table on hand-made data and the refusal of a bad option.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import denoise_cases as dc
from benchmarks.scenes import CASES, SCENES, scene_dict
from progressive import mitsuba as adapter


@pytest.fixture(scope="module", autouse=True)
def _variant():
    adapter.select_variant("auto")


def test_cases_are_not_in_the_suite_but_build():
    assert "thin_wires" in CASES and not set(CASES) & set(SCENES)
    assert set(dc.CASE_SCENES) <= set(CASES) | set(SCENES)
    with pytest.raises(KeyError, match="thin_wires"):
        scene_dict("thin_wire")  # the message lists the cases too


def test_thin_wires_are_thin_dark_lines_before_a_light_wall():
    # One pass at the suite size. Along a row through the fence's left half (seen directly,
    # not through the window), each wire is a dip of at most two pixels, far below the wall
    # between its neighbours (the wall's own light falls off to the right, hence the local
    # comparison).
    from scipy.ndimage import maximum_filter1d

    scene = adapter.load_scene(scene_dict("thin_wires"))
    img = adapter.MitsubaRenderer(scene).render_pass(64, 3).develop()
    row = img[30, :64].mean(-1).astype(np.float64)
    dips = row < 0.7 * maximum_filter1d(row, size=5)
    assert dips.sum() >= 5
    edges = np.flatnonzero(np.diff(np.concatenate(([0], dips.astype(int), [0]))))
    assert (edges[1::2] - edges[::2]).max() <= 2


def test_table_marks_where_the_denoiser_is_worse():
    ladder = [
        dict(
            scene="thin_wires",
            spp=n,
            jod_raw=9.0,
            jod_denoised=9.0 + (0.2 if n > 16 else -0.3),
            denoiser_worse=n <= 16,
        )
        for n in dc.LADDER
    ]
    stops = [
        dict(
            scene="thin_wires",
            preset=p,
            mode=m,
            target_jod=t,
            spp=s,
            jod=j,
            output="denoised" if m == "oidn" else "raw",
        )
        for p, t in (("preview", 9.0), ("final", 9.5))
        for m, s, j in (("none", 64, 9.4), ("oidn", 32, 9.1))
    ]
    text = dc.markdown(
        {
            "ladder": ladder,
            "stops": stops,
            "references": {"thin_wires": {"spp": 16384, "half_vs_half_jod": 9.8}},
        }
    )
    assert "9.00 → **8.70**" in text  # 4 and 16 spp: worse, marked
    assert "9.00 → 9.20 |" in text
    assert "| thin_wires | final (≥ 9.5) | 64, 9.40 | 32, 9.10, denoised |" in text


def test_unknown_scene_is_refused_in_one_line(capsys):
    assert dc.main(["--scenes", "thin_wires,nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]
