"""The files a render leaves behind, shared by ``progressive render`` and ``progressive batch``.

``OUT.exr`` (the image), ``OUT.json`` (the result without the image), with denoising
``OUT.noisy.exr`` (the raw accumulation), and on request ``OUT.albedo.exr`` and ``OUT.normal.exr``
(the feature buffers), ``OUT.png`` (the convergence plot), ``OUT.error.png`` and ``OUT.spp.png``
(per-region maps). Every file is written to a temporary name in the target folder and renamed
over the target.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from metric_core.io import atomic_write, write_exr

__all__ = ["check_output", "output_paths", "remove_temporaries", "strict_json", "write_exr",
           "write_json", "write_maps", "write_plot", "write_render"]


def strict_json(value):
    """``value`` with every NaN or infinite number replaced by None (JSON ``null``).

    Strict JSON has no ``NaN`` or ``Infinity``: an estimate that is missing (fewer than two
    passes) or infinite (a frame of pure noise) is written as ``null``. NumPy scalars and arrays
    become plain numbers and lists.
    """
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_json(path, data: dict) -> Path:
    """``data`` as indented, strict JSON (see :func:`strict_json`), atomically."""
    text = json.dumps(strict_json(data), indent=2, allow_nan=False, default=float) + "\n"
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


#: The extra images of a denoised render: the raw accumulation and the feature buffers.
AUX_KINDS = ("noisy", "albedo", "normal")


def output_paths(out) -> list[Path]:
    """Every file a render to ``OUT.exr`` may write: the EXR, JSON, checkpoint, plot and maps."""
    out = Path(out)
    return [out, out.with_suffix(".json"), out.with_suffix(".ckpt.npz"), out.with_suffix(".png"),
            out.with_suffix(".error.png"), out.with_suffix(".spp.png"),
            *(out.with_suffix(f".{kind}.exr") for kind in AUX_KINDS)]


def check_output(out, *, create: bool = True) -> Path:
    """Check before any rendering that ``OUT.exr`` and its sidecars can be written there.

    The folder is created when ``create`` (else its nearest existing parent must be writable);
    an output that is a folder, or a folder that is a file or not writable, is an error.
    """
    out = Path(out)
    if out.suffix.lower() != ".exr":
        raise ValueError(f"output {out} must end in .exr")
    for path in output_paths(out):
        if path.is_dir():
            raise IsADirectoryError(f"output {path} is a folder: give a file name")
    folder = out.parent if str(out.parent) else Path(".")
    if create:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PermissionError(f"cannot create output folder {folder}: "
                                  f"{exc.strerror or exc}") from None
    else:
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"output folder {folder} is a file")
    if not os.access(folder, os.W_OK):
        raise PermissionError(f"output folder is not writable: {folder}")
    return out


def remove_temporaries(out) -> list[Path]:
    """Remove what a killed writer left of ``OUT``'s files; the paths removed.

    :func:`metric_core.io.atomic_write` writes ``.STEM.XXXXXXXX.tmp.SUFFIX`` beside the target
    (``mkstemp``'s eight random characters) and renames it; a SIGKILL mid-write leaves it behind.
    """
    removed = []
    for path in output_paths(out):
        for tmp in path.parent.glob(f".{path.stem}.{'?' * 8}.tmp{path.suffix}"):
            try:
                tmp.unlink()
                removed.append(tmp)
            except OSError:  # gone already, or not ours to remove: harmless either way
                pass
    return removed


def write_render(out, result, sidecar: dict, *, aux: bool = False) -> tuple[Path, ...]:
    """``OUT.exr``, ``OUT.noisy.exr`` (denoised renders), with ``aux`` ``OUT.albedo.exr`` and
    ``OUT.normal.exr``, then ``OUT.json`` (the result's JSON with ``sidecar`` and the extra
    files' paths added); the paths written.

    ``OUT.exr`` holds what the film would: RGB (or Y for a luminance film), then the film's
    other channels under their names (``A``, an ``aov`` integrator's ``albedo.R``, ...).
    """
    out = Path(out)
    image, names = result.film_image()
    write_exr(out, image, channel_names=names)
    written = [out]
    extras = {"noisy": result.noisy_image}
    if aux:
        extras.update(albedo=result.albedo, normal=result.normal)
    files = {}
    for kind, image in extras.items():
        if image is not None:
            path = out.with_suffix(f".{kind}.exr")
            write_exr(path, image)
            written.append(path)
            files[kind] = str(path)
    data = {**result.to_json_dict(), **sidecar, **({"files": files} if files else {})}
    return (*written, write_json(out.with_suffix(".json"), data))


def write_plot(path: Path, result) -> Path:
    """The convergence curve: estimated error vs spp, log-log, with the threshold line.

    The unit (:mod:`progressive.units`) gives the y axis's label and scale and the title's
    metric."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .units import get_unit

    s = result.settings
    unit = get_unit(s.unit)
    pts = [(p.spp_total, p.estimated_error) for p in result.passes if p.estimated_error]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    if pts:
        ax.loglog(*zip(*pts), "o-", label="estimated error (the stop's)")
    judged = (result.denoise or {}).get("passes", [])
    if judged:
        ax.loglog([r["spp_total"] for r in judged], [r["estimated_error"] for r in judged], "s",
                  mfc="none", label=f"denoised frame ({result.denoise['denoiser']}, SURE)")
        raw = [(r["spp_total"], r["raw_error"]) for r in judged if r["raw_error"]]
        if raw:
            ax.loglog(*zip(*raw), "x", color="gray", label="raw frame")
    if not unit.log_axis:
        ax.set_yscale("linear")
    goal = f" ({s.quality:g} JOD)" if s.quality > 0 else ""
    ax.axhline(s.threshold, color="k", ls="--", label=f"threshold {s.threshold:.4g}{goal}")
    den_t = (result.denoise or {}).get("threshold", s.threshold)
    if judged and unit.better(den_t, s.threshold):
        # The denoised frame is held to the calibration's denoised table (its own threshold).
        ax.axhline(den_t, color="k", ls=":", label=f"denoised frame's threshold {den_t:.4g}")
    ax.set_xlabel("samples per pixel")
    ax.set_ylabel(unit.label)
    ax.set_title(f"{unit.title(s)}: {result.spp} spp, {result.stop_reason}")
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
