"""The files a render leaves behind, shared by ``progressive render`` and ``progressive batch``.

``OUT.exr`` (the image), ``OUT.json`` (the result without the image), and on request
``OUT.png`` (the convergence plot), ``OUT.error.png`` and ``OUT.spp.png`` (per-region maps). Every
file is written to a temporary name in the target folder and renamed over the target.
"""

from __future__ import annotations

import json
from pathlib import Path

from metric_core.io import atomic_write, write_exr

__all__ = ["write_exr", "write_json", "write_maps", "write_plot", "write_render"]


def write_json(path, data: dict) -> Path:
    """``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, default=float) + "\n"
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_render(out, result, sidecar: dict) -> tuple[Path, Path]:
    """``OUT.exr`` and ``OUT.json`` (the result's JSON with ``sidecar`` added); both paths."""
    out = Path(out)
    write_exr(out, result.image)
    json_path = write_json(out.with_suffix(".json"), {**result.to_json_dict(), **sidecar})
    return out, json_path


def write_plot(path: Path, result) -> Path:
    """The convergence curve: estimated error vs spp, log-log, with the threshold line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [(p.spp_total, p.estimated_error) for p in result.passes if p.estimated_error]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    if pts:
        ax.loglog(*zip(*pts), "o-", label="estimated error")
    ax.axhline(result.settings.threshold, color="k", ls="--",
               label=f"threshold {result.settings.threshold:g}")
    ax.set_xlabel("samples per pixel")
    ax.set_ylabel("relative perceptual RMS error")
    ax.set_title(f"{result.settings.model}: {result.spp} spp, {result.stop_reason}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp))
    finally:
        plt.close(fig)


def write_maps(out: Path, result) -> list[Path]:
    """OUT.error.png (each region's final estimate) and, for adaptive renders, OUT.spp.png."""
    import numpy as np

    from metric_core import write_map_png

    written = []
    t = result.settings.tile_px
    if result.tile_errors is not None:
        written.append(write_map_png(out.with_suffix(".error.png"), result.tile_errors,
                                     vmin=0.0, scale_px=t))
    if result.spp_map is not None:
        written.append(write_map_png(out.with_suffix(".spp.png"), np.log2(result.spp_map),
                                     colormap="viridis"))
    return written
