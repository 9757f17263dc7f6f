"""The Blender workflow: operators on the sample clips, the NLA layout PainAnim owns,
evaluated poses equal to the core's result, non-destructiveness, re-bakes, the panel."""

import json

import numpy as np
import pytest
from conftest import SAMPLES, mocap
from evaluated import evaluated_heads
from recording_layout import RecordingLayout

# ---------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------

def _fcurve_arrays(bpy):
    """Every action's curves as arrays, keyed by action, slot and data path."""
    out = {}
    for act in bpy.data.actions:
        for layer in act.layers:
            for strip in layer.strips:
                for cb in strip.channelbags:
                    for fc in cb.fcurves:
                        n = len(fc.keyframe_points)
                        co = np.empty(2 * n, dtype=np.float32)
                        fc.keyframe_points.foreach_get("co", co)
                        out[(act.name, cb.slot_handle, fc.data_path, fc.array_index)] = co
    return out


def _user_state(bpy, ob):
    """What must survive a bake + clear: user actions' curves, tracks, bones, constraints."""
    ad = ob.animation_data
    tracks = [(t.name, t.mute, t.is_solo, [(s.name, s.action.name if s.action else None, s.frame_start, s.frame_end,
                                           s.blend_type) for s in t.strips]) for t in ad.nla_tracks] if ad else []
    bones = [(b.name, tuple(np.round(np.array(b.matrix_local).ravel(), 7)), b.parent.name if b.parent else None)
             for b in ob.data.bones]
    pose = [(pb.name, pb.rotation_mode, [(c.type, c.name) for c in pb.constraints]) for pb in ob.pose.bones]
    active = (ad.action.name if ad and ad.action else None, ad.action_slot.handle if ad and ad.action_slot else None)
    return {"curves": _fcurve_arrays(bpy), "tracks": tracks, "bones": bones, "pose": pose, "active": active}


def _same_state(a, b):
    assert a["tracks"] == b["tracks"]
    assert a["bones"] == b["bones"]
    assert a["pose"] == b["pose"]
    assert a["active"] == b["active"]
    assert set(a["curves"]) == set(b["curves"])
    for k in a["curves"]:
        assert np.array_equal(a["curves"][k], b["curves"][k]), k


def _load(bl):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30   # Load Samples fits the clips to the scene's rate
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert ob.type == "ARMATURE" and ob.painanim.walk_action and ob.painanim.reaction_action
    return ob


def _core_result(bl, ob):
    """The core's make_it_hurt on the same inputs the operator used."""
    bpy = bl.bpy
    rigs = bl.sub("operators.rig")
    bake = bl.sub("operators.bake")
    props = bl.sub("operators.props")
    rig = rigs.rig_from_armature(ob)
    p = ob.painanim
    _, walk = bake.read_clip(ob, p.walk_action, rig, bpy.context)
    rf0, reaction = bake.read_clip(ob, p.reaction_action, rig, bpy.context)
    s = props.to_pain_settings(p, 30.0, reaction_frame0=rf0)
    # The extension's own copy of the core, as the operator used.
    return rig, bl.sub("painanim.pipeline").make_it_hurt(walk, reaction, s)


@pytest.fixture
def baked(bl):
    ob = _load(bl)
    # A user's own NLA track and constraint that a bake must not touch.
    bpy = bl.bpy
    ad = ob.animation_data
    user_track = ad.nla_tracks.new()
    user_track.name = "My layer"
    user_track.strips.new("mine", 1, ob.painanim.walk_action)
    user_track.mute = True
    ob.pose.bones[0].constraints.new("LIMIT_ROTATION").name = "my limit"
    before = _user_state(bpy, ob)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    return ob, before


# ---------------------------------------------------------------------------------
# the bake and its NLA layout
# ---------------------------------------------------------------------------------

def test_load_samples_gives_two_actions_on_one_rig(bl):
    ob = _load(bl)
    p = ob.painanim
    assert p.walk_action != p.reaction_action
    assert len(ob.data.bones) == 21
    for act in (p.walk_action, p.reaction_action):
        assert act.slots and act.users >= 1


def test_bake_lays_out_one_owned_track_per_stage(bl, baked):
    ob, _ = baked
    nla = bl.sub("operators.nla")
    ad = ob.animation_data
    ours = nla.owned_tracks(ob)
    names = [t.name for t in ours]
    for stage in ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return", "hand"):
        assert f"PainAnim: {stage}" in names
    stages = {s.name: (s.frame_start, s.frame_end) for s in ob.painanim.stages}
    for t in ours:
        assert len(t.strips) == 1
        strip = t.strips[0]
        assert strip.action.get("painanim_owner") == 1
        assert strip.action_slot is not None and strip.action_slot.handle in [s.handle for s in strip.action.slots]
        stage = t.name[len("PainAnim: "):]
        if stage != "hand":
            assert (int(strip.frame_start), int(strip.frame_end)) == stages[stage], stage
    hand = next(t for t in ours if t.name == "PainAnim: hand").strips[0]
    assert int(hand.frame_start) == stages["hand_reach"][0] and int(hand.frame_end) == stages["hand_release"][1]
    assert ad.action is None   # set aside while our tracks play
    report = json.loads(ob.painanim.last_report)
    assert report["palm_error_max"] < 0.01 and report["frames"] == max(e for _, e in stages.values())


def test_evaluated_pose_equals_core_result(bl, baked):
    ob, _ = baked
    bpy = bl.bpy
    rig, result = _core_result(bl, ob)
    ref = result.motion.world_positions()
    F = result.motion.num_frames
    frames = np.arange(F)
    heads = evaluated_heads(bpy.context, ob, frames + 1)
    order = [ob.pose.bones.find(n) for n in rig.skeleton.names]
    height = result.motion.figure_height()
    err = np.abs(heads[:, order] - ref).max()
    assert err < 1e-4 * height, f"evaluated pose differs from make_it_hurt by {err:.2e} m"


def test_muting_a_track_changes_exactly_that_stage(bl, baked):
    ob, _ = baked
    bpy = bl.bpy
    stages = {s.name: (s.frame_start, s.frame_end) for s in ob.painanim.stages}
    F = max(e for _, e in stages.values())
    frames = np.arange(1, F + 1)
    full = evaluated_heads(bpy.context, ob, frames)
    for stage in ("hurt_loop", "hand"):
        track = ob.animation_data.nla_tracks[f"PainAnim: {stage}"]
        track.mute = True
        muted = evaluated_heads(bpy.context, ob, frames)
        track.mute = False
        if stage == "hand":
            lo, hi = stages["hand_reach"][0], stages["hand_release"][1]
        else:
            lo, hi = stages[stage]
        diff = np.abs(muted - full).max(axis=(1, 2))
        inside = (frames >= lo) & (frames <= hi)
        assert diff[~inside].max() < 1e-6, f"muting {stage} changed frames outside it"
        assert diff[inside].max() > 1e-3, f"muting {stage} changed nothing"


def test_rebake_twice_gives_one_set_of_tracks(bl, baked):
    ob, _ = baked
    bpy = bl.bpy
    n_actions = len(bpy.data.actions)
    names = sorted(t.name for t in ob.animation_data.nla_tracks)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert sorted(t.name for t in ob.animation_data.nla_tracks) == names
    assert len(bpy.data.actions) == n_actions


def test_bake_and_clear_leave_user_data_identical(bl, baked):
    ob, before = baked
    bpy = bl.bpy
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    _same_state(before, _user_state(bpy, ob))
    assert not [a for a in bpy.data.actions if a.get("painanim_owner") == 1]
    assert len(ob.painanim.stages) == 0


def test_flatten_bakes_one_action(bl):
    ob = _load(bl)
    bpy = bl.bpy
    ob.painanim.output_mode = "FLATTEN"
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    ours = bl.sub("operators.nla").owned_tracks(ob)
    assert [t.name for t in ours] == ["PainAnim: pain"]


def test_bake_fits_the_scene_range_to_the_result_unless_told_not_to(bl):
    """Play shows the reaction from its first to its last frame: the default fits the
    scene's range to the bake; off, the range is the user's and only grows to cover it."""
    ob = _load(bl)
    bpy = bl.bpy
    sc = bpy.context.scene
    p = ob.painanim
    p.frame_start = 7
    sc.frame_start, sc.frame_end = 3, 5000
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    last = max(st.frame_end for st in p.stages)
    assert min(st.frame_start for st in p.stages) == 7
    assert (sc.frame_start, sc.frame_end) == (7, last)
    p.fit_scene_range = False
    sc.frame_start, sc.frame_end = 3, 5000
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert (sc.frame_start, sc.frame_end) == (3, 5000)
    sc.frame_end = 20
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert (sc.frame_start, sc.frame_end) == (3, last)


def test_bake_without_clips_is_unavailable_and_says_why(bl):
    bpy = bl.bpy
    bpy.ops.painanim.import_bvh(filepath=str(SAMPLES / "walk_cmu_131_01.bvh"))
    with pytest.raises(RuntimeError, match="Walk and a Reaction"):
        bpy.ops.painanim.bake_pain()


def test_bake_failure_changes_nothing(bl):
    ob = _load(bl)
    bpy = bl.bpy
    p = ob.painanim
    p.use_loop_range = True
    p.loop_start, p.loop_end = 5, 3          # empty range: the core refuses it
    before = _user_state(bpy, ob)
    with pytest.raises(RuntimeError, match="loop"):
        bpy.ops.painanim.bake_pain()
    _same_state(before, _user_state(bpy, ob))
    assert not bl.sub("operators.nla").owned_tracks(ob)


# ---------------------------------------------------------------------------------
# the other operators
# ---------------------------------------------------------------------------------

def test_blend_clips(bl):
    ob = _load(bl)
    bpy = bl.bpy
    p = ob.painanim
    res = bpy.ops.painanim.blend_clips(action_a=p.walk_action.name, action_b=p.reaction_action.name,
                                       frame_a=60, frame_b=600, blend_frames=10, result_name="blended")
    assert res == {"FINISHED"}
    act = bpy.data.actions["blended"]
    n_b = int(p.reaction_action.frame_range[1] - p.reaction_action.frame_range[0]) + 1
    assert int(act.frame_range[1] - act.frame_range[0]) + 1 == 60 + n_b - 600


def test_partial_blend_walk_and_wave(bl):
    bpy = bl.bpy
    walk = mocap("bandai/bandai_d2_walk_normal.bvh")
    wave = mocap("bandai/bandai_d2_wave_right_hand.bvh")
    bpy.ops.painanim.import_bvh(filepath=str(walk), rotation_mode="QUATERNION", action_name="walk")
    ob = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(wave), target="ACTIVE", action_name="wave")
    res = bpy.ops.painanim.partial_blend(action_a="walk", action_b="wave", regions={"right_arm"}, blend_frames=5,
                                         result_name="walk and wave")
    assert res == {"FINISHED"}
    rigs = bl.sub("operators.rig")
    readback = bl.sub("operators.readback")
    rig = rigs.rig_from_armature(ob)
    out = readback.read_motion(ob, bpy.data.actions["walk and wave"], rig=rig)
    w = readback.read_motion(ob, bpy.data.actions["walk"], rig=rig)
    hand = rig.skeleton.index("Hand_R")
    shoulder = rig.skeleton.index("UpperArm_R")
    pos = out.world_positions()
    assert np.allclose(out.translations[:, 1], w.translations[: out.num_frames, 1], atol=1e-5)
    assert (pos[:, hand, 2] > pos[:, shoulder, 2]).mean() > 0.3   # the hand waves above the shoulder


def test_build_hurt_loop(bl):
    _load(bl)
    bpy = bl.bpy
    res = bpy.ops.painanim.build_hurt_loop(seconds=6.0, seed=3, result_name="loop")
    assert res == {"FINISHED"}
    act = bpy.data.actions["loop"]
    assert int(act.frame_range[1] - act.frame_range[0]) + 1 == 180


def test_set_impact_from_cursor(bl):
    ob = _load(bl)
    bpy = bl.bpy
    bpy.context.scene.frame_set(10)
    head = ob.pose.bones["Head"]
    m = np.array(head.matrix)
    cursor = m[:3, 3] + m[:3, :3] @ np.array([0.0, 0.05, -0.08])
    bpy.context.scene.cursor.location = cursor
    assert bpy.ops.painanim.set_impact_from_cursor() == {"FINISHED"}
    p = ob.painanim
    assert p.use_impact_point and p.impact_bone == "Head"
    rest = np.array(ob.data.bones["Head"].matrix_local)[:3, :3]
    g = m[:3, :3] @ rest.T
    assert np.allclose(np.array(p.impact_point), g.T @ (cursor - m[:3, 3]), atol=1e-5)
    # The viewport overlay draws the point where the cursor was, on the bone.
    overlay = bl.sub("panels.overlay")
    assert np.allclose(overlay.impact_world_point(ob), cursor, atol=1e-5)
    bpy.context.scene.frame_set(200)
    moved = overlay.impact_world_point(ob)
    m2 = np.array(ob.pose.bones["Head"].matrix)
    assert np.allclose(moved, m2[:3, 3] + (m2[:3, :3] @ rest.T) @ np.array(p.impact_point), atol=1e-5)


# ---------------------------------------------------------------------------------
# the panel
# ---------------------------------------------------------------------------------

def test_panels_register_and_draw_real_properties(bl):
    bpy = bl.bpy
    ob = _load(bl)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    from types import MethodType, SimpleNamespace

    for name in [n for n in ob.painanim.bl_rna.properties.keys() if n.startswith("use_")]:
        setattr(ob.painanim, name, True)   # unticked, an automatic field shows "Auto (...)" instead
    sidebar = bl.sub("panels.sidebar")
    drawn = []
    for unit in ("frames", "seconds"):   # the ranges show their frames, or their seconds
        ob.painanim.range_unit = unit
        for cls in sidebar.classes:
            assert getattr(bpy.types, cls.__name__, None) is cls, f"{cls.__name__} is not registered"
            assert cls.bl_category == "Pain" and cls.bl_space_type == "VIEW_3D"
            if hasattr(cls, "poll") and not cls.poll(bpy.context):
                continue
            layout = RecordingLayout(bpy)
            panel = SimpleNamespace(layout=layout)
            if hasattr(cls, "draw_settings"):
                panel.draw_settings = MethodType(cls.draw_settings, panel)
            cls.draw(panel, bpy.context)
            drawn += layout.log
    ops = {x[2] for x in drawn if x[0] == "operator"}
    assert {"painanim.load_samples", "painanim.import_bvh", "painanim.bake_pain", "painanim.clear_pain",
            "painanim.blend_clips", "painanim.partial_blend", "painanim.build_hurt_loop",
            "painanim.set_impact_from_cursor"} <= ops
    props_drawn = {x[2] for x in drawn if x[0] in ("prop", "prop_search")}
    settings = set(ob.painanim.bl_rna.properties.keys()) - {"rna_type", "name", "stages", "last_report"}
    assert settings - props_drawn == set(), "settings the panel does not show"
    labels = " ".join(x[2] for x in drawn if x[0] == "label")
    assert "hurt loop" in labels and "Palm to target" in labels and "Reacts to: " in labels
    assert {"mute", "is_solo"} <= props_drawn


def test_every_setting_is_described_bounded_and_defaults_match_the_core(bl):
    from painanim.settings import PainSettings

    rna = bl.sub("operators.props").PAINANIM_PG_settings.bl_rna
    core = PainSettings()
    for name, prop in rna.properties.items():
        if name in ("rna_type", "name"):
            continue
        assert prop.description, f"{name} has no description"
        if prop.type in ("FLOAT", "INT") and not prop.is_hidden and getattr(prop, "array_length", 0) == 0:
            assert prop.hard_min > -1e30 and prop.hard_max < 1e30 or prop.type == "INT", f"{name} is unbounded"
        if name.endswith("_seconds") or name in ("pain_decay",):
            assert prop.unit == "TIME_ABSOLUTE", f"{name} should show seconds"
        if name in ("impact_point", "arc", "loop_delta", "loop_threshold"):
            assert prop.unit == "LENGTH", f"{name} should show a length"
        if hasattr(core, name) and prop.type in ("FLOAT", "INT", "ENUM") and getattr(prop, "array_length", 0) == 0:
            default, want = prop.default, getattr(core, name)
            if want is None:
                continue   # "automatic" in the core: the panel has a use_* switch for it
            same = default == want if prop.type == "ENUM" else abs(default - want) < 1e-6
            assert same, f"{name}: panel default {default} != PainSettings default {want}"
    # Every knob of the core can be set from the panel, except what the scene decides.
    from dataclasses import fields
    scene_decides = {"fps", "skeleton", "loop_blend_frames"}
    as_range = {"reaction_range": "use_reaction_range", "loop_range": "use_loop_range",
                "walk_range": "use_walk_range", "idle_range": "use_idle_range"}
    shown = set(rna.properties.keys()) | {k for k, v in as_range.items() if v in rna.properties}
    missing = {f.name for f in fields(PainSettings)} - shown - scene_decides
    assert missing == set(), f"PainSettings fields with no panel setting: {sorted(missing)}"


def test_overlay_shows_the_baked_impact_point_on_the_head(bl, baked):
    ob, _ = baked
    bpy = bl.bpy
    overlay = bl.sub("panels.overlay")
    hold = next(s for s in ob.painanim.stages if s.name == "hand_hold")
    for f in (hold.frame_start, (hold.frame_start + hold.frame_end) // 2):
        bpy.context.scene.frame_set(f)
        point = overlay.impact_world_point(ob)
        head = np.array(ob.pose.bones["Head"].head)
        assert point is not None and 0.02 < np.linalg.norm(point - head) < 0.25


def test_bake_shows_the_ranges_it_chose_and_locking_them_gives_the_same_bake(bl, baked):
    ob, _ = baked
    bpy = bl.bpy
    p = ob.painanim
    rep = p.last_bake()
    f0 = int(round(p.reaction_action.frame_range[0]))
    assert (p.loop_start - f0, p.loop_end - f0) == tuple(rep.loop_range)
    assert (p.reaction_start - f0, p.reaction_end - f0) == tuple(rep.reaction_range)
    stages = [(s.name, s.frame_start, s.frame_end) for s in p.stages]
    frames = np.arange(stages[0][1], max(s[2] for s in stages) + 1)
    before = evaluated_heads(bpy.context, ob, frames)
    p.use_loop_range = p.use_reaction_range = p.use_walk_range = True
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert [(s.name, s.frame_start, s.frame_end) for s in p.stages] == stages
    # the same motion, not only the same stages: the same event, hand and walk start
    again = p.last_bake()
    assert (again.hand, again.impact_side, again.event) == (rep.hand, rep.impact_side, rep.event)
    gap = np.abs(evaluated_heads(bpy.context, ob, frames) - before).max()
    assert gap < 1e-6 * ob.dimensions.z, f"the locked re-bake moves a joint by {gap:.2e}"


def test_a_non_finite_result_is_refused_before_writing(bl):
    """The guard in front of the bake's key writing: a NaN anywhere in the result is a
    BakeError naming the frame and bone (a real result, one value made NaN)."""
    from clips import read_clip

    from painanim import pipeline

    bake = bl.sub("operators.bake")
    result = pipeline.make_it_hurt(read_clip("cmu/cmu_131_01_start_walk_stop.bvh"),
                                   read_clip("assimp/boxing_hit_stagger_fall_getup.bvh"))
    bake.check_finite(result)   # a real result passes
    rot = result.motion.rotations.copy()
    rot[17, 3, 2] = np.nan
    result.motion = result.motion.replace(rotations=rot)
    with pytest.raises(bake.BakeError, match=r"non-finite rotation at frame 17 on "):
        bake.check_finite(result)
