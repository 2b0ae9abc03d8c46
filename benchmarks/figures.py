"""What does region-adaptive sampling do to an image? The image beside its spp map and errors.

The picture of docs/region-adaptive.md: the built-in Cornell box at 256 x 256, the preview preset
with ``adaptive = true``.

    python -m benchmarks.figures      # writes docs/adaptive.png
"""

from __future__ import annotations

import numpy as np

import metric_core
import progressive
from benchmarks import toolkit as tk
from progressive import mitsuba as adapter

CLI = tk.Cli(__name__, __doc__, out=tk.ROOT / "docs")


def run(args) -> int:
    plt = tk.pyplot()
    adapter.select_variant("auto")
    # The figure's set-up (made before issue 11): the relative unit at 0.15, life-size viewing,
    # where the adaptive allocation is most visible.
    r = progressive.render(
        adapter.default_scene_dict(resolution=256),
        preset="preview",
        threshold=0.15,
        viewing="life-size",
        adaptive=True,
        progress=False,
        seed=1,
    )
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    axes[0].imshow(metric_core.tonemap_srgb(r.image))
    axes[0].set_title(f"adaptive render, mean {r.spp_map.mean():.0f} spp")
    im = axes[1].imshow(np.log2(r.spp_map), cmap="viridis")
    axes[1].set_title("samples per pixel (log2)")
    fig.colorbar(im, ax=axes[1], fraction=0.025)
    im = axes[2].imshow(np.kron(r.tile_errors, np.ones((16, 16))), cmap="inferno", vmin=0)
    axes[2].set_title(f"final estimated error per region (threshold {r.settings.threshold:g})")
    fig.colorbar(im, ax=axes[2], fraction=0.025)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    out = tk.save_figure(fig, args.out / "adaptive.png", dpi=80)
    print(f"{out}: {r.spp} spp mean, {r.stop_reason}, min {r.spp_map.min()} max {r.spp_map.max()}")
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
