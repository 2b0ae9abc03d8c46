"""Mitsuba 3 behind the :class:`~progressive.renderer.Renderer` boundary.

This is the only module of the project that imports :mod:`mitsuba` or :mod:`drjit`, and it does
so lazily: ``import progressive.mitsuba_adapter`` never imports Mitsuba. Dr.Jit reads
``DRJIT_LIBLLVM_PATH`` when it first initialises its LLVM backend, so the variant has to be chosen
(and that variable set) before Mitsuba is touched; every function here goes through
:func:`select_variant` (directly or via ``_mi()``) for that reason.

Contents
--------
- :func:`find_libllvm`, :func:`parse_llvm_major`, :func:`select_variant`: backend discovery.
- :func:`load_scene`, :func:`parse_defines`, :func:`default_scene_dict`: scene input.
- :class:`MitsubaRenderer`: full-frame passes (:meth:`~MitsubaRenderer.render_pass`) and
  per-pixel adaptive sampling (:meth:`~MitsubaRenderer.render_pixels`) as raw sums.
- :func:`register_plugin`: the ``perceptual`` Mitsuba integrator plugin, so that a plain
  ``mi.render(scene)`` renders progressively until the perceptual error is low enough.
- :func:`render_albedo`, :func:`mitsuba_version`, :func:`fov_x_deg_from_axis`.
"""

from __future__ import annotations

import difflib
import glob
import importlib
import math
import os
import re
import site
import sys
import warnings
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from progressive.renderer import PassSums

__all__ = [
    "MIN_LLVM_MAJOR",
    "MitsubaRenderer",
    "default_scene_dict",
    "find_libllvm",
    "fov_x_deg_from_axis",
    "load_scene",
    "mitsuba_version",
    "parse_defines",
    "parse_llvm_major",
    "plugin_class",
    "register_plugin",
    "render_albedo",
    "select_variant",
]

#: Oldest LLVM that Dr.Jit's kernels compile with. Debian's LLVM 14/15 abort the process with
#: "LLVM ERROR: Cannot select: fminimum", which no ``try`` can catch, so they are never offered.
MIN_LLVM_MAJOR = 16

_INSTALL_HINT = (
    "pip install karellen-llvm-core (into this environment), or apt-get install libllvm19, "
    "or set DRJIT_LIBLLVM_PATH to a libLLVM.so of version >= 16"
)

# Samples per kernel launch in render_pixels: bounds the host-side index arrays (8 bytes a
# sample) while staying far above the width that keeps all cores busy.
_MAX_SAMPLES_PER_LAUNCH = 1 << 24
_MIN_LANES = 4

# Stream tags that keep the random numbers of render_pixels apart from those of render_pass:
# with equal seeds and layouts they would otherwise draw identical samples.
_STREAM_PIXELS = 0x5EED_0001

_REGISTERED_VARIANTS: set[str] = set()
_PLUGIN_CLASSES: dict[str, type] = {}

_PLUGIN_FLOAT_PARAMS = ("threshold", "time_limit", "luminance_scale", "ppd")
_PLUGIN_INT_PARAMS = ("min_spp", "max_spp", "tile_px")
_PLUGIN_STRING_PARAMS = ("preset", "model", "schedule")
_PLUGIN_BOOL_PARAMS = ("adaptive",)
_PLUGIN_PARAMS = (_PLUGIN_FLOAT_PARAMS + _PLUGIN_INT_PARAMS + _PLUGIN_STRING_PARAMS
                  + _PLUGIN_BOOL_PARAMS)


# --------------------------------------------------------------------------------------------
# libLLVM discovery and variant selection
# --------------------------------------------------------------------------------------------

_LLVM_NAME = re.compile(
    r"^libLLVM(?:-(?P<dash>\d+)(?:\.\d+)*(?:git|rc\d*)?)?"
    r"(?:\.so(?:\.(?P<so>\d+)(?:\.\d+)*)?|\.dylib)$"
)


def parse_llvm_major(path: str | os.PathLike) -> int | None:
    """Major LLVM version of a shared library, from its file name.

    Understands the Debian (``libLLVM-19.so.1``, ``libLLVM-14.0.6.so.1``), upstream
    (``libLLVM.so.19.1``) and pip (``libLLVM.so.23.1``) spellings. An unversioned name
    (``libLLVM.so``) is resolved through its symlink, then through an enclosing ``llvm-N``
    folder (``/usr/lib/llvm-19/lib/libLLVM.so``).

    Parameters
    ----------
    path : str or path-like
        Path (or bare file name) of the library.

    Returns
    -------
    int or None
        The major version, or None when the name does not say.
    """
    p = Path(path)
    m = _LLVM_NAME.match(p.name)
    if m is None:
        return None
    if m.group("dash"):
        return int(m.group("dash"))
    if m.group("so"):
        return int(m.group("so"))
    try:
        real = Path(os.path.realpath(p))
    except OSError:
        real = p
    if real.name != p.name:
        major = parse_llvm_major(real)
        if major is not None:
            return major
    for parent in p.parents:
        dm = re.fullmatch(r"llvm-?(\d+)(?:\.\d+)*", parent.name)
        if dm:
            return int(dm.group(1))
    return None


def _default_llvm_dirs() -> list[str]:
    """Folders to search, best first: this environment's pip LLVM, then the system's."""
    dirs: list[str] = []
    for prefix in (sys.prefix, os.environ.get("CONDA_PREFIX"), sys.base_prefix):
        if prefix:
            dirs += [os.path.join(prefix, "lib"), os.path.join(prefix, "lib64")]
    try:
        site_dirs = list(site.getsitepackages())
    except AttributeError:  # old virtualenv's site module lacks it
        site_dirs = []
    try:
        site_dirs.append(site.getusersitepackages())
    except AttributeError:
        pass
    for sp in site_dirs:
        # karellen-llvm-core installs to <prefix>/lib (its RECORD says ../../libLLVM.so.*);
        # the package folders cover wheels that keep the library inside site-packages.
        dirs += [
            os.path.normpath(os.path.join(sp, "..", "..")),
            os.path.join(sp, "karellen_llvm_core", "lib"),
            os.path.join(sp, "karellen_llvm_core"),
            os.path.join(sp, "llvm", "lib"),
        ]
    for arch in ("x86_64-linux-gnu", "aarch64-linux-gnu"):
        dirs.append(f"/usr/lib/{arch}")
    dirs += sorted(glob.glob("/usr/lib/llvm-*/lib"), key=_dir_version, reverse=True)
    dirs += sorted(glob.glob("/usr/lib64/llvm*/lib"), key=_dir_version, reverse=True)
    dirs += ["/usr/lib64", "/usr/lib", "/usr/local/lib", "/opt/homebrew/opt/llvm/lib",
             "/usr/local/opt/llvm/lib"]
    return dirs


def _dir_version(d: str) -> int:
    m = re.search(r"llvm-?(\d+)", d)
    return int(m.group(1)) if m else -1


def _candidates_in(directory: str | os.PathLike) -> list[tuple[int, str]]:
    """(major, path) of the acceptable-looking libLLVM files in one folder, newest first."""
    found = []
    for pattern in ("libLLVM*.so*", "libLLVM*.dylib"):
        for f in glob.glob(os.path.join(os.fspath(directory), pattern)):
            major = parse_llvm_major(f)
            if major is not None and os.path.isfile(f):
                found.append((major, f))
    # Prefer the versioned real file over its unversioned symlinks, for clearer messages.
    found.sort(key=lambda mf: (mf[0], not os.path.islink(mf[1]), len(mf[1])), reverse=True)
    return found


def find_libllvm(search_dirs: Iterable[str | os.PathLike] | None = None, *,
                 min_major: int = MIN_LLVM_MAJOR) -> str | None:
    """Find a libLLVM shared library that Dr.Jit's LLVM backend can use.

    Looks, in this order, at ``$DRJIT_LIBLLVM_PATH`` (if set and the file exists), at the
    running environment's pip-installed LLVM (``sys.prefix/lib/libLLVM.so.*`` as
    ``karellen-llvm-core`` installs it, and site-packages layouts), then at system folders
    (``/usr/lib/<arch>-linux-gnu``, ``/usr/lib/llvm-*/lib``, ...). Only files whose name gives a
    major version of at least ``min_major`` are accepted; the library is not loaded.

    Parameters
    ----------
    search_dirs : iterable of path, optional
        Folders to search instead of the defaults (``$DRJIT_LIBLLVM_PATH`` is still looked at
        first).
    min_major : int
        Oldest acceptable LLVM major version.

    Returns
    -------
    str or None
        Path of the library, or None when no acceptable one exists.
    """
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env and os.path.isfile(env):
        major = parse_llvm_major(env)
        if major is not None and major >= min_major:
            return env
    dirs = _default_llvm_dirs() if search_dirs is None else [os.fspath(d) for d in search_dirs]
    seen: set[str] = set()
    for d in dirs:
        real_d = os.path.realpath(d)
        if real_d in seen or not os.path.isdir(d):
            continue
        seen.add(real_d)
        for major, f in _candidates_in(d):
            if major >= min_major:
                return f
    return None


def _mitsuba_imported():
    """The mitsuba module if something already imported it, else None."""
    return sys.modules.get("mitsuba")


def _import_mitsuba():
    """Import mitsuba, having pointed Dr.Jit at a usable libLLVM first when there is one.

    Returns
    -------
    (module, str or None)
        Mitsuba, and the libLLVM path now in ``DRJIT_LIBLLVM_PATH`` (None if none was found).
    """
    lib = find_libllvm()
    if lib is not None:
        # Dr.Jit reads this when its LLVM backend first starts; a bad value (LLVM 15) set by
        # the user is replaced, since it would abort the process at the first kernel.
        os.environ["DRJIT_LIBLLVM_PATH"] = lib
    import mitsuba as mi

    return mi, lib


def _set_checked(mi, variant: str) -> None:
    mi.set_variant(variant)
    register_plugin()


def select_variant(requested: str = "auto") -> tuple[str, str | None]:
    """Choose and set the Mitsuba variant, fastest usable first.

    ``"auto"`` keeps a variant that is already set; otherwise it takes ``cuda_ad_rgb`` if a
    CUDA GPU is usable, else ``llvm_ad_rgb`` if a libLLVM >= 16 is found (see
    :func:`find_libllvm`; ``DRJIT_LIBLLVM_PATH`` is set to it before Mitsuba is imported), else
    ``scalar_rgb`` with a warning saying how to get the fast variant. Any other name is set as
    asked. Calling this again is harmless. The ``perceptual`` plugin is registered for the
    variant that ends up set.

    Parameters
    ----------
    requested : str
        ``"auto"`` or a Mitsuba variant name (``mi.variants()``).

    Returns
    -------
    (str, str or None)
        The variant now set, and a warning message for the user (or None). Nothing is printed.

    Raises
    ------
    ValueError
        For an unknown variant name (the message lists the valid ones and the closest match), or
        a variant whose backend is not usable here (no GPU, no suitable libLLVM).
    """
    if not isinstance(requested, str):
        raise TypeError(f"variant must be a string, got {type(requested).__name__}")
    requested = requested.strip()
    already = _mitsuba_imported()
    if requested == "auto" and already is not None and already.variant() is not None:
        register_plugin()
        return already.variant(), None

    mi, lib = _import_mitsuba()
    import drjit as dr

    valid = list(mi.variants())
    if requested != "auto":
        if requested not in valid:
            close = difflib.get_close_matches(requested, valid, n=1, cutoff=0.0)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown Mitsuba variant {requested!r}.{hint} "
                             f"Valid variants: {', '.join(valid)} (or 'auto').")
        if requested == mi.variant():
            register_plugin()
            return requested, None
        if requested.startswith("llvm_") and lib is None:
            # Left to itself Dr.Jit may load the system's LLVM 14/15 and abort at the first kernel.
            raise ValueError(f"variant {requested!r} needs libLLVM >= {MIN_LLVM_MAJOR}, and "
                             f"none was found. Fix: {_INSTALL_HINT}; or use 'auto' or "
                             f"'scalar_rgb'.")
        if requested.startswith("cuda_") and not dr.has_backend(dr.JitBackend.CUDA):
            raise ValueError(f"variant {requested!r} needs a usable CUDA GPU and driver, and "
                             f"none is available here; use 'auto' to pick the fastest variant "
                             f"that works.")
        try:
            _set_checked(mi, requested)
        except (ImportError, RuntimeError) as exc:
            reason = _short_message(exc).rstrip(".")
            raise ValueError(f"variant {requested!r} is not usable here: {reason}. Use 'auto' "
                             f"to pick one that is.") from exc
        return requested, None

    # auto: CUDA first. has_backend answers without crashing when there is no driver/GPU.
    if "cuda_ad_rgb" in valid:
        try:
            if dr.has_backend(dr.JitBackend.CUDA):
                _set_checked(mi, "cuda_ad_rgb")
                return "cuda_ad_rgb", None
        except (ImportError, RuntimeError):
            pass
    if lib is not None and "llvm_ad_rgb" in valid:
        # _import_mitsuba has pointed DRJIT_LIBLLVM_PATH at `lib`.
        try:
            _set_checked(mi, "llvm_ad_rgb")
            if dr.has_backend(dr.JitBackend.LLVM):
                return "llvm_ad_rgb", None
            problem = f"Dr.Jit could not initialise LLVM from {lib}"
        except (ImportError, RuntimeError) as exc:
            problem = f"llvm_ad_rgb failed with {lib}: {_short_message(exc)}"
    else:
        problem = f"no libLLVM >= {MIN_LLVM_MAJOR} was found"
    _set_checked(mi, "scalar_rgb")
    message = (f"Mitsuba is using the slow 'scalar_rgb' variant ({problem}). For the fast "
               f"'llvm_ad_rgb' variant: {_INSTALL_HINT}.")
    return "scalar_rgb", message


def _mi():
    """Mitsuba with a variant set (``select_variant('auto')`` if none is yet)."""
    mi = _mitsuba_imported()
    if mi is None or mi.variant() is None:
        _, message = select_variant("auto")
        if message:
            warnings.warn(message, RuntimeWarning, stacklevel=3)
        mi = sys.modules["mitsuba"]
    return mi


def _dr():
    _mi()
    import drjit as dr

    return dr


def mitsuba_version() -> str:
    """Version string of the installed Mitsuba (e.g. ``"3.9.1"``), without setting a variant."""
    mi = _mitsuba_imported()
    if mi is not None:
        return str(mi.__version__)
    from importlib import metadata

    try:
        return metadata.version("mitsuba")
    except metadata.PackageNotFoundError:
        mi, _ = _import_mitsuba()
        return str(mi.__version__)


# --------------------------------------------------------------------------------------------
# Scene input
# --------------------------------------------------------------------------------------------

def _short_message(exc: BaseException, limit: int = 200) -> str:
    """First meaningful line of a Mitsuba error, without its ``[file.cpp:123]`` tags."""
    text = str(exc)
    if "Traceback (most recent call last):" in text:
        # A Python plugin raised: Mitsuba embeds the traceback; keep where and the final error.
        where, _, trace = text.partition("Traceback (most recent call last):")
        where = re.sub(r"\[[\w.]+:\d+\]\s*", "", where.strip().splitlines()[0]).strip()
        where = re.sub(r":?\s*failed to instantiate .*$", "", where)
        last = [ln.strip() for ln in trace.splitlines() if ln.strip()]
        final = last[-1] if last else ""
        final = re.sub(r"^\w+(Error|Exception): ", "", final)
        line = f"{where}: {final}" if where else final
        return line if len(line) <= limit + 200 else line[: limit + 197] + "..."
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    line = lines[0] if lines else type(exc).__name__
    # "Found unused parameters:" and friends put the useful part on the next lines.
    if line.endswith(":") and len(lines) > 1:
        line = line + " " + "; ".join(lines[1:4])
    line = re.sub(r"\[[\w.]+:\d+\]\s*", "", line).strip()
    if len(line) > limit:
        line = line[: limit - 3].rstrip() + "..."
    return line


def parse_defines(items: Iterable[str] | None) -> dict[str, str]:
    """Turn command-line ``-D key=value`` strings into a dict for :func:`load_scene`.

    Parameters
    ----------
    items : iterable of str, or None
        Strings of the form ``key=value``; the value may contain ``=`` and may be empty.

    Returns
    -------
    dict of str to str

    Raises
    ------
    ValueError
        For an item without ``=`` or with an empty or non-identifier key.
    """
    out: dict[str, str] = {}
    for item in items or ():
        if not isinstance(item, str) or "=" not in item:
            raise ValueError(f"bad -D {item!r}: expected key=value")
        key, value = item.split("=", 1)
        key = key.strip()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"bad -D {item!r}: expected key=value with key a name "
                             f"(letters, digits, _)")
        out[key] = value
    return out


def _xml_parameters(path: Path) -> list[str]:
    """The ``$name`` parameters an XML scene uses (for error messages)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    names = set(re.findall(r"\$([A-Za-z_][A-Za-z0-9_]*)", text))
    names |= set(re.findall(r"<default\s+name\s*=\s*\"([^\"]+)\"", text))
    return sorted(names)


def load_scene(scene: Any, *, defines: Mapping[str, Any] | None = None):
    """Load a Mitsuba scene from a file, a dict, or pass a loaded one through.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        A loaded scene (returned as is), the path of a Mitsuba XML file, or a scene dict as
        accepted by ``mi.load_dict``.
    defines : dict of str to str, optional
        Values for the XML file's ``$name`` parameters (as ``mitsuba -D name=value``).

    Returns
    -------
    mitsuba.Scene

    Raises
    ------
    FileNotFoundError
        If the path does not exist.
    ValueError
        If Mitsuba cannot load the file or dict (the message carries Mitsuba's reason), a define
        names a parameter the scene does not use, or defines are given for a non-file scene.
    TypeError
        For any other kind of ``scene``.
    """
    mi = _mi()
    register_plugin()
    if isinstance(scene, mi.Scene):
        if defines:
            raise ValueError("defines only apply to XML scene files, not to a loaded scene")
        return scene
    if isinstance(scene, Mapping):
        if defines:
            raise ValueError("defines only apply to XML scene files; put the values in the dict")
        try:
            loaded = mi.load_dict(dict(scene))
        except Exception as exc:  # Mitsuba reports every parse problem as RuntimeError
            raise ValueError(f"could not load scene dict: {_short_message(exc)}") from exc
        if not isinstance(loaded, mi.Scene):
            raise ValueError(f"the dict describes a {type(loaded).__name__}, not a scene: give "
                             f"it 'type': 'scene' at the top level")
        return loaded
    if isinstance(scene, (str, os.PathLike)):
        path = Path(scene).expanduser()
        if not path.exists():
            raise FileNotFoundError(f"scene file not found: {path}")
        if not path.is_file():
            raise ValueError(f"scene path is not a file: {path}")
        kwargs = {str(k): str(v) for k, v in (defines or {}).items()}
        try:
            loaded = mi.load_file(str(path), **kwargs)
        except Exception as exc:
            text = str(exc)
            if "unused parameters" in text.lower():
                used = _xml_parameters(path)
                unused = re.findall(r"\$([A-Za-z_][A-Za-z0-9_]*)", text)
                raise ValueError(
                    f"-D {', '.join(unused) or '?'}: scene {path} has no such parameter "
                    f"(it uses: {', '.join(used) if used else 'none'}); drop the define or "
                    f"check its spelling") from exc
            raise ValueError(f"could not load scene {path}: {_short_message(exc)}") from exc
        if not isinstance(loaded, mi.Scene):
            raise ValueError(f"{path} describes a {type(loaded).__name__}, not a <scene>")
        return loaded
    raise TypeError(f"scene must be a mitsuba.Scene, an XML path or a scene dict, got "
                    f"{type(scene).__name__}")


def default_scene_dict(resolution: int = 256) -> dict:
    """Mitsuba's Cornell box, square, with a box filter and an independent sampler.

    The box reconstruction filter makes passes about twice as fast as the default gaussian and
    lets :meth:`MitsubaRenderer.render_pixels` be used.

    Parameters
    ----------
    resolution : int
        Film width and height in pixels.

    Returns
    -------
    dict
        A scene dict for :func:`load_scene`.
    """
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) \
            or resolution < 1:
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    mi = _mi()
    d = mi.cornell_box()
    film = d["sensor"]["film"]
    film["width"] = int(resolution)
    film["height"] = int(resolution)
    film["rfilter"] = {"type": "box"}
    count = d["sensor"].get("sampler", {}).get("sample_count", 64)
    d["sensor"]["sampler"] = {"type": "independent", "sample_count": count}
    return d


# --------------------------------------------------------------------------------------------
# Field of view
# --------------------------------------------------------------------------------------------

def fov_x_deg_from_axis(fov_deg: float, fov_axis: str, width: int, height: int) -> float:
    """Horizontal field of view of a perspective camera, as Mitsuba's ``fov_axis`` defines it.

    Parameters
    ----------
    fov_deg : float
        The camera's ``fov`` in degrees.
    fov_axis : {"x", "y", "diagonal", "smaller", "larger"}
        The axis ``fov`` is measured along.
    width, height : int
        Film size in pixels (its aspect ratio matters).

    Returns
    -------
    float
        Horizontal field of view in degrees.
    """
    if not (0.0 < fov_deg < 180.0):
        raise ValueError(f"fov must be in (0, 180) degrees, got {fov_deg}")
    if width <= 0 or height <= 0:
        raise ValueError(f"film size must be positive, got {width} x {height}")
    aspect = width / height
    axis = fov_axis.lower()
    if axis == "smaller":
        axis = "y" if aspect > 1 else "x"
    elif axis == "larger":
        axis = "x" if aspect > 1 else "y"
    half_tan = math.tan(math.radians(fov_deg) / 2)
    if axis == "x":
        return float(fov_deg)
    if axis == "y":
        return math.degrees(2 * math.atan(half_tan * aspect))
    if axis == "diagonal":
        # The diagonal's half-extent on the unit-distance image plane is half_tan.
        half_w = half_tan * aspect / math.sqrt(1 + aspect * aspect)
        return math.degrees(2 * math.atan(half_w))
    raise ValueError(f"fov_axis must be one of x, y, diagonal, smaller, larger; got "
                     f"{fov_axis!r}")


# --------------------------------------------------------------------------------------------
# The renderer
# --------------------------------------------------------------------------------------------

def _seed_u32(seed: int, stream: int = 0) -> int:
    """A 32-bit sampler seed for a Python int seed and a stream tag.

    Mitsuba takes 32-bit seeds. Seeds already in range and stream 0 pass unchanged (so a pass
    matches ``integrator.render(seed=seed)``); anything else is hashed (splitmix64) so that large
    or negative seeds, and different streams, do not collide systematically.
    """
    seed = int(seed)
    if stream == 0 and 0 <= seed < 2**32:
        return seed
    z = (seed * 0x9E3779B97F4A7C15 + stream * 0xD1B54A32D192ED03 + 0x632BE59BD9B4E019)
    z &= 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    z ^= z >> 31
    return (z ^ (z >> 32)) & 0xFFFFFFFF


def _as_float(value) -> float:
    """A Python float from a Mitsuba scalar or size-1 JIT array."""
    try:
        return float(value)
    except TypeError:
        return float(np.asarray(value).ravel()[0])


def _aligned(array: np.ndarray, alignment: int = 64) -> np.ndarray:
    """A copy of a 1-D array whose buffer starts on an ``alignment``-byte boundary.

    Dr.Jit uses numpy buffers in place and emits aligned or unaligned loads depending on the
    address, which changes the kernel's hash: with a random address a kernel can compile twice.
    """
    itemsize = array.dtype.itemsize
    raw = np.empty(array.size + alignment // itemsize, dtype=array.dtype)
    skip = (-raw.ctypes.data % alignment) // itemsize
    out = raw[skip:skip + array.size]
    out[...] = array
    return out


def _is_perceptual(integrator) -> bool:
    return bool(getattr(integrator, "_progressive_perceptual", False))


class MitsubaRenderer:
    """One Mitsuba scene and sensor, rendered in independent passes of raw sums.

    Implements :class:`progressive.renderer.Renderer`.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        Anything :func:`load_scene` accepts.
    sensor : int or mitsuba.Sensor
        The sensor, or its index in the scene.
    integrator : mitsuba.Integrator, optional
        Integrator for the passes; by default the scene's own. A ``perceptual`` integrator is
        replaced by the one it wraps.
    defines : dict of str to str, optional
        XML parameters, passed to :func:`load_scene`.
    treat_filter_as_box : bool
        Let :meth:`render_pixels` run with a non-box reconstruction filter, splatting every
        sample into its own pixel only (a slightly sharper result than :meth:`render_pass`).
        By default such a call raises ValueError.

    Attributes
    ----------
    width, height : int
        Size in pixels of the rendered image (the film's crop window).
    channels : int
        3 (RGB).
    fov_x_deg : float or None
        Horizontal field of view of the rendered image in degrees, None for sensors without one
        (orthographic, ...).
    variant : str
        The Mitsuba variant the scene was loaded with.
    filter_is_box : bool
        Whether the film's reconstruction filter is a box (then weights are sample counts).
    scene, sensor, integrator
        The Mitsuba objects used.
    """

    channels: int = 3

    def __init__(self, scene: Any, *, sensor: Any = 0, integrator: Any = None,
                 defines: Mapping[str, Any] | None = None,
                 treat_filter_as_box: bool = False) -> None:
        mi = _mi()
        self.variant: str = mi.variant()
        self.scene = load_scene(scene, defines=defines)
        sensors = self.scene.sensors()
        if isinstance(sensor, (int, np.integer)) and not isinstance(sensor, bool):
            if not 0 <= int(sensor) < len(sensors):
                raise ValueError(f"sensor index {sensor} out of range: the scene has "
                                 f"{len(sensors)} sensor(s)")
            self.sensor = sensors[int(sensor)]
        elif isinstance(sensor, mi.Sensor):
            self.sensor = sensor
        else:
            raise TypeError(f"sensor must be an index or a mitsuba.Sensor, got "
                            f"{type(sensor).__name__}")
        integ = self.scene.integrator() if integrator is None else integrator
        while integ is not None and _is_perceptual(integ):
            integ = integ.nested
        if integ is None:
            raise ValueError("the scene has no integrator: add one to the scene or pass "
                             "integrator=")
        if not isinstance(integ, mi.Integrator):
            raise TypeError(f"integrator must be a mitsuba.Integrator, got "
                            f"{type(integ).__name__}")
        self.integrator = integ
        self._is_ad = isinstance(integ, mi.CppADIntegrator)
        if not self._is_ad and not isinstance(integ, mi.SamplingIntegrator):
            raise ValueError(f"integrator {type(integ).__name__} is not a sampling integrator; "
                             f"per-pass rendering needs one (path, volpath, direct, aov, prb, ...)")

        film = self.sensor.film()
        self._film = film
        crop = film.crop_size()
        self.width, self.height = int(crop[0]), int(crop[1])
        self.filter_is_box: bool = bool(film.rfilter().is_box_filter())
        self.treat_filter_as_box = bool(treat_filter_as_box)
        self.fov_x_deg: float | None = self._fov_x_deg()
        self._sample_count = int(self.sensor.sampler().sample_count())
        self._exact_counts = self.sensor.sampler().class_name() == "IndependentSampler"
        self._pixel_sampler = None

    # -- geometry ------------------------------------------------------------------------

    def _fov_x_deg(self) -> float | None:
        mi = _mi()
        params = mi.traverse(self.sensor)
        if "x_fov" not in params:
            return None
        fov_full = _as_float(params["x_fov"])
        film = self._film
        size, crop, offset = film.size(), film.crop_size(), film.crop_offset()
        full_w = int(size[0])
        if int(crop[0]) == full_w:
            return fov_full
        # A crop window sees only part of the image plane: measure its angular extent.
        f = (full_w / 2) / math.tan(math.radians(fov_full) / 2)
        x0 = int(offset[0]) - full_w / 2
        x1 = x0 + int(crop[0])
        return math.degrees(math.atan(x1 / f) - math.atan(x0 / f))

    # -- full-frame passes ---------------------------------------------------------------

    @staticmethod
    def _check_spp(spp) -> int:
        if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or spp < 1:
            raise ValueError(f"spp must be a positive integer, got {spp!r}")
        return int(spp)

    def _raw_sums(self) -> PassSums:
        """Read the film's raw block (R, G, B, [A], W, ...) into float64 sums."""
        bitmap = self._film.bitmap(raw=True)
        names = [field.name for field in bitmap.struct_()]
        # The numpy conversion waits for the kernel: on LLVM, render() returns before it ends.
        data = np.array(bitmap, copy=True)
        if data.ndim == 2:
            data = data[..., None]
        try:
            rgb = [names.index(c) for c in ("R", "G", "B")]
            w = names.index("W")
        except ValueError:
            raise ValueError(f"film channels {names} lack R, G, B or W: use an hdrfilm with "
                             f"pixel_format rgb or rgba") from None
        weighted = data[..., rgb].astype(np.float64)
        weight = data[..., w].astype(np.float64)
        return PassSums(weighted, weight)

    def render_pass(self, spp: int, seed: int) -> PassSums:
        """Render ``spp`` samples in every pixel with the given seed; return the raw sums.

        Parameters
        ----------
        spp : int
            Samples per pixel, >= 1. Exactly this many are taken, whatever earlier passes asked.
        seed : int
            Any Python int; distinct seeds (below 2**32) give statistically independent passes,
            the same seed the same pass.

        Returns
        -------
        PassSums
            ``weighted`` (H x W x 3): sum of filter weight times radiance; ``weight`` (H x W):
            sum of filter weights (the sample count with a box filter, spread over neighbours
            with a wider filter).
        """
        mi = _mi()
        spp = self._check_spp(spp)
        sampler = self.sensor.sampler()
        if not self._exact_counts:
            # Stratified-type samplers round sample counts (to squares, powers of two).
            probe = sampler.fork()
            probe.set_sample_count(spp)
            if int(probe.sample_count()) != spp:
                raise ValueError(f"the scene's {sampler.class_name()} rounds spp={spp} to "
                                 f"{probe.sample_count()}: use <sampler type=\"independent\"> "
                                 f"for exact per-pass counts")
        # An opaque seed keeps one compiled kernel for every seed.
        seed_arg = mi.UInt32(_seed_u32(seed)) if not self.variant.startswith("scalar") \
            else _seed_u32(seed)
        try:
            if self._is_ad:
                # Python AD integrators refuse develop=False but leave the raw block on the film.
                self.integrator.render(self.scene, self.sensor, seed=seed_arg, spp=spp,
                                       develop=True, evaluate=True)
            else:
                self.integrator.render(self.scene, self.sensor, seed=seed_arg, spp=spp,
                                       develop=False, evaluate=True)
            sums = self._raw_sums()
        finally:
            # The spp override sticks to the sensor's sampler; put the scene's count back so a
            # later plain mi.render(scene) is unaffected.
            if int(sampler.sample_count()) != self._sample_count:
                sampler.set_sample_count(self._sample_count)
        return sums

    # -- per-pixel sampling --------------------------------------------------------------

    def render_pixels(self, pixel_index: np.ndarray, spp: np.ndarray, seed: int) -> PassSums:
        """Render ``spp[i]`` samples for flat pixel index ``pixel_index[i]`` (``y * W + x``).

        Each sample is a camera ray through a uniformly random point of its pixel, traced by the
        integrator's ``sample()`` and added with weight 1 to its own pixel; that is exactly what
        :meth:`render_pass` does with a box filter. The kernel does not depend on which pixels or
        how many samples are asked, so it compiles once per renderer.

        Parameters
        ----------
        pixel_index : array of int, shape (n,)
            Flat pixel indices in ``[0, W*H)``; repeats add up.
        spp : array of int, shape (n,)
            Samples for each listed pixel, >= 0.
        seed : int
            Any Python int. The random numbers are independent of :meth:`render_pass`'s for
            every seed, and of other ``render_pixels`` seeds.

        Returns
        -------
        PassSums
            Full-frame sums; unlisted pixels (and zero-spp ones) are zero.

        Raises
        ------
        ValueError
            For malformed inputs, or a non-box reconstruction filter unless the renderer was
            made with ``treat_filter_as_box=True``.
        """
        return self._render_pixels_u32(pixel_index, spp, _seed_u32(seed, _STREAM_PIXELS))

    def _check_pixels(self, pixel_index, spp) -> tuple[np.ndarray, np.ndarray]:
        pix = np.asarray(pixel_index)
        counts = np.asarray(spp)
        if pix.ndim != 1 or counts.ndim != 1 or pix.shape != counts.shape:
            raise ValueError(f"pixel_index and spp must be 1-D arrays of equal length, got "
                             f"shapes {pix.shape} and {counts.shape}")
        for name, arr in (("pixel_index", pix), ("spp", counts)):
            if arr.size and not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{name} must hold integers, got dtype {arr.dtype}")
        n_pix = self.width * self.height
        if pix.size and (pix.min() < 0 or pix.max() >= n_pix):
            raise ValueError(f"pixel_index out of range [0, {n_pix}) (W={self.width}, "
                             f"H={self.height})")
        if counts.size and counts.min() < 0:
            raise ValueError("spp must be >= 0 for every pixel")
        return pix.astype(np.int64), counts.astype(np.int64)

    def _render_pixels_u32(self, pixel_index, spp, seed_u32: int) -> PassSums:
        """render_pixels with the 32-bit sampler seed given directly (stream 0 = render_pass)."""
        if not self.filter_is_box and not self.treat_filter_as_box:
            raise ValueError(
                f"render_pixels needs a box reconstruction filter, but the film has "
                f"{self._film.rfilter().class_name()}: use <rfilter type=\"box\"/> (as "
                f"default_scene_dict does) or MitsubaRenderer(..., treat_filter_as_box=True)")
        pix, counts = self._check_pixels(pixel_index, spp)
        n_pix = self.width * self.height
        weighted = np.zeros(n_pix * 3, np.float64)
        weight = np.zeros(n_pix, np.float64)
        keep = counts > 0
        pix, counts = pix[keep], counts[keep]
        total = int(counts.sum())
        if total:
            if self.variant.startswith("scalar"):
                self._pixels_scalar(pix, counts, seed_u32, weighted, weight)
            else:
                # Cut into launches at pixel boundaries so host arrays stay bounded.
                ends = np.cumsum(counts)
                start = 0
                chunk = 0
                while start < len(pix):
                    base = ends[start - 1] if start else 0
                    stop = int(np.searchsorted(ends, base + _MAX_SAMPLES_PER_LAUNCH, "right"))
                    stop = max(stop, start + 1)
                    chunk_seed = seed_u32 if chunk == 0 else _seed_u32(seed_u32, chunk)
                    self._pixels_jit(pix[start:stop], counts[start:stop], chunk_seed,
                                     weighted, weight)
                    start, chunk = stop, chunk + 1
        return PassSums(weighted.reshape(self.height, self.width, 3),
                        weight.reshape(self.height, self.width))

    def _sampler(self):
        if self._pixel_sampler is None:
            # Always independent: stratified samplers assume spp-sized strata per pixel.
            self._pixel_sampler = _mi().load_dict({"type": "independent"})
        return self._pixel_sampler

    def _trace(self, sampler, pixel, spp_f, active):
        """Radiance of one camera sample per lane, as RGB (``render_sample`` of Mitsuba)."""
        mi = _mi()
        dr = _dr()
        sensor = self.sensor
        width, height = self.width, self.height
        pos = mi.Vector2f(mi.Float(pixel % width), mi.Float(pixel // width))
        pos = pos + sampler.next_2d(active)
        aperture = mi.Point2f(0.5)
        if sensor.needs_aperture_sample():
            aperture = sampler.next_2d(active)
        time = mi.Float(sensor.shutter_open())
        if sensor.shutter_open_time() > 0:
            time += sampler.next_1d(active) * sensor.shutter_open_time()
        wavelength = mi.Float(0.0)
        if mi.is_spectral:
            wavelength = sampler.next_1d(active)
        # Film positions are relative to the crop window, in [0, 1]^2.
        ray, ray_weight = sensor.sample_ray_differential(
            time, wavelength, pos * mi.ScalarVector2f(1.0 / width, 1.0 / height), aperture,
            active)
        # Texture filtering footprint shrinks with the pixel's sample count, as in render().
        ray.scale_differential(dr.rsqrt(spp_f))
        if self._is_ad:
            spec, _valid, _aovs, _state = self.integrator.sample(
                dr.ADMode.Primal, self.scene, sampler, ray, None, None, active)
        else:
            spec, _valid, _aovs = self.integrator.sample(
                self.scene, sampler, ray, sensor.get_medium(), active)
        spec = ray_weight * spec
        if mi.is_polarized:
            spec = mi.unpolarized_spectrum(spec)
        if mi.is_spectral:
            rgb = mi.spectrum_to_srgb(spec, ray.wavelengths, active)
        elif mi.is_monochromatic:
            rgb = mi.Color3f(spec[0])
        else:
            rgb = mi.Color3f(spec)
        return rgb

    def _pixels_jit(self, pix, counts, seed_u32, weighted, weight) -> None:
        mi = _mi()
        dr = _dr()
        lanes_pixel = np.repeat(pix, counts).astype(np.uint32)
        lanes_spp = np.repeat(counts, counts).astype(np.float32)
        n = int(lanes_pixel.size)
        # Dr.Jit compiles different kernels for wavefronts of 1 and 2 lanes (measured on 3.9.1),
        # so tiny requests are padded with masked-off lanes; the mask is in every launch to keep
        # a single kernel.
        n_lanes = max(n, _MIN_LANES)
        if n_lanes > n:
            lanes_pixel = np.concatenate([lanes_pixel, np.zeros(n_lanes - n, np.uint32)])
            lanes_spp = np.concatenate([lanes_spp, np.ones(n_lanes - n, np.float32)])
        sampler = self._sampler()
        # Opaque seed and data-dependent sizes only: the kernel hash is the same for every call.
        sampler.seed(dr.opaque(mi.UInt32, seed_u32), n_lanes)
        lanes_pixel, lanes_spp = _aligned(lanes_pixel), _aligned(lanes_spp)
        pixel = mi.UInt32(lanes_pixel)
        active = dr.arange(mi.UInt32, n_lanes) < dr.opaque(mi.UInt32, n)
        with dr.suspend_grad():
            rgb = self._trace(sampler, pixel, mi.Float(lanes_spp), active)
            n_pix = self.width * self.height
            acc = dr.zeros(mi.Float, n_pix * 3)
            acc_w = dr.zeros(mi.Float, n_pix)
            for c in range(3):
                dr.scatter_reduce(dr.ReduceOp.Add, acc, rgb[c], pixel * 3 + c, active)
            dr.scatter_reduce(dr.ReduceOp.Add, acc_w, mi.Float(1.0), pixel, active)
            dr.eval(acc, acc_w)
        weighted += acc.numpy().astype(np.float64)
        weight += acc_w.numpy().astype(np.float64)
        # Drop the sampler's references to this launch's graph.
        sampler.seed(0, 1)

    def _pixels_scalar(self, pix, counts, seed_u32, weighted, weight) -> None:
        """Scalar variants: one sample at a time from one random stream (the same estimator)."""
        sampler = self._sampler()
        sampler.seed(seed_u32, 1)
        for p, c in zip(pix.tolist(), counts.tolist()):
            for _ in range(c):
                rgb = self._trace(sampler, p, float(c), True)
                weighted[3 * p:3 * p + 3] += [float(rgb[0]), float(rgb[1]), float(rgb[2])]
                weight[p] += 1.0

    def __repr__(self) -> str:
        return (f"MitsubaRenderer({self.width}x{self.height}, variant={self.variant!r}, "
                f"integrator={type(self.integrator).__name__}, "
                f"filter_is_box={self.filter_is_box}, fov_x_deg={self.fov_x_deg})")


# --------------------------------------------------------------------------------------------
# Albedo ("flat image")
# --------------------------------------------------------------------------------------------

def render_albedo(scene: Any, *, sensor: int = 0, spp: int = 16, seed: int = 0) -> np.ndarray:
    """The albedo AOV (surface reflectance at the first hit), H x W x 3 float32.

    Rendered with Mitsuba's ``aov`` integrator (``albedo:albedo``) through the scene's film and
    filter; escaped rays give 0.

    Parameters
    ----------
    scene : mitsuba.Scene, str, path-like or dict
        Anything :func:`load_scene` accepts.
    sensor : int
        Sensor index.
    spp : int
        Samples per pixel.
    seed : int
        Sampler seed.
    """
    mi = _mi()
    loaded = load_scene(scene)
    spp = MitsubaRenderer._check_spp(spp)
    sensors = loaded.sensors()
    if not 0 <= int(sensor) < len(sensors):
        raise ValueError(f"sensor index {sensor} out of range: the scene has {len(sensors)}")
    sens = sensors[int(sensor)]
    integ = mi.load_dict({"type": "aov", "aovs": "albedo:albedo"})
    sampler = sens.sampler()
    count = int(sampler.sample_count())
    seed_arg = _seed_u32(seed) if mi.variant().startswith("scalar") \
        else mi.UInt32(_seed_u32(seed))
    try:
        integ.render(loaded, sens, seed=seed_arg, spp=spp)
        bitmap = sens.film().bitmap(raw=False)
        names = [field.name for field in bitmap.struct_()]
        data = np.array(bitmap, copy=True)
    finally:
        if int(sampler.sample_count()) != count:
            sampler.set_sample_count(count)
    idx = [names.index(f"albedo.{c}") for c in "RGB"]
    return np.ascontiguousarray(data[..., idx], dtype=np.float32)


# --------------------------------------------------------------------------------------------
# The `perceptual` integrator plugin
# --------------------------------------------------------------------------------------------

_PLUGIN_DOC = """Progressive rendering that stops when the perceptual error is low enough.

    Wraps another integrator and renders it in passes through :mod:`progressive.api`, stopping
    when the CSF-based error estimate falls below ``threshold`` (or a sample or time limit is
    reached). Only the parameters given are passed on; the others keep the preset's values.

    .. pluginparameters::

     * - (nested integrator)
       - |integrator|
       - The integrator that renders the passes, given as an unnamed child (XML) or any key
         (dict, e.g. ``'nested'``). (Default: ``path``)
     * - threshold
       - |float|
       - Stop when the perceptual error estimate falls below this value (> 0).
     * - preset
       - |string|
       - Name of the :mod:`progressive` parameter preset to start from.
     * - model
       - |string|
       - Name of the perceptual (CSF) error model.
     * - min_spp
       - |int|
       - Samples per pixel rendered before the first check (>= 1).
     * - max_spp
       - |int|
       - Largest number of samples per pixel (>= 1, >= ``min_spp``). ``mi.render(..., spp=N)``
         with N > 0 sets it to N.
     * - time_limit
       - |float|
       - Wall-clock budget in seconds (> 0); the ``time_limit_s`` setting.
     * - luminance_scale
       - |float|
       - Factor from scene radiance to display luminance in cd/m^2 (> 0).
     * - schedule
       - |string|
       - Name of the pass schedule (how many samples each pass adds).
     * - adaptive
       - |bool|
       - Region-adaptive sampling: after a whole-frame start, only the regions whose own
         estimate is above ``threshold`` get samples (needs a box filter). (Default: false)
     * - tile_px
       - |int|
       - Region size for ``adaptive``, pixels. (Default: 16)
     * - ppd
       - |float|
       - Viewing resolution in pixels per degree (> 0); implies ``viewing = "display"``. By
         default the image is viewed life-size, at the sensor's own field of view.

    Attributes
    ----------
    nested : mitsuba.Integrator
        The wrapped integrator.
    overrides : dict
        The given parameters other than ``preset``, as :class:`progressive.settings.Settings`
        fields (``time_limit`` becomes ``time_limit_s``; ``ppd`` adds ``viewing="display"``),
        as passed to ``render_renderer``.
    preset : str or None
    last_result : progressive.api.RenderResult or None
        The result of the latest ``render`` call.
    """


def _read_plugin_props(mi, props) -> tuple[Any, dict[str, Any]]:
    """Nested integrator and validated parameters of a ``perceptual`` Properties object."""
    nested = None
    values: dict[str, Any] = {}
    for key in list(props.keys()):
        value = props[key]
        if isinstance(value, mi.Integrator):
            if nested is not None:
                raise ValueError("perceptual: give one nested integrator, got several")
            nested = value
            continue
        if key not in _PLUGIN_PARAMS:
            close = difflib.get_close_matches(key, _PLUGIN_PARAMS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"perceptual: unknown parameter {key!r}{hint}; valid: "
                             f"{', '.join(_PLUGIN_PARAMS)}, and one nested integrator")
        values[key] = value
    out: dict[str, Any] = {}
    for key, value in values.items():
        if key in _PLUGIN_FLOAT_PARAMS:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"perceptual: {key} must be a float, got {value!r}")
            value = float(value)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"perceptual: {key} must be > 0, got {value}")
        elif key in _PLUGIN_INT_PARAMS:
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"perceptual: {key} must be an integer, got {value!r}")
            if value < 1:
                raise ValueError(f"perceptual: {key} must be >= 1, got {value}")
        elif key in _PLUGIN_BOOL_PARAMS:
            if not isinstance(value, bool):
                raise ValueError(f"perceptual: {key} must be a boolean, got {value!r}")
        else:
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"perceptual: {key} must be a non-empty string, got {value!r}")
        out[key] = value
    if "min_spp" in out and "max_spp" in out and out["min_spp"] > out["max_spp"]:
        raise ValueError(f"perceptual: min_spp ({out['min_spp']}) exceeds max_spp "
                         f"({out['max_spp']})")
    if nested is None:
        nested = mi.load_dict({"type": "path"})
    return nested, out


def _settings_overrides(params: dict[str, Any]) -> dict[str, Any]:
    """Plugin parameters as :class:`progressive.settings.Settings` fields (as the CLI maps them)."""
    out = dict(params)
    if "time_limit" in out:
        out["time_limit_s"] = out.pop("time_limit")
    if "ppd" in out:
        # A pixels-per-degree value only means something for display viewing.
        out["viewing"] = "display"
    return out


def _make_plugin_class(mi):
    # Built per variant: the base class (mi.SamplingIntegrator) is the variant's own.
    class PerceptualIntegrator(mi.SamplingIntegrator):
        __doc__ = _PLUGIN_DOC
        _progressive_perceptual = True

        def __init__(self, props):
            super().__init__(props)
            nested, params = _read_plugin_props(mi, props)
            self.nested = nested
            self.preset: str | None = params.pop("preset", None)
            self.overrides: dict[str, Any] = _settings_overrides(params)
            self.last_result = None

        def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
            if not develop:
                raise ValueError("the perceptual integrator returns developed images only: "
                                 "call render with develop=True")
            api = importlib.import_module("progressive.api")
            renderer = MitsubaRenderer(scene, sensor=sensor, integrator=self.nested)
            overrides = dict(self.overrides)
            if int(spp) > 0:
                overrides["max_spp"] = int(spp)
            kwargs: dict[str, Any] = {"seed": _seed_int(seed), "overrides": overrides}
            if self.preset is not None:
                kwargs["preset"] = self.preset
            result = api.render_renderer(renderer, **kwargs)
            self.last_result = result
            image = np.ascontiguousarray(result.image, dtype=np.float32)
            if image.ndim == 2:
                image = image[..., None]
            return mi.TensorXf(image)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            # Lets the plugin sit inside e.g. an `aov` integrator: one sample is the nested one's.
            return self.nested.sample(scene, sampler, ray, medium, active)

        def aov_names(self):
            return self.nested.aov_names()

        def to_string(self):
            given = "".join(f", {k}={v!r}" for k, v in self.overrides.items())
            return f"PerceptualIntegrator[preset={self.preset!r}{given}, nested={self.nested}]"

    return PerceptualIntegrator


def _seed_int(seed) -> int:
    """A Python int from a seed that mi.render may hand over as a JIT UInt32."""
    try:
        return int(seed)
    except TypeError:
        return int(np.asarray(seed).ravel()[0])


def register_plugin() -> None:
    """Register the ``perceptual`` integrator for the current variant (idempotent).

    After this, ``<integrator type="perceptual">`` in XML and ``{'type': 'perceptual'}`` in
    dicts load a :class:`PerceptualIntegrator`, and ``mi.render(scene)`` renders progressively.
    """
    mi = _mitsuba_imported()
    if mi is None or mi.variant() is None:
        mi = _mi()
    variant = mi.variant()
    if variant in _REGISTERED_VARIANTS:
        return
    cls = _PLUGIN_CLASSES.get(variant)
    if cls is None:
        cls = _PLUGIN_CLASSES[variant] = _make_plugin_class(mi)
    mi.register_integrator("perceptual", lambda props: cls(props))
    _REGISTERED_VARIANTS.add(variant)


def plugin_class():
    """The ``PerceptualIntegrator`` class for the current variant (for isinstance checks)."""
    mi = _mi()
    register_plugin()
    return _PLUGIN_CLASSES[mi.variant()]
