"""Every module imports on its own, first, in a fresh set of orbitscan modules.

The import graph's check (test_layers.py) reads each module's own imports; it cannot see a cycle
that runs through a package's ``__init__`` (importing ``a.b.c`` runs ``a.b``'s ``__init__``
first, which may import the module that asked). One such cycle made
``tests/core/planning/test_marker_layout.py`` fail to import when run alone, while the whole
suite, which imported the package another way first, passed. Here each module is imported with
no orbitscan module loaded before it (third-party modules stay loaded: they are not ours).
"""

from __future__ import annotations

import json
import subprocess
import sys

_SCRIPT = """
import importlib, json, pkgutil, sys
import orbitscan
names = sorted(
    m.name
    for m in pkgutil.walk_packages(orbitscan.__path__, "orbitscan.")
    if not m.name.endswith("__main__")
)
bad = {}
for name in names:
    for k in [k for k in sys.modules if k == "orbitscan" or k.startswith("orbitscan.")]:
        del sys.modules[k]
    try:
        importlib.import_module(name)
    except Exception as e:  # noqa: BLE001 - every failure is the finding
        bad[name] = f"{type(e).__name__}: {e}"
print(json.dumps({"modules": len(names), "failed": bad}))
"""


def test_every_module_imports_first_on_its_own():
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT], capture_output=True, text=True, timeout=900, check=True
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["modules"] > 200, "the walk found the package's modules"
    assert not result["failed"], "modules that fail imported first:\n" + "\n".join(
        f"{k}: {v}" for k, v in result["failed"].items()
    )
