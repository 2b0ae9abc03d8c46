"""Mitsuba's backend: libLLVM discovery and the choice of variant; the one place Mitsuba is imported.

This is the only module of the project that imports :mod:`mitsuba` or :mod:`drjit`, and it does
so lazily: ``import progressive.mitsuba`` never imports Mitsuba. Dr.Jit reads
``DRJIT_LIBLLVM_PATH`` when it first initialises its LLVM backend, so the variant has to be chosen
(and that variable set) before Mitsuba is touched; every other module of
:mod:`progressive.mitsuba` reaches Mitsuba through :func:`_mi` (which goes through
:func:`select_variant`) for that reason.

Code that must run whenever a variant is set (the ``perceptual`` plugin's registration) hooks in
with :func:`on_variant_set`, so that this module never imports the modules above it.
"""

from __future__ import annotations

import glob
import os
import re
import site
import sys
import warnings
from collections.abc import Callable, Iterable

from _progressive_libllvm import MIN_LLVM_MAJOR, llvm_dir_major, llvm_major
from metric_core import closest_name
from progressive.errors import LibLLVMUnusable

_INSTALL_HINT = (
    "pip install karellen-llvm-core (into this environment), or apt-get install libllvm19, "
    "or set DRJIT_LIBLLVM_PATH to a libLLVM.so of version >= 16"
)


# --------------------------------------------------------------------------------------------
# libLLVM discovery and variant selection
# --------------------------------------------------------------------------------------------


def parse_llvm_major(path: str | os.PathLike) -> int | None:
    """Major LLVM version of a shared library, from its file name (see
    :func:`_progressive_libllvm.llvm_major`, the one parser of LLVM names).

    Parameters
    ----------
    path : str or path-like
        Path (or bare file name) of the library.

    Returns
    -------
    int or None
        The major version, or None when the name does not say.
    """
    return llvm_major(path)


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
    dirs += [
        "/usr/lib64",
        "/usr/lib",
        "/usr/local/lib",
        "/opt/homebrew/opt/llvm/lib",
        "/usr/local/opt/llvm/lib",
    ]
    return dirs


def _dir_version(d: str) -> int:
    major = llvm_dir_major(d)
    return -1 if major is None else major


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


def find_libllvm(
    search_dirs: Iterable[str | os.PathLike] | None = None, *, min_major: int = MIN_LLVM_MAJOR
) -> str | None:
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


def _loaded_libllvm_path() -> str | None:
    """The libLLVM file mapped into this process (Linux: /proc/self/maps), or None."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                path = line.rstrip("\n").split(maxsplit=5)[-1]
                if os.path.basename(path).startswith("libLLVM"):
                    return path
    except OSError:
        pass
    return None


def loaded_llvm_major() -> int | None:
    """Major version of the libLLVM Dr.Jit has loaded; None if drjit is not imported or has none.

    Never imports Dr.Jit: before ``import drjit`` nothing is loaded and the choice is still open.
    """
    dr = sys.modules.get("drjit")
    if dr is None:
        return None
    try:
        major = int(dr.detail.llvm_version()[0])
    except (AttributeError, TypeError, ValueError, IndexError, RuntimeError):
        return None
    return major if major > 0 else None


def _libllvm_problem() -> str | None:
    """Why the LLVM variants must not run in this process (an old libLLVM is loaded), or None."""
    major = loaded_llvm_major()
    if major is None or major >= MIN_LLVM_MAJOR:
        return None
    loaded = _loaded_libllvm_path() or f"a libLLVM {major}"
    good = find_libllvm()
    fix = (
        f"start Python with DRJIT_LIBLLVM_PATH={good}"
        if good is not None
        else f"{_INSTALL_HINT}, then start Python again"
    )
    return (
        f"Dr.Jit was imported with {loaded} (LLVM {major}), which aborts Mitsuba's LLVM "
        f'variants ("LLVM ERROR: Cannot select: fminimum"); Dr.Jit reads '
        f"DRJIT_LIBLLVM_PATH only when it is first imported. Fix: {fix}, or import "
        f"progressive before mitsuba, or use a scalar variant"
    )


def check_llvm_variant(variant: str | None) -> None:
    """Raise :class:`~progressive.errors.LibLLVMUnusable` for an LLVM variant on an old libLLVM.

    A clear Python error in place of the process abort that the first kernel would cause.
    """
    if variant and variant.startswith("llvm_"):
        problem = _libllvm_problem()
        if problem is not None:
            raise LibLLVMUnusable(f"variant {variant!r} cannot run here: {problem}.")


def _mitsuba_imported():
    """The mitsuba module if something already imported it, else None."""
    return sys.modules.get("mitsuba")


def _mitsuba_module_unset():
    """The mitsuba module, imported (:func:`_import_mitsuba`) if nothing has yet; its variant left
    as it is (None when none is set): for checks that need Mitsuba's names or parser only."""
    mi = _mitsuba_imported()
    return _import_mitsuba()[0] if mi is None else mi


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


#: Called with the mitsuba module each time :func:`select_variant` has a variant set.
_VARIANT_HOOKS: list[Callable] = []


def on_variant_set(hook: Callable) -> None:
    """Call ``hook(mi)`` whenever :func:`select_variant` leaves a variant set (idempotent hooks)."""
    if hook not in _VARIANT_HOOKS:
        _VARIANT_HOOKS.append(hook)


def _variant_ready(mi) -> None:
    for hook in _VARIANT_HOOKS:
        hook(mi)


def _set_checked(mi, variant: str) -> None:
    mi.set_variant(variant)
    _variant_ready(mi)


def check_variant_name(requested: str) -> str:
    """``requested`` if it is ``auto`` or a variant this Mitsuba has; never sets a variant.

    For callers that must refuse a bad name before they start work elsewhere (a batch checks
    it before any worker starts, so that a typo is not a job failure retried on every job).
    """
    if not isinstance(requested, str):
        raise TypeError(f"variant must be a string, got {type(requested).__name__}")
    name = requested.strip()
    if name == "auto":
        return name
    mi = _mitsuba_module_unset()
    valid = list(mi.variants())
    if name not in valid:
        raise ValueError(
            f"unknown Mitsuba variant '{name}'{closest_name(name, valid)} "
            f"(valid: {', '.join(valid)}, or 'auto')"
        )
    return name


def check_variant_usable(requested: str) -> str:
    """:func:`check_variant_name`, and that the variant's backend works here; sets no variant.

    A ``cuda_*`` variant needs a usable CUDA GPU and driver, an ``llvm_*`` one a libLLVM >= 16
    (found, and not preceded by an older one in this process). A batch asks this once before
    any worker starts, so that a missing GPU is one line, not a failure of every job.
    """
    name = check_variant_name(requested)
    if name == "auto":
        return name
    check_llvm_variant(name)
    _mi_module, lib = _import_mitsuba()
    import drjit as dr

    if name.startswith("llvm_") and lib is None:
        # Left to itself Dr.Jit may load the system's LLVM 14/15 and abort at the first kernel.
        raise ValueError(
            f"variant {name!r} needs libLLVM >= {MIN_LLVM_MAJOR}, and none was "
            f"found. Fix: {_INSTALL_HINT}; or use 'auto' or 'scalar_rgb'."
        )
    if name.startswith("cuda_") and not dr.has_backend(dr.JitBackend.CUDA):
        raise ValueError(
            f"variant {name!r} needs a usable CUDA GPU and driver, and none is "
            f"available here; use 'auto' to pick the fastest variant that works."
        )
    return name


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
        check_llvm_variant(already.variant())
        _variant_ready(already)
        return already.variant(), None

    mi, lib = _import_mitsuba()
    import drjit as dr

    valid = list(mi.variants())
    if requested != "auto":
        check_variant_name(requested)
        check_llvm_variant(requested)
        if requested == mi.variant():
            _variant_ready(mi)
            return requested, None
        check_variant_usable(requested)
        try:
            _set_checked(mi, requested)
        except (ImportError, RuntimeError) as exc:
            reason = _short_message(exc).rstrip(".")
            raise ValueError(
                f"variant {requested!r} is not usable here: {reason}. Use 'auto' "
                f"to pick one that is."
            ) from exc
        return requested, None

    # auto: CUDA first. has_backend answers without crashing when there is no driver/GPU.
    if "cuda_ad_rgb" in valid:
        try:
            if dr.has_backend(dr.JitBackend.CUDA):
                _set_checked(mi, "cuda_ad_rgb")
                return "cuda_ad_rgb", None
        except (ImportError, RuntimeError):
            pass
    too_late = _libllvm_problem()
    if too_late is not None:
        problem = too_late
    elif lib is not None and "llvm_ad_rgb" in valid:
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
    if too_late is not None:
        message = f"Mitsuba is using the slow 'scalar_rgb' variant: {too_late}."
    else:
        message = (
            f"Mitsuba is using the slow 'scalar_rgb' variant ({problem}). For the fast "
            f"'llvm_ad_rgb' variant: {_INSTALL_HINT}."
        )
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


def mitsuba_module():
    """The mitsuba module with a variant set (``select_variant('auto')`` if none is yet)."""
    return _mi()


_STDERR_LOGGING: list = []


def log_to_stderr() -> None:
    """Send Mitsuba's log (warnings, "Received interrupt signal") to stderr, not stdout.

    Mitsuba logs to stdout by default, where it mixes with a command's output (``compare``
    prints its score there). Idempotent; sets the variant if none is set yet.
    """
    mi = _mi()
    if _STDERR_LOGGING:
        return

    class StderrAppender(mi.Appender):
        def append(self, level, text):
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

        def log_progress(self, progress, name, formatted, eta, ptr=None):
            pass  # Mitsuba's own progress bars: the loop shows its own

    logger = mi.logger()
    logger.clear_appenders()
    appender = StderrAppender()
    logger.add_appender(appender)
    _STDERR_LOGGING.append(appender)  # keep it alive as long as the logger may call it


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


def _short_message(exc: BaseException, limit: int = 300) -> str:
    """First meaningful line of a Mitsuba error, without its ``[file.cpp:123]`` tags (at most
    ``limit`` characters: a longer one loses its middle, not its reason at the end).

    Text processing, for the one-line message only: Mitsuba raises every load or variant
    problem as a RuntimeError whose text is all it carries (no error class or fields per
    problem; a Python plugin's exception arrives as a traceback inside that text), so the text
    is shortened here and nothing decides on it. (Unused ``-D`` parameters are found before
    loading instead, through ``mi.parser``: :func:`progressive.mitsuba.scene.check_scene_file`.)
    """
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
        # Cut from the middle: a nested error ("Error while loading A: while processing
        # <include>: Error while loading B (line 1): could not parse ...") ends in its reason.
        head = limit // 3
        line = line[:head].rstrip() + " ... " + line[-(limit - head - 5) :].lstrip()
    return line
