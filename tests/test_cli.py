"""The batch command (``painanim bake``), through the same function ``blender -c painanim``
calls, in process and as ``python tools/painanim_batch.py`` in a subprocess."""

import json
import os
import shutil
import subprocess
import sys

import pytest
from conftest import REPO, SAMPLES, mocap

WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"


def _cli(bl):
    return bl.sub("operators.cli").cli_main


@pytest.mark.parametrize("settings, message", [
    ({"hand": "right", "color": "red"}, "unknown setting 'color'"),
    ({"theta_lower": 0.1, "theta_upper": 0.3}, "setting 'theta_upper'"),
    ({"hand": "both"}, "setting 'hand'"),
    ({"loop_range": [5, 3]}, "setting 'loop_range'"),
    ("not json {", "not valid JSON"),
])
def test_bad_settings_fail_with_their_message(bl, tmp_path, capfd, settings, message):
    path = tmp_path / "s.json"
    path.write_text(settings if isinstance(settings, str) else json.dumps(settings))
    code = _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--settings", str(path),
                     "--out", str(tmp_path / "o.blend")])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o.blend").exists()


@pytest.mark.parametrize("argv, message", [
    (["bake", "--walk", "nope.bvh", "--reaction", str(REACTION), "--out", "x.blend"], "--walk: no such file"),
    (["bake", "--walk", str(WALK), "--reaction", "nope.bvh", "--out", "x.blend"], "--reaction: no such file"),
    (["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", "x.blend", "--armature", "A"],
     "--armature needs --onto"),
    (["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", "x.blend", "--event", "-1"],
     "--event: '-1' is neither 'auto' nor an event number"),
    (["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", "x.blend", "--event", "first"],
     "--event: 'first' is neither"),
])
def test_bad_arguments(bl, capfd, argv, message):
    assert _cli(bl)(argv) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_malformed_bvh_is_a_one_line_error(bl, tmp_path, capfd):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    code = _cli(bl)(["bake", "--walk", str(bad), "--reaction", str(REACTION), "--out", str(tmp_path / "o.blend")])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and "bad.bvh, line" in err[-1] and err[-1].startswith("painanim: error:")


def test_bake_writes_blend_and_report(bl, tmp_path):
    bpy = bl.bpy
    settings = tmp_path / "s.json"
    settings.write_text(json.dumps({"hand": "left", "seed": 4, "stationary_seconds": 2.0}))
    out, rep = tmp_path / "out.blend", tmp_path / "r.json"
    code = _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--settings", str(settings),
                     "--out", str(out), "--report", str(rep)])
    assert code == 0 and out.exists()
    report = json.loads(rep.read_text())
    assert report["hand"] == "left" and report["settings"]["seed"] == 4
    bpy.ops.wm.open_mainfile(filepath=str(out))
    ob = bpy.data.objects["PainAnim"]
    names = {t.name for t in ob.animation_data.nla_tracks}
    assert {"PainAnim: approach", "PainAnim: hurt_loop", "PainAnim: return", "PainAnim: hand"} <= names
    loop = next(s for s in report["stages"] if s[0] == "hurt_loop")
    assert loop[2] - loop[1] + 1 == 60          # 2 s at 30 fps, as the settings asked


def test_bake_onto_a_users_file(bl, tmp_path):
    bpy = bl.bpy
    # A user's file: an armature with its own action and NLA track, and another object.
    bpy.ops.painanim.import_bvh(filepath=str(mocap("bandai/bandai_d2_walk_normal.bvh")), action_name="theirs")
    rig = bpy.context.view_layer.objects.active
    rig.name = "Hero"
    t = rig.animation_data.nla_tracks.new()
    t.name = "Their track"
    t.strips.new("theirs", 1, bpy.data.actions["theirs"])
    bpy.ops.object.empty_add()
    src = tmp_path / "rig.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    out = tmp_path / "baked.blend"
    assert _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--onto", str(src),
                     "--armature", "Hero", "--out", str(out)]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(out))
    hero = bpy.data.objects["Hero"]
    tracks = [tr.name for tr in hero.animation_data.nla_tracks]
    assert tracks[0] == "Their track" and "PainAnim: hurt_loop" in tracks
    assert "Empty" in bpy.data.objects and "theirs" in bpy.data.actions
    assert len(hero.data.bones) == 22


def test_onto_needs_the_armature_named_when_several(bl, tmp_path, capfd):
    bpy = bl.bpy
    for _ in range(2):
        bpy.ops.painanim.import_bvh(filepath=str(WALK))
    src = tmp_path / "two.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    code = _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--onto", str(src),
                     "--out", str(tmp_path / "o.blend")])
    assert code == 2 and "has 2 armatures" in capfd.readouterr().err


def test_directory_of_walks_in_worker_processes(tmp_path):
    walks = tmp_path / "walks"
    walks.mkdir()
    shutil.copy(WALK, walks / "a_cmu.bvh")
    shutil.copy(mocap("bandai/bandai_d2_walk_normal.bvh"), walks / "b_bandai.bvh")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "painanim_batch.py"), "bake", "--walk", str(walks),
                           "--reaction", str(REACTION), "--out", str(out), "--report", str(tmp_path / "all.json")],
                          capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user")))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "a_cmu.blend").exists() and (out / "b_bandai.blend").exists()
    reports = json.loads((tmp_path / "all.json").read_text())
    assert set(reports) == {"a_cmu.bvh", "b_bandai.bvh"} and all("stages" in r for r in reports.values())
    assert "on 2 processes" in proc.stdout or f"on {os.cpu_count()} processes" in proc.stdout


def test_script_exit_code_and_one_line_reason(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "painanim_batch.py"), "bake", "--walk", str(WALK),
                           "--reaction", str(tmp_path / "missing.bvh"), "--out", str(tmp_path / "o.blend")],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user")))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("painanim: error: --reaction: no such file")


def test_event_picks_the_reaction_and_the_report_lists_them(bl, tmp_path, capfd):
    out, rep = tmp_path / "out.blend", tmp_path / "r.json"
    args = ["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", str(out), "--report", str(rep)]
    assert _cli(bl)(args) == 0
    auto = json.loads(rep.read_text())
    events = auto["events"]
    chosen = events.index(auto["event"])
    other = next(n for n, e in enumerate(events) if n != chosen and e["kind"] in ("hit", "push"))
    assert _cli(bl)(args + ["--event", str(other), "--overwrite"]) == 0
    picked = json.loads(rep.read_text())
    assert picked["event"] == events[other] and picked["event_reason"] == f"event {other} chosen in the settings"
    assert picked["reaction_range"][0] <= events[other]["last"] and picked["hit_frame"] != auto["hit_frame"]
    assert _cli(bl)(args + ["--event", str(len(events)), "--overwrite"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert f"which has {len(events)}" in err[-1]


def test_a_reaction_with_no_hit_warns_in_the_batch(bl, tmp_path, capfd):
    """The batch warns as Bake Pain does: a clip without a blow given as the reaction (the
    Bandai wave: no hit, push or fall), a real reaction gives no such warning."""
    wave = mocap("bandai/bandai_d2_wave_right_hand.bvh")
    out = tmp_path / "out.blend"
    assert _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(wave), "--out", str(out)]) == 0
    err = capfd.readouterr().err
    assert "no hit, push or fall found in the reaction clip" in err, err
    out2 = tmp_path / "out2.blend"
    assert _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", str(out2)]) == 0
    assert "no hit" not in capfd.readouterr().err


@pytest.mark.parametrize("which", ["cmu", "same"])
def test_a_walk_given_as_the_reaction_bakes_with_the_warning(bl, tmp_path, capfd, which):
    """A Bandai walk as the reaction: its armature keeps the root motion on Hips under the
    still joint_Root (read back from the keys, whose joint_Root carries float noise), so
    the walk is a walk and not a stationary stretch with no cycle; the batch bakes it and
    says that the clip holds no blow."""
    bandai = mocap("bandai/bandai_d2_walk_normal.bvh")
    walk = WALK if which == "cmu" else bandai
    out, rep = tmp_path / "out.blend", tmp_path / "r.json"
    code = _cli(bl)(["bake", "--walk", str(walk), "--reaction", str(bandai), "--out", str(out), "--report", str(rep)])
    err = capfd.readouterr().err
    assert code == 0, err
    assert "no hit, push or fall found in the reaction clip" in err, err
    report = json.loads(rep.read_text())
    assert report["event"] is None and report["loop_material"] == "settled tail"


@pytest.mark.parametrize("argv, message", [
    (["--reaction-range", "19.8s:21"], "--reaction-range: '19.8s:21' mixes frames and seconds"),
    (["--loop-range", "1.5:30"], "--loop-range: '1.5:30': frames are whole numbers"),
    (["--walk-range", "a:b"], "--walk-range: 'a:b' is not FIRST:LAST"),
    (["--walk-range=-5:30"], "is not FIRST:LAST"),
    (["--reaction-range", "19.8s:21.5s", "--walk-range", "10:200"], "give every range in frames or every range in"),
    (["--reaction-range", "30s:20s"], "--reaction-range: setting 'reaction_range': (30.0, 20.0): the first frame"),
    (["--reaction-range", "19.8s:99s"], "'reaction_range': [19.8, 99.0] seconds are not a range inside the "
                                        "clip (frames 0 .. 920 at 30 fps, 0 .. 30.6667 s)"),
])
def test_bad_ranges_are_one_line_errors(bl, tmp_path, capfd, argv, message):
    code = _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", str(tmp_path / "o.blend")]
                    + argv)
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1], err
    assert not (tmp_path / "o.blend").exists()


def test_ranges_in_seconds_in_the_batch(bl, tmp_path):
    """--reaction-range in seconds names the same frames whatever the rates (the boxing
    file, 30.69 s, imported at 24 fps: 737 frames, 30.67 s); a range to the file's end ends
    on the clip's last frame."""
    out, rep = tmp_path / "out.blend", tmp_path / "r.json"
    code = _cli(bl)(["bake", "--walk", str(WALK), "--reaction", str(REACTION), "--out", str(out), "--report",
                     str(rep), "--fps", "24", "--reaction-range", "19.5s:30.69s", "--walk-range", "1s:8s"])
    assert code == 0
    report = json.loads(rep.read_text())
    assert report["settings"]["range_unit"] == "seconds" and report["settings"]["reaction_range"] == [19.5, 30.69]
    assert report["reaction_range"] == [round(19.5 * 24), 736] and report["hit_frame"] == 468
    assert report["walk_range"][0] == 24
