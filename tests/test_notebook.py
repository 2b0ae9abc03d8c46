"""A render in a notebook, through IPython's own display machinery (no notebook server).

The result shows itself through IPython's ``DisplayFormatter`` (what a notebook stores for a
cell's value): small, with the image, spp, the estimate against the target and the curve. The
progress bar is tqdm's notebook bar inside a kernel (an IPython shell configured as one).
"""

from __future__ import annotations

import base64
import contextlib
import io
import re

import numpy as np
import pytest

pytest.importorskip("IPython")

from fake_renderer import FakeRenderer  # noqa: E402
from IPython.core.formatters import DisplayFormatter  # noqa: E402
from IPython.core.interactiveshell import InteractiveShell  # noqa: E402
from traitlets.config import Config  # noqa: E402

import progressive  # noqa: E402
from metric_core import pool_tiles, tonemap_srgb  # noqa: E402
from progressive.notebook import THUMBNAIL_PX, thumbnail  # noqa: E402
from progressive.progress import ProgressBar, in_notebook  # noqa: E402


def render(clean, progress=False, **overrides):
    return progressive.render_renderer(
        FakeRenderer(clean, sigma=0.4),
        seed=1,
        progress=progress,
        overrides={"max_spp": 32, **overrides},
    )


def pngs(html: str) -> list[np.ndarray]:
    from matplotlib.image import imread

    return [
        imread(io.BytesIO(base64.b64decode(b)), format="png")
        for b in re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    ]


@pytest.fixture
def kernel():
    """An IPython shell that looks like a Jupyter kernel (its kernel app configured)."""
    shell = InteractiveShell.instance()
    shell.config["IPKernelApp"] = Config()
    try:
        yield shell
    finally:
        InteractiveShell.clear_instance()


def test_a_result_shows_itself_small_with_what_it_was():
    noise = np.random.default_rng(0).random((768, 1024, 3))  # PNG's worst case
    result = render(noise)
    data, _ = DisplayFormatter().format(result)
    assert set(data) == {"text/plain", "text/html"}  # one picture format, not two copies
    html = data["text/html"]
    # A notebook keeps what it shows: a downscaled frame, never megabytes.
    assert len(html) < 300_000
    picture, curve = pngs(html)
    assert picture.shape[:2] == (192, 256)  # 1024 x 768 over 4, the aspect kept
    s = result.settings
    assert f"{result.spp} spp, {result.stop_reason}, {len(result.passes)} passes" in html
    assert (
        f"estimate {result.estimated_error:.2f} JOD against target {s.threshold:.2f} JOD: "
        "estimated quality (JOD, ColorVideoVDP)"
    ) in html
    assert "viewed on a display at 60 ppd" in html
    assert curve.shape[0] > 100 and curve.shape[1] > 200


def test_the_picture_is_the_image_averaged_and_tonemapped():
    clean = np.linspace(0.0, 1.5, 600 * 300 * 3).reshape(300, 600, 3)
    result = render(clean)
    picture = pngs(result._repr_html_())[0][..., :3]
    factor = 3  # 600 / 256, rounded up
    expected = tonemap_srgb(
        np.stack(
            [pool_tiles(result.image[..., c].astype(np.float64), tile_px=factor) for c in range(3)],
            axis=-1,
        )
    )
    assert picture.shape == expected.shape == (100, 200, 3)
    np.testing.assert_allclose(picture, expected, atol=1 / 255 + 1e-6)


def test_a_small_image_is_shown_at_its_own_size():
    assert thumbnail(np.full((20, 30, 3), 0.5)).shape == (20, 30, 3)
    assert thumbnail(np.full((20, 30), 0.5)).shape == (20, 30, 3)  # grey
    assert max(thumbnail(np.zeros((1000, 257, 3))).shape[:2]) <= THUMBNAIL_PX
    # Not-a-numbers (a broken pixel) show black, they do not break the picture.
    assert np.isfinite(thumbnail(np.full((4, 4, 3), np.nan))).all()


def test_showing_a_result_leaves_the_notebooks_plotting_alone():
    import matplotlib

    backend = matplotlib.get_backend()
    render(np.full((16, 16, 3), 0.5))._repr_html_()
    assert matplotlib.get_backend() == backend


def test_a_render_with_no_pass_shows_without_a_curve():
    result = render(np.full((16, 16, 3), 0.5), time_limit_s=1e-9)
    assert result.spp == 0
    html = result._repr_html_()
    assert len(pngs(html)) == 1 and "0 spp" in html


def test_a_terminal_ipython_is_no_notebook():
    assert not in_notebook()
    InteractiveShell.instance()
    try:
        assert not in_notebook()
    finally:
        InteractiveShell.clear_instance()


def test_in_a_kernel_the_progress_is_a_notebook_bar(kernel):
    from tqdm.notebook import tqdm_notebook

    assert in_notebook()
    bar = ProgressBar()
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        result = render(np.full((32, 32, 3), 0.5), max_spp=64, progress=bar)
    assert isinstance(bar._bar, tqdm_notebook)
    progress = bar._bar.container.children[1]  # the widget: it ends full, at the final spp
    assert progress.value == progress.max == result.spp
    assert err.getvalue() == ""  # no plain lines beside the bar


def test_without_ipywidgets_a_kernel_gets_plain_lines(kernel, monkeypatch):
    import tqdm.notebook

    monkeypatch.setattr(tqdm.notebook, "IProgress", None)  # tqdm's own test for ipywidgets
    err = io.StringIO()
    bar = ProgressBar(stream=None)
    bar.stream = err
    result = render(np.full((32, 32, 3), 0.5), max_spp=64, progress=bar)
    assert bar._bar is None
    assert f"render: {result.spp}/{result.spp} spp" in err.getvalue()
