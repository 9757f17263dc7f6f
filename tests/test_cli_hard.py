"""The batch command on hard input: every bad file, option or path is refused with exit
code 2 and one line on stderr, before anything is baked or written, and no input file
ever changes.  The inputs are made here; the command runs in process (the function
``blender -c painanim`` calls) and, for a few cases, as ``tools/painanim_batch.py``."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

import pytest
from bvh_fixtures import GOOD
from conftest import REPO, SAMPLES

WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"

SINGLE_JOINT = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tEnd Site
\t{
\t\tOFFSET 0 5 0
\t}
}
MOTION
Frames: 3
Frame Time: 0.033333
0 90 0 0 0 0
1 90 0 0 0 0
2 90 0 0 0 0
"""


@pytest.fixture
def clips(tmp_path):
    """Copies of the sample walk and reaction (never the repository's own files)."""
    walk, reaction = tmp_path / "walk.bvh", tmp_path / "reaction.bvh"
    shutil.copy(WALK, walk)
    shutil.copy(REACTION, reaction)
    return walk, reaction


def _digest(folder):
    """Every file under ``folder`` with the hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _refused(bl, capfd, folder, argv, message, code=2):
    """Run the command; assert the exit code, one error line holding ``message``, and
    that nothing under ``folder`` was made, changed or removed."""
    before = _digest(folder)
    got = bl.sub("operators.cli").cli_main([str(a) for a in argv])
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    errors = [ln for ln in err if not ln.startswith(("Info:", "Warning:"))]
    assert got == code, err
    assert len(errors) == 1 and errors[0].startswith("painanim: error: ") and message in errors[0], err
    assert "Traceback" not in "\n".join(err)
    assert _digest(folder) == before
    return errors[0]


def _bake(walk, reaction, out, *more):
    return ["bake", "--walk", walk, "--reaction", reaction, "--out", out, *more]


# ------------------------------------------------------------------------------------
# The settings file
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("content, message", [
    (b"[" * 100_000 + b"]" * 100_000, "nested 100000 deep; at most 16"),
    (b'{"seed": ' + b"9" * 5000 + b"}", "an integer of 5000 digits"),
    (b'{"seed": -' + b"1" * 19 + b"}", "an integer of 19 digits"),
    (b'{"hand": "\xff\xfeleft"}', "not UTF-8 text (byte 11 is 0xff)"),
    (b'{"pain_decay": Infinity}', "Infinity is not a number JSON allows"),
    (b'{"pain_decay": NaN}', "NaN is not a number JSON allows"),
    (b'{"pain_strength": 1e400}', "the number 1e400 is beyond the range of a float"),
    (b'{"hand": "left"}' + b" " * (1 << 20), "larger than 1 MiB"),
    (b'[{"hand": "left"}]', "must be a JSON object of settings, not a list"),
    (b'{"hand": "left"', "not valid JSON (line 1"),
    (b'{"hand": "le[[[[[[[[[[[[[[[[[[[[ft", "seed": 1}', "setting 'hand'"),   # brackets in a string
    (b'{"theta_lower": 0.1, "theta_upper": 0.3}', "setting 'theta_upper'"),
])
def test_bad_settings_files(bl, tmp_path, capfd, clips, content, message):
    settings = tmp_path / "s.json"
    settings.write_bytes(content)
    _refused(bl, capfd, tmp_path, _bake(*clips, tmp_path / "o.blend", "--settings", settings), message)


def test_settings_that_is_a_folder(bl, tmp_path, capfd, clips):
    (tmp_path / "s.json").mkdir()
    _refused(bl, capfd, tmp_path, _bake(*clips, tmp_path / "o.blend", "--settings", tmp_path / "s.json"),
             "--settings: " + str(tmp_path / "s.json") + " is not a file")


@pytest.mark.parametrize("flag", ["--walk", "--settings", "--reaction"])
def test_devices_and_pipes_are_not_read(bl, tmp_path, capfd, clips, flag):
    """/dev/zero never ends and a pipe without a writer never returns: refused, not read."""
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    for special in ("/dev/zero", fifo):
        walk, reaction, more = clips[0], clips[1], []
        if flag == "--walk":
            walk = special
        elif flag == "--reaction":
            reaction = special
        else:
            more = ["--settings", special]
        _refused(bl, capfd, tmp_path, _bake(walk, reaction, tmp_path / "o.blend", *more), flag)


def test_json_depth_ignores_brackets_in_strings(bl):
    depth = bl.sub("operators.cli").json_depth
    assert depth('{"a": "[[[[\\"[[", "b": [[1], {"c": []}]}') == 4
    assert depth("[" * 100_000) == 100_000 and depth('"[[[["') == 0


# ------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("more, message", [
    (["--fps", "0"], "--fps: 0 is outside 1..240"),
    (["--fps", "-30"], "--fps: -30 is outside 1..240"),
    (["--fps", "100000"], "--fps: 100000 is outside 1..240"),
    (["--fps", "1e5"], "argument --fps: invalid int value: '1e5'"),
    (["--jobs", "-1"], "--jobs: -1 is outside 1.."),
    (["--jobs", "100000"], "--jobs: 100000 is outside 1.."),
    (["--frobnicate"], "unrecognized arguments: --frobnicate"),
])
def test_bad_options(bl, tmp_path, capfd, clips, more, message):
    _refused(bl, capfd, tmp_path, _bake(*clips, tmp_path / "o.blend", *more), message)


def test_missing_out_is_one_line(bl, tmp_path, capfd, clips):
    walk, reaction = clips
    _refused(bl, capfd, tmp_path, ["bake", "--walk", walk, "--reaction", reaction],
             "the following arguments are required: --out")


# ------------------------------------------------------------------------------------
# Clips that cannot be retargeted
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("which, text, message", [
    ("walk", SINGLE_JOINT, "cannot import onto the armature made from --reaction"),
    ("walk", GOOD, "no leg with thigh, shin and foot"),
    ("reaction", SINGLE_JOINT, "cannot import onto the armature made from --reaction"),
    ("reaction", GOOD, "no leg with thigh, shin and foot"),
])
def test_clips_that_cannot_be_retargeted(bl, tmp_path, capfd, clips, which, text, message):
    walk, reaction = clips
    bad = tmp_path / "bad.bvh"
    bad.write_text(text)
    walk, reaction = (bad, reaction) if which == "walk" else (walk, bad)
    line = _refused(bl, capfd, tmp_path, _bake(walk, reaction, tmp_path / "o.blend"), message)
    assert "--walk" in line and "bad.bvh" in line


def test_onto_that_is_not_a_blend_file(bl, tmp_path, capfd, clips):
    onto = tmp_path / "rig.blend"
    onto.write_bytes(b"garbage, not a blend file\n")
    _refused(bl, capfd, tmp_path, _bake(*clips, tmp_path / "o.blend", "--onto", onto), "is not a .blend file")


# ------------------------------------------------------------------------------------
# Outputs never destroy inputs
# ------------------------------------------------------------------------------------

def _a_blend(bl, path):
    bl.bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bl.bpy.ops.wm.read_homefile(use_empty=True)
    return path


@pytest.mark.parametrize("case", ["out=walk", "out=reaction", "out=settings", "out=onto", "report=walk",
                                  "report=settings", "out=walk via ..", "out=walk via a link",
                                  "report=walk via a hard link"])
def test_an_output_that_is_an_input_is_refused(bl, tmp_path, capfd, clips, case):
    walk, reaction = clips
    # Inputs given names an output could have, so only the same-file rule stops them.
    walk = walk.rename(tmp_path / "walk.blend")
    settings = tmp_path / "s.json"
    settings.write_text(json.dumps({"hand": "left"}))
    onto = _a_blend(bl, tmp_path / "rig.blend")
    (tmp_path / "sub").mkdir()
    out, report = tmp_path / "o.blend", None
    flag, _, target = case.partition("=")
    target = target.split(" via ")[0]
    spelt = {"walk": walk, "reaction": reaction, "settings": settings, "onto": onto}[target]
    if "via .." in case:
        spelt = tmp_path / "sub" / ".." / spelt.name
    elif "via a link" in case:
        (tmp_path / "link.blend").symlink_to(spelt)
        spelt = tmp_path / "link.blend"
    elif "hard link" in case:
        os.link(spelt, tmp_path / "hard.json")
        spelt = tmp_path / "hard.json"
    if flag == "out":
        out = spelt
    else:
        report = spelt
    argv = _bake(walk, reaction, out, "--settings", settings, "--overwrite")
    if target == "onto":
        argv += ["--onto", onto]
    if report is not None:
        argv += ["--report", report]
    _refused(bl, capfd, tmp_path, argv, f"is the same file as --{target}")


@pytest.mark.parametrize("case, message", [
    ("out is a folder", "is a folder; name a file"),
    ("out under a file", "is a file, not a folder"),
    ("report under a file", "is a file, not a folder"),
    ("preview under a file", "is a file, not a folder"),
    ("name too long", "a name of 300 bytes (at most 255)"),
    ("out exists", "exists; give --overwrite to replace it"),
    ("report exists", "exists; give --overwrite to replace it"),
    ("out not .blend", "--out must name a .blend file"),
    ("report not .json", "--report must name a .json file"),
])
def test_outputs_are_checked_before_the_bake(bl, tmp_path, capfd, clips, case, message):
    (tmp_path / "afile").write_text("not a folder")
    (tmp_path / "old.blend").write_bytes(b"BLENDER something the user made")
    (tmp_path / "old.json").write_text("{}")
    out, more = tmp_path / "o.blend", []
    if case == "out is a folder":
        out = tmp_path / "d.blend"
        out.mkdir()
    elif case == "out under a file":
        out = tmp_path / "afile" / "o.blend"
    elif case == "report under a file":
        more = ["--report", tmp_path / "afile" / "deeper" / "r.json"]
    elif case == "preview under a file":
        more = ["--preview", tmp_path / "afile" / "p.mp4"]
    elif case == "name too long":
        out = tmp_path / ("x" * 294 + ".blend")
    elif case == "out exists":
        out = tmp_path / "old.blend"
    elif case == "report exists":
        more = ["--report", tmp_path / "old.json"]
    elif case == "out not .blend":
        out = tmp_path / "o.txt"
    elif case == "report not .json":
        more = ["--report", tmp_path / "r.txt"]
    _refused(bl, capfd, tmp_path, _bake(*clips, out, *more), message)


def test_overwrite_replaces_only_outputs_and_leaves_no_temporary_file(bl, tmp_path, clips):
    out, rep = tmp_path / "old.blend", tmp_path / "old.json"
    out.write_bytes(b"an older result")
    rep.write_text("{}")
    inputs = {p.name: p.read_bytes() for p in clips}
    code = bl.sub("operators.cli").cli_main([str(a) for a in _bake(*clips, out, "--report", rep, "--overwrite")])
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.blend", "old.json", "reaction.bvh", "walk.bvh"]
    assert {p.name: p.read_bytes() for p in clips} == inputs
    assert json.loads(rep.read_text())["output"] == str(out)
    bl.bpy.ops.wm.open_mainfile(filepath=str(out))
    assert "PainAnim: hurt_loop" in bl.bpy.data.objects["PainAnim"].animation_data.nla_tracks


def test_a_failing_output_leaves_no_output_at_all(bl, tmp_path, clips):
    """The report's folder turns into a file during the bake: the write fails after the
    .blend was saved under its temporary name, and neither output appears."""
    cli = bl.sub("operators.cli")
    folder = tmp_path / "reports"
    folder.mkdir()
    argv = _bake(*clips, tmp_path / "o.blend", "--report", folder / "r.json")
    args = cli._parser().parse_args([str(a) for a in argv])

    def report(kind, msg):
        if msg.startswith("Baked "):
            folder.rmdir()
            folder.write_text("in the way")

    with pytest.raises(cli.BakeFailed, match="writing the outputs failed"):
        cli.bake_one(args, None, report=report)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reaction.bvh", "reports", "walk.bvh"]


# ------------------------------------------------------------------------------------
# Folders of walks
# ------------------------------------------------------------------------------------

@pytest.mark.parametrize("names", [("a.bvh", "a.BVH"), ("Walk.bvh", "walk.bvh")])
def test_folder_jobs_whose_outputs_collide_are_refused(bl, tmp_path, capfd, clips, names):
    walks = tmp_path / "walks"
    walks.mkdir()
    for name in names:
        shutil.copy(clips[0], walks / name)
    _refused(bl, capfd, tmp_path, _bake(walks, clips[1], tmp_path / "out"), "names differing only in case")


@pytest.mark.parametrize("case, message", [
    ("an output exists", "exists; give --overwrite"),
    ("settings is an output", "is the same file as --settings"),
    ("out under a file", "is a file, not a folder"),
    ("out is a file", "--out must be a directory"),
    ("report is an output", "are the same output file"),
])
def test_folder_outputs_are_checked_before_any_bake(bl, tmp_path, capfd, clips, case, message):
    walks, out = tmp_path / "walks", tmp_path / "out"
    walks.mkdir()
    out.mkdir()
    shutil.copy(clips[0], walks / "a.bvh")
    shutil.copy(clips[0], walks / "b.bvh")
    more = []
    if case == "an output exists":
        (out / "b.blend").write_bytes(b"the user's")
    elif case == "settings is an output":
        (out / "a.json").write_text("{}")
        more = ["--settings", out / "a.json", "--overwrite"]
    elif case == "out under a file":
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" / "out"
    elif case == "out is a file":
        out = tmp_path / "afile"
        out.write_text("x")
    elif case == "report is an output":
        more = ["--report", out / "b.json"]
    _refused(bl, capfd, tmp_path, _bake(walks, clips[1], out, *more), message)


def _script(argv, tmp_path):
    return subprocess.run([sys.executable, str(REPO / "tools" / "painanim_batch.py")] + [str(a) for a in argv],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user")))


def test_script_refuses_hard_input_with_one_line(tmp_path, clips):
    """The same refusals through ``tools/painanim_batch.py``: exit 2, one line, no traceback."""
    walks = tmp_path / "walks"
    walks.mkdir()
    for name in ("a.bvh", "a.BVH"):
        shutil.copy(clips[0], walks / name)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    cases = [
        (_bake(walks, clips[1], tmp_path / "out"), "names differing only in case"),
        (_bake(*clips, tmp_path / "o.blend", "--settings", deep), "nested 100000 deep"),
        (_bake(clips[0], clips[1], tmp_path / "walk.bvh"), "is the same file as --walk"),
        (_bake(*clips, tmp_path / "o.blend", "--jobs", "-1"), "--jobs: -1"),
    ]
    before = _digest(tmp_path)
    for argv, message in cases:
        proc = _script(argv, tmp_path)
        err = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
        assert len(err) == 1 and err[0].startswith("painanim: error: ") and message in err[0], err
    assert {k: v for k, v in _digest(tmp_path).items() if not k.startswith("user")} == before
