"""``--preview`` and ``--contact-sheet``: the mannequin on screen, and a missing EGL found
before anything is baked.

The failing EGL here is a real configuration of GLVND, the EGL loader Blender's renders
go through: ``__EGL_VENDOR_LIBRARY_DIRS`` naming an empty folder leaves it without a
driver, and a render then aborts the process (checked below, as a control).  The check
is also run as the machine is, where it must pass and the render must work.
"""

import os
import subprocess
import sys

from conftest import REPO, SAMPLES
from test_mannequin import _tones

WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"
BATCH = REPO / "tools" / "painanim_batch.py"


def _no_driver_env(tmp_path):
    empty = tmp_path / "no_egl_vendors"
    empty.mkdir()
    return dict(os.environ, __EGL_VENDOR_LIBRARY_DIRS=str(empty))


def test_contact_sheet_of_a_bake_shows_the_mannequin(bl, tmp_path):
    bpy = bl.bpy
    assert bl.sub("operators.preview").headless_render_problem() is None    # this machine, as it is
    out, sheet = tmp_path / "o.blend", tmp_path / "sheet.png"
    code = bl.sub("operators.cli").cli_main(["bake", "--walk", str(WALK), "--reaction", str(REACTION),
                                            "--out", str(out), "--contact-sheet", str(sheet)])
    assert code == 0 and out.is_file() and sheet.is_file()
    img = bpy.data.images.load(str(sheet))
    size = tuple(img.size)
    bpy.data.images.remove(img)
    assert size == (4 * 480, 3 * 270)                       # 12 tiles: 2 per body stage
    skin, cloth = _tones(bpy, sheet)
    assert skin > 0.001 and cloth > 0.01, (skin, cloth)
    # Nothing of the preview stays in the scene (the .blend was saved before it).
    assert not [o.name for o in bpy.data.objects if o.get("painanim_preview") or o.get("painanim_mannequin")]


def test_a_missing_egl_driver_fails_before_the_bake(tmp_path):
    out, sheet, movie = tmp_path / "o.blend", tmp_path / "s.png", tmp_path / "m.mp4"
    proc = subprocess.run([sys.executable, str(BATCH), "bake", "--walk", str(WALK), "--reaction", str(REACTION),
                           "--out", str(out), "--contact-sheet", str(sheet), "--preview", str(movie)],
                          capture_output=True, text=True, timeout=300, env=_no_driver_env(tmp_path))
    err = [ln for ln in proc.stderr.splitlines() if ln.startswith("painanim:")]
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(err) == 1, proc.stderr[-2000:]
    assert err[0].startswith("painanim: error: --preview and --contact-sheet: ")
    assert "libegl-mesa0" in err[0] and "EGL driver" in err[0]
    assert "Traceback" not in proc.stderr
    assert "Imported" not in proc.stdout and "Baked" not in proc.stdout     # nothing read, nothing baked
    assert list(tmp_path.iterdir()) == [tmp_path / "no_egl_vendors"]        # nothing written


def test_without_the_check_that_setting_aborts_a_render(tmp_path):
    """The control: the same GLVND setting really kills a Workbench render."""
    code = ("import bpy, os\n"
            "s = bpy.context.scene\n"
            "s.render.engine = 'BLENDER_WORKBENCH'\n"
            "s.render.resolution_x, s.render.resolution_y = 32, 18\n"
            f"s.render.filepath = {str(tmp_path / 'r.png')!r}\n"
            "bpy.ops.render.render(write_still=True)\n"
            "print('RENDERED')\n"
            "os._exit(0)\n")
    env = _no_driver_env(tmp_path)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode != 0 and "RENDERED" not in proc.stdout, proc.stdout[-1000:]
    ok = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                        env=dict(os.environ))
    assert ok.returncode == 0 and "RENDERED" in ok.stdout, ok.stderr[-2000:]


def test_a_missing_egl_loader_names_its_package(bl):
    problem = bl.sub("operators.preview").headless_render_problem("libEGL-not-installed.so.1")
    assert problem is not None and "\n" not in problem
    assert "libEGL-not-installed.so.1 cannot be loaded" in problem and "apt install libegl1" in problem


def test_mannequin_option_saves_the_body_in_the_blend(bl, tmp_path):
    bpy = bl.bpy
    out = tmp_path / "o.blend"
    code = bl.sub("operators.cli").cli_main(["bake", "--walk", str(WALK), "--reaction", str(REACTION),
                                            "--out", str(out), "--mannequin"])
    assert code == 0
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    arm = bpy.data.objects["PainAnim"]
    body = bl.sub("operators.mannequin").find(arm)
    assert body is not None and body.modifiers["Armature"].object == arm
    assert len(body.vertex_groups) >= 19 and len(body.data.materials) == 3
