"""Import order of ``progressive`` and ``mitsuba``, and the libLLVM that Dr.Jit loads.

Dr.Jit loads libLLVM once, when ``drjit`` is first imported, from ``DRJIT_LIBLLVM_PATH`` or the
system; Debian's LLVM 14/15 then abort the process at the first kernel ("LLVM ERROR: Cannot
select: fminimum", exit 134). These tests run real interpreters (subprocesses) with real
Mitsuba renders: the README's plugin example must work in either order, and a wrong order on an
old libLLVM must be a Python error, never an abort.
"""

from __future__ import annotations

import glob
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import _progressive_libllvm as startup

_BUNDLED = startup.bundled_libllvm()
_OLD_LLVM = sorted(
    p for p in glob.glob("/usr/lib/*-linux-gnu/libLLVM-1[45].so.1") if os.path.isfile(p)
)

needs_bundled = pytest.mark.skipif(_BUNDLED is None, reason="no libLLVM >= 16 in sys.prefix/lib")
needs_old = pytest.mark.skipif(not _OLD_LLVM, reason="no Debian libLLVM 14/15 installed")

# The README's plugin example, on a 16 x 16 Cornell box.
_PLUGIN_EXAMPLE = """
    cb = mi.cornell_box()
    cb["sensor"]["film"]["width"] = cb["sensor"]["film"]["height"] = 16
    scene = mi.load_dict({**cb, "integrator": {"type": "perceptual", "nested": {"type": "path"},
                                               "threshold": 0.3, "max_spp": 8}})
    image = mi.render(scene)
    import drjit as dr
    print("spp", scene.integrator().last_result.spp, "llvm", dr.detail.llvm_version()[0])
"""


def _run(code: str, *, llvm_path: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    if llvm_path is not None:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@needs_bundled
def test_readme_plugin_order_works_in_a_fresh_interpreter():
    # mitsuba first, variant set, then progressive: only the start-up hook can make this work.
    proc = _run(
        'import mitsuba as mi\nmi.set_variant("llvm_ad_rgb")\nimport progressive\n'
        + textwrap.dedent(_PLUGIN_EXAMPLE),
        llvm_path=None,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    words = proc.stdout.split()
    assert words[0] == "spp" and 1 <= int(words[1]) <= 8 and int(words[3]) >= 16


def test_startup_hook_sets_the_variable_at_interpreter_start():
    proc = _run(
        "import os, sys; print(os.environ.get('DRJIT_LIBLLVM_PATH')); "
        "print('drjit' in sys.modules)",
        llvm_path=None,
    )
    lines = proc.stdout.split()
    assert lines[1] == "False"  # the hook never imports Dr.Jit (or Mitsuba)
    assert lines[0] == str(_BUNDLED)


def test_startup_hook_keeps_a_variable_already_set():
    proc = _run("import os; print(os.environ['DRJIT_LIBLLVM_PATH'])", llvm_path="/some/lib.so")
    assert proc.stdout.strip() == "/some/lib.so"


def test_bundled_libllvm_takes_the_newest_acceptable(tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    for name in (
        "libLLVM.so.15.0",
        "libLLVM.so.19.1",
        "libLLVM.so.23.1",
        "libLLVM.so.x",
        "libLTO.so.30.1",
    ):
        (lib / name).write_bytes(b"")
    (lib / "libLLVM.so.40").mkdir()  # not a file
    assert startup.bundled_libllvm(tmp_path) == str(lib / "libLLVM.so.23.1")
    assert startup.bundled_libllvm(tmp_path / "missing") is None
    (lib / "libLLVM.so.23.1").unlink()
    (lib / "libLLVM.so.19.1").unlink()
    assert startup.bundled_libllvm(tmp_path) is None  # 15 is too old


@pytest.mark.parametrize(
    "names, expected",
    [
        # karellen-llvm-core's layout today: the real file and two symlinks to it.
        (("libLLVM.so.23.1", "libLLVM-23.so@", "libLLVM.so@"), "libLLVM.so.23.1"),
        # a release that ships the Debian spelling only, or only an unversioned symlink.
        (("libLLVM-24.so.1",), "libLLVM-24.so.1"),
        (("libLLVM.so.18.1", "libLLVM-19.so"), "libLLVM-19.so"),
    ],
)
def test_bundled_libllvm_reads_every_spelling(tmp_path, names, expected):
    lib = tmp_path / "lib"
    lib.mkdir()
    real = None
    for name in names:
        if name.endswith("@"):
            (lib / name[:-1]).symlink_to(real)
        else:
            real = lib / name
            real.write_bytes(b"")
    assert startup.bundled_libllvm(tmp_path) == str(lib / expected)


def test_one_parser_of_llvm_names(tmp_path):
    # The start-up hook and the backend read LLVM versions with the same code and bound.
    from progressive.mitsuba import backend

    assert backend.MIN_LLVM_MAJOR == startup.MIN_LLVM_MAJOR
    folder = tmp_path / "llvm-19" / "lib"
    folder.mkdir(parents=True)
    (folder / "libLLVM.so").write_bytes(b"")
    for name in (
        "libLLVM-19.so.1",
        "libLLVM.so.23.1",
        "libLLVMSupport.so.19",
        str(folder / "libLLVM.so"),
    ):
        assert backend.parse_llvm_major(name) == startup.llvm_major(name)
    assert startup.llvm_major(folder / "libLLVM.so") == 19
    assert backend._dir_version("/usr/lib/llvm-17/lib") == 17


@needs_old
def test_wrong_order_on_an_old_libllvm_is_a_python_error_not_an_abort():
    proc = _run(
        'import mitsuba as mi\nmi.set_variant("llvm_ad_rgb")\nimport progressive\n'
        + textwrap.dedent(_PLUGIN_EXAMPLE),
        llvm_path=_OLD_LLVM[-1],
    )
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("progressive.errors.LibLLVMUnusable: variant 'llvm_ad_rgb'")
    assert "DRJIT_LIBLLVM_PATH" in last and "LLVM ERROR" not in proc.stderr.replace(
        '("LLVM ERROR: Cannot select: fminimum")', ""
    )


@needs_old
@needs_bundled
def test_progressive_first_fixes_an_old_libllvm():
    proc = _run(
        'import progressive\nimport mitsuba as mi\nmi.set_variant("llvm_ad_rgb")\n'
        "progressive.register()\n" + textwrap.dedent(_PLUGIN_EXAMPLE),
        llvm_path=_OLD_LLVM[-1],
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout.split()[3]) >= 16


@needs_old
def test_auto_variant_after_a_bare_mitsuba_import_falls_back_with_the_reason():
    proc = _run(
        """
        import warnings
        import mitsuba as mi
        import progressive
        from progressive.mitsuba import default_scene_dict
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = progressive.render(default_scene_dict(), max_spp=4, progress=False)
        print(mi.variant(), result.spp)
        print([str(w.message) for w in caught])
    """,
        llvm_path=_OLD_LLVM[-1],
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    first, warned = proc.stdout.splitlines()[:2]
    assert first == "scalar_rgb 4"
    assert "Dr.Jit was imported with" in warned and "LLVM 1" in warned


@pytest.mark.slow
def test_a_wheel_ships_the_startup_hook(tmp_path):
    # The editable install of this checkout is tested above (the hook ran in a fresh
    # interpreter); a wheel must carry the .pth at its root, beside the module it imports.
    import shutil
    import zipfile

    root = Path(__file__).resolve().parent.parent
    src = tmp_path / "src"  # a copy, so the build leaves nothing in the checkout
    shutil.copytree(
        root,
        src,
        ignore=shutil.ignore_patterns(
            ".venv", ".git", "build", "*.egg-info", "cache", "__pycache__", "out"
        ),
    )
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    if proc.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {proc.stderr.strip().splitlines()[-1:]}")
    wheel = next(tmp_path.glob("*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "progressive_libllvm.pth" in names and "_progressive_libllvm.py" in names
    pth = zipfile.ZipFile(wheel).read("progressive_libllvm.pth").decode()
    assert pth.strip() == "import _progressive_libllvm"


def test_import_progressive_replaces_an_old_value_but_the_hook_does_not(tmp_path):
    assert startup.llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1") == 15
    assert (
        startup.llvm_major("libLLVM-14.0.6.so.1") == 14
        and startup.llvm_major("libLLVM.so.23.1") == 23
    )
    assert startup.llvm_major("libLTO.so.23") is None
    old = tmp_path / "libLLVM-15.so.1"
    old.write_bytes(b"")
    code = (
        "import os; print(os.environ['DRJIT_LIBLLVM_PATH']); import progressive; "
        "print(os.environ['DRJIT_LIBLLVM_PATH'])"
    )
    lines = _run(code, llvm_path=str(old)).stdout.split()
    assert lines[0] == str(old)  # the start-up hook keeps a value the user set
    assert lines[1] == (str(_BUNDLED) if _BUNDLED else str(old))
