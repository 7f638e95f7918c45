"""The experiment spec: its schema, the YAML reader and the loader.

`SpecError` and `Mark` are importable from here (`from maple_cli.spec import SpecError`);
the submodules are imported on demand so that importing this package stays cheap.
"""

from maple_cli.spec.errors import Mark, SpecError

__all__ = ["Mark", "SpecError"]
