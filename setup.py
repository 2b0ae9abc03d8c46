"""Ships ``progressive_libllvm.pth`` into site-packages (the rest is in pyproject.toml).

The .pth runs ``_progressive_libllvm`` at interpreter start, which points Dr.Jit at the
environment's libLLVM >= 16 before any ``import mitsuba`` (see that module). A .pth file must sit
at the top of site-packages, which pyproject.toml alone cannot express: this build step copies it
into the build tree of wheels and of editable installs alike.
"""

import os

from setuptools import setup
from setuptools.command.build_py import build_py

_PTH = "progressive_libllvm.pth"


class BuildPyWithPth(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            # editable_wheel points `install` at the unpacked wheel's root; build_lib is
            # discarded there, so the .pth goes straight into the wheel.
            target = self.get_finalized_command("install").install_lib
        else:
            target = self.build_lib
        self.copy_file(_PTH, os.path.join(target, _PTH), preserve_mode=0)


setup(cmdclass={"build_py": BuildPyWithPth})
