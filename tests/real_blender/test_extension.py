"""The installed extension zip in real Blender 5.2: what it registers, and a clean unregister.

Checks: the process is the real binary with Debian's numpy 2; the zip installed by
``blender --command extension install-file`` is the one built from this checkout (its
manifest id and version) and is enabled; its operators and the "Pain" sidebar panel are
registered; disabling removes every class, operator and menu entry and enabling brings
back exactly the same, over several cycles, with errors raised rather than printed.
"""

import os
import sys
import tomllib
from pathlib import Path

from conftest import MODULE, operator_exists, require_operator

OPERATORS = ("painanim.import_bvh", "painanim.load_samples", "painanim.bake_pain", "painanim.clear_pain")


def _painanim_classes(bpy):
    return sorted(n for n in dir(bpy.types) if n.startswith("PAINANIM_"))


def _import_menu_entries(bpy):
    return [f for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
            if getattr(f, "__module__", "").startswith(MODULE)]


def _raise(exc):
    raise exc


def test_real_blender_with_numpy_2(bpy):
    import numpy

    assert os.path.basename(bpy.app.binary_path).startswith("blender")
    assert sys.version_info[:2] >= (3, 13), sys.version
    assert int(numpy.__version__.split(".")[0]) >= 2, numpy.__version__
    print(f"Blender {bpy.app.version_string}, Python {sys.version.split()[0]}, numpy {numpy.__version__}")


def test_installed_zip_is_this_checkout(bpy, ext):
    root = Path(ext.__file__).parent
    assert root.parent.name == "user_default", root
    manifest = tomllib.loads((root / "blender_manifest.toml").read_text())
    assert manifest["id"] == "painanim"
    expected = os.environ.get("PAINANIM_EXPECT_VERSION")
    assert expected, "run.sh passes the checkout's manifest version in PAINANIM_EXPECT_VERSION"
    assert manifest["version"] == expected
    # Development folders are not shipped in the zip.
    for unwanted in ("tests", "tools", ".venv", ".git", "Makefile"):
        assert not (root / unwanted).exists(), f"{unwanted} shipped in the extension zip"
    assert (root / "sample_bvh").is_dir(), "the sample clips must ship with the extension"


def test_operators_and_panel_registered(bpy, ext):
    for op in OPERATORS:
        require_operator(bpy, op)
    pt = bpy.types.PAINANIM_PT_main
    assert (pt.bl_space_type, pt.bl_region_type, pt.bl_category) == ("VIEW_3D", "UI", "Pain")
    assert len(_import_menu_entries(bpy)) == 1, "File > Import must list PainAnim exactly once"


def test_core_has_no_blender_imports(core):
    # The shipped core is the numpy-only package: importing it pulled in nothing of Blender's
    # beyond what the extension itself needs, and its modules never reference bpy.
    for name, mod in list(sys.modules.items()):
        if name.startswith(core.__name__ + ".") or name == core.__name__:
            src = Path(mod.__file__).read_text()
            for banned in ("import bpy", "import mathutils", "import bmesh", "from bpy", "from mathutils"):
                assert banned not in src, f"{name} contains {banned!r}"


def test_unregister_and_register_cleanly(bpy, ext):
    import addon_utils

    registered = _painanim_classes(bpy)
    assert "PAINANIM_PT_main" in registered and "PAINANIM_OT_import_bvh" in registered
    ops_before = [op for op in OPERATORS if operator_exists(bpy, op)]
    for _ in range(3):
        addon_utils.disable(MODULE, default_set=True, handle_error=_raise)
        assert MODULE not in bpy.context.preferences.addons
        assert _painanim_classes(bpy) == [], "classes left registered after disable"
        assert [op for op in OPERATORS if operator_exists(bpy, op)] == []
        assert _import_menu_entries(bpy) == [], "File > Import entry left after disable"
        addon_utils.enable(MODULE, default_set=True, handle_error=_raise)
        assert MODULE in bpy.context.preferences.addons
        assert _painanim_classes(bpy) == registered
        assert [op for op in OPERATORS if operator_exists(bpy, op)] == ops_before
        assert len(_import_menu_entries(bpy)) == 1
    # Still usable after the cycles.
    require_operator(bpy, "painanim.import_bvh")
