"""Ship the YAML a user's first run needs (specs/, primitives/) inside the wheel.

The canonical files stay at the top of the repository, where users read and edit them; a
wheel carries copies under maple_cli/data/, where `maple_cli.spec.loader.shipped_dir` looks
first. An editable install reads the checkout's folders directly. Everything else about the
package is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithData(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the checkout's folders
        for name in ("specs", "primitives"):
            target = Path(self.build_lib, "maple_cli", "data", name)
            shutil.rmtree(target, ignore_errors=True)  # no stale file from an earlier build
            shutil.copytree(name, target)


setup(cmdclass={"build_py": BuildPyWithData})
