"""The built extension zip installs, enables, imports a clip, disables and uninstalls.

Runs Blender's own extension tool (``blender_ext.py`` from the bpy package) to validate
the manifest and build the zip exactly as ``make package`` does, then installs it in a
separate process with its own throw-away user directory (the test session already has
the extension enabled under another module name).
"""

import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
from conftest import REPO, SAMPLES


def _blender_ext():
    import bpy  # noqa: F401  (only to locate the bundled CLI)

    # bpy/__init__.py lives in <site-packages>/bpy/<ver>/scripts/modules/bpy/
    scripts = Path(bpy.__file__).resolve().parents[2]
    hits = sorted(scripts.glob("addons_core/bl_pkg/cli/blender_ext.py"))
    assert hits, "blender_ext.py not found in the bpy package"
    return hits[0]


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    cli = _blender_ext()
    v = subprocess.run([sys.executable, str(cli), "validate", str(REPO)], capture_output=True, text=True)
    assert v.returncode == 0, v.stdout + v.stderr
    b = subprocess.run([sys.executable, str(cli), "build", "--source-dir", str(REPO), "--output-dir", str(out)],
                       capture_output=True, text=True)
    assert b.returncode == 0, b.stdout + b.stderr
    zips = list(out.glob("painanim-*.zip"))
    assert len(zips) == 1
    v = subprocess.run([sys.executable, str(cli), "validate", str(zips[0])], capture_output=True, text=True)
    assert v.returncode == 0, v.stdout + v.stderr
    return zips[0]


def test_zip_contents(built_zip):
    names = set(zipfile.ZipFile(built_zip).namelist())
    assert {"blender_manifest.toml", "__init__.py", "operators/scene.py", "painanim/bvh.py",
            "panels/sidebar.py", "sample_bvh/walk_cmu_131_01.bvh", "presets/painanim/stoic.py"} <= names
    leaked = [n for n in names if n.startswith(("tests/", ".ci/", ".venv", "dist/", "out/", "tools/", ".git"))
              or "__pycache__" in n]
    assert leaked == []


SCRIPT = textwrap.dedent("""
    import json, os, sys
    import bpy, addon_utils
    zip_path, clip, result_path = sys.argv[1:4]
    res = {}
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    mod = "bl_ext.user_default.painanim"
    res["enabled"] = mod in bpy.context.preferences.addons
    repo_dir = bpy.utils.user_resource("EXTENSIONS", path="user_default")
    res["installed_dir"] = os.path.isdir(os.path.join(repo_dir, "painanim"))
    r = bpy.ops.painanim.import_bvh(filepath=clip)
    res["import"] = sorted(r)
    ob = bpy.context.view_layer.objects.active
    res["bones"] = len(ob.data.bones) if ob is not None and ob.type == "ARMATURE" else 0
    addon_utils.disable(mod, default_set=True)
    res["disabled"] = mod not in bpy.context.preferences.addons and not hasattr(bpy.types, "PAINANIM_OT_import_bvh")
    repos = bpy.context.preferences.extensions.repos
    idx = [i for i, rp in enumerate(repos) if rp.module == "user_default"][0]
    bpy.ops.extensions.package_uninstall(repo_index=idx, pkg_id="painanim")
    res["uninstalled"] = not os.path.exists(os.path.join(repo_dir, "painanim"))
    with open(result_path, "w") as fh:
        json.dump(res, fh)
    sys.stdout.flush()
    os._exit(0)
""")


def test_zip_installs_enables_imports_uninstalls(built_zip, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    result = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(built_zip), str(SAMPLES / "walk_cmu_131_01.bvh"),
                           str(result)], env=env, capture_output=True, text=True, timeout=300)
    assert result.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    res = json.loads(result.read_text())
    assert res == {"enabled": True, "installed_dir": True, "import": ["FINISHED"], "bones": 31,
                   "disabled": True, "uninstalled": True}, res
