"""The benchmarks' figures: matplotlib off-screen, one way to save, and the comparison picture.

Figures are PNGs beside the results (``benchmarks/results/``) or in ``docs/``; matplotlib is
the ``[bench]`` extra's and is imported only when a figure is drawn.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Dots per inch of a saved figure unless the script asks for another (large grids use fewer).
DPI = 90


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, *, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` atomically (the folder made if missing) and close it."""
    from metric_core.io import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi))
    finally:
        pyplot().close(fig)
    return path


def comparison_figure(
    rows, out, suptitle: str, *, ppd: float = 60.0, luminance_scale: float = 100.0
) -> Path:
    """One row per scene: the reference, two frames and the visible-error map of each.

    ``rows`` holds ``(reference, reference_title, (frame, title, map_title), (frame, title,
    map_title))``; the maps are ``metric_core.error_map`` (Model 3 at a display of ``ppd``
    pixels per degree and ``luminance_scale`` cd/m^2 per unit), on one colour scale per row,
    the frames tone-mapped at the reference's exposure.
    """
    import metric_core
    from progressive.settings import Settings

    plt = pyplot()
    kw = Settings(
        viewing="display", ppd=ppd, model="model3", luminance_scale=luminance_scale
    ).metric_kwargs()
    fig, axes = plt.subplots(len(rows), 5, figsize=(15, 2.6 * len(rows)), squeeze=False)
    for i, (ref, ref_title, *frames) in enumerate(rows):
        exposure = 0.5 / max(float(np.percentile(ref.mean(-1), 95)), 1e-6)
        maps = [metric_core.error_map(ref, img, **kw) for img, _, _ in frames]
        vmax = max(float(np.percentile(v, 99.5)) for v in maps)
        panels = [
            (metric_core.tonemap_srgb(ref, exposure=exposure), ref_title),
            *(
                (metric_core.tonemap_srgb(img, exposure=exposure), title)
                for img, title, _ in frames
            ),
            *((m, map_title) for m, (_, _, map_title) in zip(maps, frames)),
        ]
        for j, (img, title) in enumerate(panels):
            ax = axes[i, j]
            ax.imshow(img, **({} if j < 3 else {"cmap": "inferno", "vmin": 0, "vmax": vmax}))
            ax.set_title(title, fontsize=8)
            ax.axis("off")
    fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out, dpi=110)
