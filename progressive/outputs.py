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
import tempfile
from pathlib import Path

import numpy as np

from metric_core.io import atomic_write, write_exr

from . import provenance
from .figures import convergence_figure

__all__ = [
    "check_output",
    "convergence_figure",
    "output_paths",
    "remove_temporaries",
    "strict_json",
    "write_exr",
    "write_json",
    "write_maps",
    "write_plot",
    "write_render",
]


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
    return [
        out,
        out.with_suffix(".json"),
        out.with_suffix(".ckpt.npz"),
        out.with_suffix(".png"),
        out.with_suffix(".error.png"),
        out.with_suffix(".spp.png"),
        *(out.with_suffix(f".{kind}.exr") for kind in AUX_KINDS),
    ]


def check_writable_folder(folder, *, what: str) -> Path:
    """The nearest existing folder at or above ``folder``, after proving a file can be made there.

    ``os.access`` answers yes to root for folders where no file can be created (``/proc``, a
    read-only mount), so a temporary file is created and removed instead: the one check that
    says what the later write will meet. ``what`` names the file in the message.
    """
    folder = Path(folder) if str(folder) else Path(".")
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise NotADirectoryError(f"{what}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".progressive-probe.", dir=folder)
    except OSError as exc:
        raise PermissionError(
            f"{what}: cannot create files in {folder} ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(probe)
    return folder


def check_output(out, *, create: bool = True) -> Path:
    """Check before any rendering that ``OUT.exr`` and its sidecars can be written there.

    The folder is created when ``create`` (else its nearest existing parent must take new
    files); an output that is a folder, or a folder that is a file or takes no files, is an
    error.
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
        except FileExistsError:
            raise NotADirectoryError(f"output folder {folder} is a file") from None
        except OSError as exc:
            raise PermissionError(
                f"cannot create output folder {folder}: {exc.strerror or exc}"
            ) from None
    check_writable_folder(folder, what=f"output {out} cannot be written")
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
    other channels under their names (``A``, an ``aov`` integrator's ``albedo.R``, ...), and
    in its header what the render was (:mod:`progressive.provenance`; ``sidecar["scene"]`` names
    the scene there).
    """
    out = Path(out)
    image, names = result.film_image()
    mitsuba = ""
    if result.variant:  # a Mitsuba render: the version that made it
        from .mitsuba import mitsuba_version

        mitsuba = mitsuba_version()
    header = provenance.attributes(result, scene=sidecar.get("scene") or "", mitsuba=mitsuba)
    write_exr(out, image, channel_names=names, attributes=header)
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
    """OUT.png: the convergence curve (:func:`convergence_figure`)."""
    fig = convergence_figure(result)
    return atomic_write(path, lambda tmp: fig.savefig(tmp))


def write_maps(out: Path, result) -> list[Path]:
    """OUT.error.png (each region's final estimate) and, for adaptive renders, OUT.spp.png."""
    import numpy as np

    from metric_core import write_map_png

    written = []
    t = result.settings.tile_px
    # A frame of pure noise has no finite region estimate: there is no map to draw.
    if result.tile_errors is not None and np.isfinite(result.tile_errors).any():
        written.append(
            write_map_png(out.with_suffix(".error.png"), result.tile_errors, vmin=0.0, scale_px=t)
        )
    if result.spp_map is not None:
        written.append(
            write_map_png(out.with_suffix(".spp.png"), np.log2(result.spp_map), colormap="viridis")
        )
    return written
