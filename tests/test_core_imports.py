"""The numpy core, painanim/, never imports bpy, mathutils or bmesh.

Two independent checks: the source of every .py under painanim/ (import lines, any
``import_module("bpy")`` / ``__import__("bpy")`` strings, and the parsed syntax tree),
and a real import of every module of the package in a fresh interpreter whose import
system refuses the three Blender modules.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CORE = REPO / "painanim"
BLENDER_MODULES = ("bpy", "mathutils", "bmesh")
_NAMES = "|".join(BLENDER_MODULES)

# Line-based, so it also sees imports inside strings fed to exec and code ast would skip.
IMPORT_LINE = re.compile(rf"^\s*import\s+(?:[\w.]+\s*(?:as\s+\w+\s*)?,\s*)*(?:{_NAMES})\b", re.M)
FROM_LINE = re.compile(rf"^\s*from\s+(?:{_NAMES})(?:\.[\w.]+)?\s+import\b", re.M)
DYNAMIC = re.compile(rf"""(?:import_module|__import__|find_spec)\s*\(\s*[rbuf]?['"](?:{_NAMES})(?:\.[\w.]*)?['"]""")
SEMICOLON = re.compile(rf";\s*(?:import\s+(?:{_NAMES})\b|from\s+(?:{_NAMES})\b)")


def core_files():
    files = sorted(CORE.rglob("*.py"))
    assert len(files) >= 6, f"expected the core modules under {CORE}"
    return files


def blender_imports_in_source(text):
    """Every offending import found in ``text`` (regex lines and syntax tree)."""
    found = []
    for rx in (IMPORT_LINE, FROM_LINE, DYNAMIC, SEMICOLON):
        found += [m.group(0).strip() for m in rx.finditer(text)]
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split(".")[0] in BLENDER_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in BLENDER_MODULES:
                found.append(f"from {node.module}")
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            arg = node.args[0].value
            if name in ("import_module", "__import__") and isinstance(arg, str) \
                    and arg.split(".")[0] in BLENDER_MODULES:
                found.append(f"{name}({arg!r})")
    return found


def test_the_detector_finds_every_spelling():
    bad = [
        "import bpy",
        "def f():\n    import bpy.types as T",
        "import os, mathutils",
        "import numpy as np, bmesh",
        "from bpy.props import FloatProperty",
        "from mathutils import Vector",
        "from bmesh import ops",
        "x = importlib.import_module('bpy')",
        'x = importlib.import_module("mathutils.geometry")',
        "m = __import__('bmesh')",
        "import os; import bpy",
        "if True:\n    from bpy import context",
    ]
    for src in bad:
        assert blender_imports_in_source(src), src
    good = [
        "import numpy as np",
        "from . import quat",
        "from .bpy_free import x",
        "import bpyx",
        "from mathutils_compat import y",
        "# never import bpy here",  # a comment is not an import
        "s = 'uses bpy at the boundary only'",
        "importlib.import_module('numpy')",
    ]
    for src in good:
        assert not blender_imports_in_source(src), src


def test_no_core_file_imports_blender():
    offenders = {}
    for f in core_files():
        hits = blender_imports_in_source(f.read_text(encoding="utf-8"))
        if hits:
            offenders[str(f.relative_to(REPO))] = hits
    assert offenders == {}


_CHILD = r"""
import importlib, json, pkgutil, sys
BLOCKED = {"bpy", "mathutils", "bmesh"}

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"painanim core tried to import {name}")
        return None

sys.meta_path.insert(0, Refuse())
sys.path.insert(0, sys.argv[1])
import painanim
names = ["painanim"] + sorted(m.name for m in pkgutil.walk_packages(painanim.__path__, "painanim."))
failed = {}
for n in names:
    try:
        importlib.import_module(n)
    except Exception as e:  # report every module, not just the first
        failed[n] = f"{type(e).__name__}: {e}"
print(json.dumps({"names": names, "failed": failed, "file": painanim.__file__,
                  "blender_loaded": sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)}))
"""


def test_every_core_module_imports_without_blender():
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(REPO)], capture_output=True, text=True,
                          timeout=120, cwd=str(REPO))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve() == (CORE / "__init__.py").resolve()
    assert out["failed"] == {}
    assert out["blender_loaded"] == []
    # Every .py file of the package was imported (subpackages included).
    expected = set()
    for f in core_files():
        rel = f.relative_to(REPO).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        expected.add(".".join(parts))
    assert expected <= set(out["names"]), expected - set(out["names"])
    for core in ("painanim.quat", "painanim.motion", "painanim.bvh", "painanim.space", "painanim.resample"):
        assert core in out["names"]


def test_the_import_guard_really_refuses_blender_modules():
    # Without this the guarded import above could pass on a machine with bpy installed
    # for the wrong reason; make the guard prove itself on a module that imports bpy.
    probe = "try:\n    import mathutils\nexcept ImportError as e:\n    print('REFUSED', e)\n"
    code = _CHILD.replace("import painanim\n", "import painanim\n" + probe, 1)
    proc = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "REFUSED painanim core tried to import mathutils" in proc.stdout
