"""Point Dr.Jit at this environment's libLLVM before anything imports it.

Run at interpreter start by ``progressive_libllvm.pth`` (installed beside the package in
site-packages), so that a plain ``import mitsuba`` / ``mi.set_variant("llvm_ad_rgb")`` finds the
libLLVM >= 16 that ``karellen-llvm-core`` installs into ``<prefix>/lib``. Dr.Jit loads libLLVM
when ``drjit`` is first imported and reads ``DRJIT_LIBLLVM_PATH`` only then; left to itself it
may load Debian's LLVM 14/15, which aborts the process at the first kernel ("LLVM ERROR: Cannot
select: fminimum").

Kept tiny and safe, because it runs in every interpreter of the environment: it imports nothing
but :mod:`os` and :mod:`sys` (never Mitsuba or Dr.Jit), changes nothing when
``DRJIT_LIBLLVM_PATH`` is already set or no such library exists, and never raises.
:func:`progressive.mitsuba.backend.find_libllvm` is the full search (system folders too) that
``progressive`` itself uses.
"""

import os
import sys

#: Oldest LLVM that Dr.Jit's kernels compile with (the same as progressive.mitsuba.backend).
MIN_LLVM_MAJOR = 16


def bundled_libllvm(prefix=None):
    """Path of the newest ``<prefix>/lib/libLLVM.so.N...`` with N >= 16, or None."""
    lib_dir = os.path.join(sys.prefix if prefix is None else prefix, "lib")
    try:
        names = os.listdir(lib_dir)
    except OSError:
        return None
    best = None
    for name in names:
        if not name.startswith("libLLVM.so."):
            continue
        major = name[len("libLLVM.so."):].split(".")[0]
        if major.isdigit() and int(major) >= MIN_LLVM_MAJOR:
            path = os.path.join(lib_dir, name)
            if os.path.isfile(path) and (best is None or int(major) > best[0]):
                best = (int(major), path)
    return None if best is None else best[1]


def _major(path):
    """LLVM major version from a library's file name (libLLVM-15.so.1, libLLVM.so.23.1), or None."""
    name = os.path.basename(path)
    for prefix in ("libLLVM-", "libLLVM.so."):
        if name.startswith(prefix):
            digits = name[len(prefix):].split(".")[0]
            return int(digits) if digits.isdigit() else None
    return None


def set_env(replace_old=False):
    """Set ``DRJIT_LIBLLVM_PATH`` to :func:`bundled_libllvm` if it is unset and one exists.

    With ``replace_old`` (what ``import progressive`` asks), a value naming a missing file or an
    LLVM older than 16 is replaced too. Nothing changes once ``drjit`` is imported.
    """
    if "drjit" in sys.modules:
        return
    current = os.environ.get("DRJIT_LIBLLVM_PATH")
    if current:
        if not replace_old:
            return
        major = _major(current)
        if os.path.isfile(current) and (major is None or major >= MIN_LLVM_MAJOR):
            return
    path = bundled_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = path


try:
    set_env()
except Exception:  # noqa: BLE001 - interpreter start-up must never fail because of this
    pass
