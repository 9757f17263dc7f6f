"""An idle clip the user chooses as the hurt loop's material (docs/design.md §5).

The idle fixture: the CMU 131_01 take's last 1.6 s (frames 805..993 at 120 fps), where
the performer has stopped walking and stands (a stationary run of the root, checked
below); its skeleton (31 joints) is not the boxing clip's (21), so it is retargeted onto
the output skeleton.  The reaction: the boxing clip's standing stagger alone (frames
1980..2150 at 100 fps, 19.8-21.5 s, no still stretch of its own), so without an idle the
loop is made from its settled tail.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import blend, motiongraph, pipeline, space
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BANDAI = "bandai/bandai_d2_walk_normal.bvh"
IDLE_RANGE = (805, 993)       # CMU 131_01 at 120 fps: standing after the stop


def _stagger():
    return read_clip(BOXING).frames(1980, 2151)


@pytest.fixture(scope="module")
def baked():
    walk, reaction, idle = read_clip(BANDAI), _stagger(), read_clip(CMU)
    before = [(m.translations.copy(), m.rotations.copy()) for m in (walk, reaction, idle)]
    res = pipeline.make_it_hurt(walk, reaction, PainSettings(idle_range=IDLE_RANGE), idle=idle)
    after = [(m.translations, m.rotations) for m in (walk, reaction, idle)]
    return res, before, after


def test_the_fixture_is_a_standing_stretch():
    cmu = read_clip(CMU)
    still = motiongraph.stationary_frames(cmu)
    assert still[IDLE_RANGE[0]:IDLE_RANGE[1] + 1].all()
    assert not cmu.skeleton.same_structure(read_clip(BOXING).skeleton)


def test_the_loop_is_made_from_the_idle_retargeted(baked):
    res, _, _ = baked
    rep = res.report
    assert rep.loop_material == "idle clip"
    assert rep.loop_note == "" and rep.notices() == []      # nothing to look at: it looped as it was
    n_reaction = _stagger().num_frames * 30 // 100 + 1          # the stagger at the output rate
    assert res.extras["reaction"].num_frames > n_reaction + 30
    first, last = res.stage("hurt_loop")[1:]
    src = res.extras["source_frames"][first:last + 1, pipeline.REACTION_A]
    k_out = 15                                                   # idle.EDGE_SECONDS at 30 fps
    assert (src[:-k_out] >= n_reaction).all()                    # the idle's frames, then the way out
    assert (src[-k_out:] < n_reaction).all()
    assert (res.loop_frames[:-k_out] >= n_reaction).all()
    assert rep.loop.end_frame == rep.loop.exit_frame == rep.loop_range[1]
    # the idle's own poses: mid-loop frames of a natural run show the extended clip's frames
    assert len(np.unique(res.loop_frames[:-k_out])) >= 30        # at least 1 s of the idle's frames


def test_the_stages_tile_and_nothing_pops(baked):
    res, _, _ = baked
    rep, F = res.report, res.motion.num_frames
    body = [st for st in res.stages if st[0] in pipeline.BODY_STAGES]
    assert body[0][1] == 0 and body[-1][2] == F - 1
    assert all(b[1] == a[2] + 1 for a, b in zip(body, body[1:]))
    assert res.stage("hurt_loop")[2] >= res.stage("hurt_loop")[1] + 60
    assert rep.worst_pop_ratio <= pipeline.POP_LIMIT, [t for t in rep.transitions if t.pop_ratio > 1.5]
    assert rep.bone_length_error < 1e-6
    assert rep.final_walk_frames > 0 and rep.final_walk_error < 1e-6


def test_the_loop_joins_the_impact_and_leaves_into_the_reaction(baked):
    """Its first frame is the reaction frame after the impact's last (no jump at the
    join), its last the reaction's last loop frame, moved on the ground only."""
    res, _, _ = baked
    first, last = res.stage("hurt_loop")[1:]
    src = res.extras["source_frames"]
    assert src[first, pipeline.REACTION_B] == src[first - 1, pipeline.REACTION_A] + 1
    pos = res.base_motion.world_positions()
    R = res.extras["reaction"]
    step = np.linalg.norm(np.diff(pos[first - 1:first + 2], axis=0), axis=-1).max()
    src_step = np.linalg.norm(np.diff(R.world_positions()[:60], axis=0), axis=-1).max(axis=1).max()
    assert step <= src_step
    # the last loop frame is the reaction's loop_last pose: the upper body's joints exactly
    end = int(res.report.loop.end_frame)
    upper = [j for j, w in enumerate(blend.region_weights(R.skeleton, "upper")) if w > 0 and j != R.hips_index()]
    assert np.allclose(res.base_motion.rotations[last, upper], R.rotations[end, upper], atol=1e-9)


@pytest.mark.parametrize("case, kw", [
    ("shove", {"reaction_range": (700, 800)}),      # a LaFAN1 shove: its rest pose is not upright
    ("stagger", {"skeleton": "walk"}),              # the output on the walk's (Bandai) skeleton
])
def test_the_idle_goes_onto_any_output_skeleton(case, kw):
    walk, idle = read_clip(BANDAI), read_clip(CMU)
    reaction = read_clip("lafan1/push1_subject2.bvh") if case == "shove" else _stagger()
    res = pipeline.make_it_hurt(walk, reaction, PainSettings(idle_range=IDLE_RANGE, **kw), idle=idle)
    rep = res.report
    assert rep.loop_material == "idle clip"
    out = walk if kw.get("skeleton") == "walk" else reaction
    assert res.motion.skeleton.same_structure(out.skeleton)
    assert rep.bone_length_error < 1e-6 and rep.final_walk_error < 1e-6
    assert rep.worst_pop_ratio <= pipeline.POP_LIMIT


def test_inputs_are_not_mutated(baked):
    _, before, after = baked
    for (t0, q0), (t1, q1) in zip(before, after):
        assert np.array_equal(t0, t1) and np.array_equal(q0, q1)


def test_no_idle_is_the_reaction_loop_as_before():
    walk, reaction = read_clip(BANDAI), _stagger()
    a = pipeline.make_it_hurt(walk, reaction, PainSettings())
    b = pipeline.make_it_hurt(walk, reaction, PainSettings(), idle=None)
    assert a.report.loop_material == "settled tail"
    assert np.array_equal(a.motion.rotations, b.motion.rotations)
    assert np.array_equal(a.extras["source_frames"], b.extras["source_frames"], equal_nan=True)


def test_the_range_in_seconds_is_the_same_idle():
    walk, reaction, idle = read_clip(BANDAI), _stagger(), read_clip(CMU)
    a = pipeline.make_it_hurt(walk, reaction, PainSettings(idle_range=IDLE_RANGE), idle=idle)
    secs = PainSettings(range_unit="seconds", idle_range=(IDLE_RANGE[0] / 120, IDLE_RANGE[1] / 120))
    b = pipeline.make_it_hurt(walk, reaction, secs, idle=idle)
    assert np.array_equal(a.loop_frames, b.loop_frames)


@pytest.mark.parametrize("case, pattern", [
    ("empty", r"idle clip 'cmu_131_01_start_walk_stop': it has no frames"),
    ("short", r"setting 'idle_range': frames \[805, 850\] of the idle clip 'cmu_131_01_start_walk_stop' lasts "
              r"0.4 s \(12 frames at 30 fps\); an idle to loop needs at least 1 s"),
    ("short_clip", r"idle clip 'cmu_131_01_start_walk_stop': the whole clip lasts 0.8 s .* needs at least 1 s"),
    ("outside", r"setting 'idle_range': frames \[805, 5000\] are not a range inside the clip \(frames 0 \.\. 993"),
    ("space", r"idle clip 'cmu_131_01_start_walk_stop': in another space"),
    ("not_a_clip", r"idle clip: expected a Motion"),
])
def test_bad_idle_is_refused_naming_it(case, pattern):
    walk, reaction, cmu = read_clip(BANDAI), _stagger(), read_clip(CMU)
    idle, kw = {"empty": (cmu.frames(0, 0), {}), "short": (cmu, {"idle_range": (805, 850)}),
                "short_clip": (cmu.frames(805, 900), {}), "outside": (cmu, {"idle_range": (805, 5000)}),
                "space": (space.to_blender(cmu), {}), "not_a_clip": ("idle.bvh", {})}[case]
    with pytest.raises(ValueError, match=pattern):
        pipeline.make_it_hurt(walk, reaction, PainSettings(**kw), idle=idle)


# ---------------------------------------------------------------------------------
# the batch command and the sidebar's Bake Pain, in real Blender
# ---------------------------------------------------------------------------------

SAMPLE_WALK = "sample_bvh/walk_cmu_131_01.bvh"
SAMPLE_REACTION = "sample_bvh/reaction_boxing_hit_fall_getup.bvh"
IDLE_SECONDS = "6.71s:8.28s"       # IDLE_RANGE in seconds (the file is 120 fps, imported at 30)


def _bake_args(tmp_path, *extra):
    from clips import REPO

    return ["bake", "--walk", str(REPO / SAMPLE_WALK), "--reaction", str(REPO / SAMPLE_REACTION),
            "--reaction-range", "19.8s:21.5s", "--out", str(tmp_path / "o.blend"), "--report",
            str(tmp_path / "r.json")] + list(extra)


def test_the_batch_bakes_the_loop_from_the_idle(bl, tmp_path):
    import json

    from clips import mocap

    code = bl.sub("operators.cli").cli_main(_bake_args(tmp_path, "--idle", str(mocap(CMU)), "--idle-range",
                                                       IDLE_SECONDS))
    assert code == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["loop_material"] == "idle clip" and rep["loop_note"] == ""
    assert rep["settings"]["idle_range"] == [6.71, 8.28]
    body = [st for st in rep["stages"] if st[0] in pipeline.BODY_STAGES]
    assert body[0][1] == 0 and body[-1][2] == rep["frames"] - 1
    assert all(b[1] == a[2] + 1 for a, b in zip(body, body[1:]))
    assert rep["worst_pop_ratio"] <= pipeline.POP_LIMIT
    bpy = bl.bpy
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "o.blend"))
    ob = bpy.data.objects["PainAnim"]
    assert ob.painanim.idle_action is not None and ob.painanim.idle_action.name == "Idle"
    assert ob.painanim.idle_action.use_fake_user


@pytest.mark.parametrize("extra, message", [
    (["--idle", "nope.bvh"], "--idle: no such file nope.bvh"),
    (["--idle-range", "1:40"], "--idle-range needs --idle"),
    (["--idle", "CMU", "--idle-range", "6.71s:7s"],
     "--idle-range: setting 'idle_range': seconds [6.71, 7.0] of the idle clip 'Idle' lasts 0.33 s"),
    (["--idle", "ZERO"], "--idle: "),
    (["--idle", "ONE"], "action 'Idle' has fewer than two frames"),
])
def test_the_batch_refuses_a_bad_idle_naming_it(bl, tmp_path, capfd, extra, message):
    from clips import mocap

    text = mocap(CMU).read_text()
    head = text[:text.index("MOTION")]
    first = text[text.index("Frame Time:"):].splitlines()[1]
    (tmp_path / "zero.bvh").write_text(head + "MOTION\nFrames: 0\nFrame Time: 0.0083333\n")
    (tmp_path / "one.bvh").write_text(head + f"MOTION\nFrames: 1\nFrame Time: 0.0083333\n{first}\n")
    paths = {"CMU": str(mocap(CMU)), "ZERO": str(tmp_path / "zero.bvh"), "ONE": str(tmp_path / "one.bvh")}
    code = bl.sub("operators.cli").cli_main(_bake_args(tmp_path, *[paths.get(x, x) for x in extra]))
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("painanim: error: ") and message in err[-1], err
    if extra[1] == "ZERO":
        assert "zero.bvh" in err[-1] and "expected at least one frame" in err[-1]
    assert not (tmp_path / "o.blend").exists() and not (tmp_path / "r.json").exists()


def _samples_with_idle(bl):
    from clips import mocap

    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    _, idle = bl.sub("operators.bvh_import").load(bpy.context, str(mocap(CMU)), fps_mode="RESAMPLE", target=ob,
                                                  action_name="Idle", report=lambda *a: None)
    p = ob.painanim
    p.use_reaction_range = True
    f0 = int(round(p.reaction_action.frame_range[0]))
    p.reaction_start, p.reaction_end = f0 + 594, f0 + 645          # 19.8-21.5 s at 30 fps
    p.idle_action = idle
    p.use_idle_range = True
    i0 = int(round(idle.frame_range[0]))
    p.idle_start, p.idle_end = i0 + 201, i0 + 248                 # IDLE_RANGE at 30 fps
    return ob


def test_bake_pain_uses_the_idle_clip_of_the_sidebar(bl):
    bpy = bl.bpy
    ob = _samples_with_idle(bl)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    rep = ob.painanim.last_bake()
    assert rep.loop_material == "idle clip" and rep.notices() == []
    assert rep.settings["idle_range"] == [201, 248]
    assert "PainAnim: hurt_loop" in {t.name for t in ob.animation_data.nla_tracks}
    assert rep.worst_pop_ratio <= pipeline.POP_LIMIT


@pytest.mark.parametrize("case, message", [
    ("short", "setting 'idle_range': frames \\[201, 212\\] of the idle clip 'Idle' lasts 0.4 s"),
    ("one_key", "Idle Clip: action 'One' has fewer than two frames"),
])
def test_bake_pain_with_a_bad_idle_reports_and_changes_nothing(bl, tmp_path, case, message):
    from clips import mocap

    bpy = bl.bpy
    ob = _samples_with_idle(bl)
    p = ob.painanim
    if case == "short":
        p.idle_end = p.idle_start + 11
    else:
        text = mocap(CMU).read_text()
        first = text[text.index("Frame Time:"):].splitlines()[1]
        (tmp_path / "one.bvh").write_text(text[:text.index("MOTION")] + f"MOTION\nFrames: 1\nFrame Time: 0.0083333\n"
                                                                         f"{first}\n")
        _, p.idle_action = bl.sub("operators.bvh_import").load(bpy.context, str(tmp_path / "one.bvh"), target=ob,
                                                               action_name="One", report=lambda *a: None)
        p.use_idle_range = False
    tracks = [t.name for t in ob.animation_data.nla_tracks]
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.painanim.bake_pain()
    assert [t.name for t in ob.animation_data.nla_tracks] == tracks
    assert len(p.stages) == 0 and p.last_report == ""


def test_the_clips_panel_has_the_idle_clip_next_to_the_walk_and_reaction(bl):
    from types import MethodType, SimpleNamespace

    from recording_layout import RecordingLayout

    bpy = bl.bpy
    ob = _samples_with_idle(bl)
    p = ob.painanim
    cls = bl.sub("panels.sidebar").PAINANIM_PT_clips
    layout = RecordingLayout(bpy)
    panel = SimpleNamespace(layout=layout)
    panel.draw_settings = MethodType(cls.draw_settings, panel)
    cls.draw(panel, bpy.context)
    drawn = [name for kind, data, name in layout.log if kind == "prop" and data == p]
    assert drawn.index("walk_action") < drawn.index("reaction_action") < drawn.index("idle_action")
    assert {"use_idle_range", "idle_start", "idle_end"} <= set(drawn)
    assert "Idle Clip" in layout.labels()
    # another idle action puts its frames back to automatic, its whole range shown
    other = p.idle_action.copy()
    other.name = "Other idle"
    p.idle_action = other
    lo, hi = (int(round(x)) for x in other.frame_range)
    assert (p.use_idle_range, p.idle_start, p.idle_end) == (False, lo, hi)
    assert p.use_reaction_range                      # the reaction's fields are left alone


def test_a_threshold_too_small_grows_as_the_reaction_loops_does():
    """The idle's graph is made as the reaction's (hurt_loop.growing, loop_graphs): with
    a transition threshold far too small it has no cycle, so the threshold doubles until
    it has one, and the report says so."""
    walk, reaction, idle = read_clip(BANDAI), _stagger(), read_clip(CMU)
    d0 = pipeline.make_it_hurt(walk, reaction, PainSettings(idle_range=IDLE_RANGE), idle=idle).extras[
        "loop_report"].d_threshold
    res = pipeline.make_it_hurt(walk, reaction, PainSettings(idle_range=IDLE_RANGE, loop_threshold=d0 / 10),
                                idle=idle)
    grown = res.extras["loop_report"].d_threshold
    assert grown > d0 / 10 and res.report.loop_material == "idle clip"
    assert res.report.loop_note == f"the idle's transition threshold grown to {grown:.3g} (its graph had no cycle)"
