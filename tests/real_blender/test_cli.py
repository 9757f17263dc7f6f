"""The batch command for real: ``blender -c painanim bake ...`` as a TD runs it.

pytest runs inside Blender, and every case starts the same Blender binary
(``bpy.app.binary_path``, same HOME, so the same installed extension) as a child
process.  Success: exit 0, the .blend written holds an armature with PainAnim's NLA
tracks (checked by opening it in another ``blender -b``), the JSON report parses.
Bad input: a non-zero exit, no traceback, and a one-line reason naming the culprit.
"""

import json
import os
import subprocess

import pytest
from conftest import SAMPLES

WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"
# Lines Blender itself may print on any start; not part of our command's output.
NOISE = ("Blender ", "Read prefs", "Color management", "Warning: ", "WARNING Could not get a list")


def _blender(bpy):
    return bpy.app.binary_path


def run_cli(bpy, *args, timeout=600):
    proc = subprocess.run([_blender(bpy), "-c", "painanim", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))
    print(f"$ blender -c painanim {' '.join(map(str, args))}\n-> {proc.returncode}\n"
          f"stdout: {proc.stdout[-2000:]}\nstderr: {proc.stderr[-2000:]}")
    return proc


def _lines(text):
    return [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith(NOISE)]


def _inspect_blend(bpy, path):
    code = (
        "import bpy, json\n"
        "out = [{'name': o.name, 'tracks': [t.name for t in o.animation_data.nla_tracks]"
        " if o.animation_data else []} for o in bpy.data.objects if o.type == 'ARMATURE']\n"
        "print('INSPECT ' + json.dumps(out))\n"
    )
    proc = subprocess.run([_blender(bpy), "-b", str(path), "--python-exit-code", "1", "--python-expr", code],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("INSPECT "))
    return json.loads(line[len("INSPECT "):])


def test_help_lists_bake(bpy):
    proc = run_cli(bpy, "--help")
    assert proc.returncode == 0, proc.stderr
    assert "bake" in proc.stdout


def test_bake_writes_blend_and_report(bpy, tmp_path):
    out, rep = tmp_path / "out.blend", tmp_path / "report.json"
    proc = run_cli(bpy, "bake", "--walk", WALK, "--reaction", REACTION, "--out", out, "--report", rep)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr + proc.stdout
    assert out.is_file() and out.stat().st_size > 10_000
    report = json.loads(rep.read_text())
    assert isinstance(report, dict) and report, report
    arms = _inspect_blend(bpy, out)
    tracks = [t for a in arms for t in a["tracks"] if t.startswith("PainAnim: ")]
    assert tracks, f"no PainAnim tracks in {out}: {arms}"
    print(f"report keys: {sorted(report)}; tracks: {tracks}")


def _bad_cases(tmp):
    garbage = tmp / "garbage.bvh"
    garbage.write_text("this is not a BVH file\n")
    missing = tmp / "missing_walk.bvh"
    out = tmp / "never.blend"
    return {
        "missing walk file": (["bake", "--walk", missing, "--reaction", REACTION, "--out", out], missing.name),
        "reaction not a BVH": (["bake", "--walk", WALK, "--reaction", garbage, "--out", out], garbage.name),
        "no --out": (["bake", "--walk", WALK, "--reaction", REACTION], "--out"),
        "unknown command": (["frobnicate"], "frobnicate"),
    }


@pytest.mark.parametrize("case", ["missing walk file", "reaction not a BVH", "no --out", "unknown command"])
def test_bad_input_fails_with_one_line_reason(bpy, tmp_path, case):
    args, culprit = _bad_cases(tmp_path)[case]
    proc = run_cli(bpy, *args)
    assert proc.returncode != 0, f"{case}: exit 0"
    both = proc.stdout + proc.stderr
    assert "Traceback" not in both, f"{case}: a traceback instead of a reason:\n{both[-3000:]}"
    err = _lines(proc.stderr)
    assert err, f"{case}: nothing on stderr"
    reason = err[-1]
    assert culprit in reason, f"{case}: the reason {reason!r} does not name {culprit!r}"
    # argparse may print its usage (a "usage:" line and indented continuations) before the reason.
    extra = [ln for ln in err[:-1] if not (ln.lower().startswith("usage:") or ln.startswith(" "))]
    assert extra == [], f"{case}: more than a one-line reason on stderr: {err}"
    assert not (tmp_path / "never.blend").exists()


def test_a_directory_of_walks_on_worker_processes(bpy, tmp_path):
    import shutil

    walks = tmp_path / "walks"
    walks.mkdir()
    for name in ("a_walk.bvh", "b_walk.bvh"):
        shutil.copy(WALK, walks / name)
    out = tmp_path / "out"
    proc = run_cli(bpy, "bake", "--walk", walks, "--reaction", REACTION, "--out", out,
                   "--report", tmp_path / "all.json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    for stem in ("a_walk", "b_walk"):
        arms = _inspect_blend(bpy, out / f"{stem}.blend")
        assert any("PainAnim: hurt_loop" in a["tracks"] for a in arms), arms
    reports = json.loads((tmp_path / "all.json").read_text())
    assert set(reports) == {"a_walk.bvh", "b_walk.bvh"} and all("stages" in r for r in reports.values())


def _egl_loads():
    import ctypes

    try:
        ctypes.CDLL("libEGL.so.1")
    except OSError:
        return False
    return True


def test_contact_sheet_renders_or_names_the_missing_egl(bpy, tmp_path):
    """With EGL the sheet is rendered (the mannequin's skin and body tones in it); without
    (the sid root as setup.sh builds it has no libegl1) one line names the package and
    nothing is written, where Blender used to abort (rc 134) after saving the .blend."""
    out, sheet = tmp_path / "o.blend", tmp_path / "sheet.png"
    proc = run_cli(bpy, "bake", "--walk", WALK, "--reaction", REACTION, "--out", out, "--contact-sheet", sheet)
    assert "Traceback" not in proc.stdout + proc.stderr
    if not _egl_loads():
        assert proc.returncode == 2, proc.stderr[-3000:]
        err = _lines(proc.stderr)
        assert len(err) == 1 and "libEGL.so.1 cannot be loaded" in err[0] and "libegl1" in err[0], err
        assert not out.exists() and not sheet.exists()
        assert "Baked" not in proc.stdout
        return
    assert proc.returncode == 0, proc.stderr[-3000:]
    import numpy as np

    img = bpy.data.images.load(str(sheet))
    px = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    rgb = px.reshape(-1, 4)[:, :3]
    skin, cloth = np.mean(rgb[:, 0] > rgb[:, 2] + 0.12), np.mean(rgb[:, 2] > rgb[:, 0] + 0.04)
    assert skin > 0.001 and cloth > 0.01, (skin, cloth)


def _bake_onto_saved_rigify(bpy, tmp_path, make_rig: str, armature: str, timeout: int):
    """Save a Rigify rig made by ``make_rig`` (Python run in a ``blender -b`` with Rigify
    enabled, after the human meta-rig is added) and bake both sample clips ``--onto`` it;
    returns the bake's process and report after checking it left PainAnim tracks on
    ``armature`` without a traceback."""
    rig = tmp_path / "rig.blend"
    code = (
        "import bpy, addon_utils\n"
        "addon_utils.enable('rigify', default_set=True)\n"
        "bpy.ops.wm.read_homefile(use_empty=True)\n"
        "bpy.ops.object.armature_human_metarig_add()\n"
        f"{make_rig}"
        f"bpy.ops.wm.save_as_mainfile(filepath={str(rig)!r})\n"
    )
    proc = subprocess.run([_blender(bpy), "-b", "--python-exit-code", "1", "--python-expr", code],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))
    assert proc.returncode == 0 and rig.is_file(), proc.stderr[-3000:]
    out, rep = tmp_path / "out.blend", tmp_path / "report.json"
    proc = run_cli(bpy, "bake", "--walk", WALK, "--reaction", REACTION, "--onto", rig, "--armature", armature,
                   "--out", out, "--report", rep)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr + proc.stdout
    arms = {a["name"]: a["tracks"] for a in _inspect_blend(bpy, out)}
    assert any(t.startswith("PainAnim: ") for t in arms.get(armature, [])), arms
    return proc, json.loads(rep.read_text())


def test_bake_onto_a_saved_rigify_meta_rig(bpy, tmp_path):
    """A TD's own character: Rigify's human meta-rig saved in a .blend, both clips
    retargeted onto it by bone roles."""
    _, report = _bake_onto_saved_rigify(bpy, tmp_path, "", "metarig", timeout=300)
    assert report["bone_length_error"] < 1e-4, report["bone_length_error"]


def test_bake_onto_a_saved_generated_rigify_rig(bpy, tmp_path):
    """A production character: the control rig Rigify generates from its human meta-rig,
    saved in a .blend; the batch keys its FK controls (the deforming DEF- bones follow)."""
    proc, _ = _bake_onto_saved_rigify(bpy, tmp_path, "bpy.ops.pose.rigify_generate()\n", "rig", timeout=600)
    assert "generated Rigify rig" in proc.stdout, proc.stdout[-2000:]
