"""Every module of the package imports on its own: imports run one way, with no cycle that
only works when another module happened to be imported first."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import importlib, pkgutil, sys
import maple_cli
names = sorted(
    m.name for m in pkgutil.walk_packages(maple_cli.__path__, "maple_cli.")
    if not m.name.endswith("__main__")
)
failed = []
for name in names:
    # forget every maple_cli module (third-party ones stay loaded: that is only speed)
    for key in [k for k in sys.modules if k == "maple_cli" or k.startswith("maple_cli.")]:
        del sys.modules[key]
    try:
        importlib.import_module(name)
    except Exception as e:
        failed.append(f"{name}: {type(e).__name__}: {e}")
print(len(names))
print("\\n".join(failed))
"""


def test_every_module_imports_alone() -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=240, check=True
    ).stdout.splitlines()
    assert int(out[0]) > 40  # the walk found the package's modules
    assert [line for line in out[1:] if line] == []
