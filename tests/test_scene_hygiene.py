"""The user's scene is theirs: imports are never lost or mistimed, Load Samples fits the
scene instead of changing it, the other operators never hide a bake, Clear puts back
what the bake changed, and a bake warns about clips that cannot work (real bpy, real
BVH files)."""

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import SAMPLES, mocap
from evaluated import evaluated_heads

from painanim import bvh

WALK_120 = SAMPLES / "walk_cmu_131_01.bvh"                  # 994 frames at 120 fps: 8.28 s
REACTION_100 = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"  # 3069 frames at 100 fps: 30.68 s
BANDAI_WALK = mocap("bandai/bandai_d2_walk_normal.bvh")
BANDAI_WAVE = mocap("bandai/bandai_d2_wave_right_hand.bvh")
BANDAI_TIRED = mocap("bandai/bandai_d1_walk_tired.bvh")   # no hit, push or fall in it


def _seconds(path) -> float:
    ch = bvh.read_channels(path)
    return (ch.num_frames - 1) / ch.fps


def _played_seconds(act, scene) -> float:
    """How long ``act`` plays in ``scene``: its keyed span at the scene's rate."""
    lo, hi = act.frame_range
    return (hi - lo) / (scene.render.fps / scene.render.fps_base)


def _warnings(capfd) -> list:
    out = capfd.readouterr()
    return [line for line in (out.out + out.err).splitlines() if line.startswith("Warning:")]


def _active(ob):
    ad = ob.animation_data
    return (ad.action.name if ad and ad.action else None,
            ad.action_slot.handle if ad and ad.action_slot else None)


# ---------------------------------------------------------------------------------
# imports are never lost
# ---------------------------------------------------------------------------------

def test_imports_onto_an_armature_are_kept_through_save_and_reopen(bl, tmp_path, capfd):
    bpy = bl.bpy
    assert bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WALK), action_name="walk") == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    ob.animation_data.action = None            # an armature that plays nothing
    bpy.data.actions.remove(bpy.data.actions["walk"])
    capfd.readouterr()
    assert bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WAVE), target="ACTIVE", action_name="wave") == {"FINISHED"}
    wave = bpy.data.actions["wave"]
    assert ob.animation_data.action == wave and ob.animation_data.action_slot is not None
    assert "assigned as the active action" in capfd.readouterr().out
    # A second import while one plays: not assigned (the one playing stays), kept by a fake user.
    assert bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WALK), target="ACTIVE", action_name="walk 2") \
        == {"FINISHED"}
    walk2 = bpy.data.actions["walk 2"]
    assert ob.animation_data.action == wave
    assert walk2.use_fake_user and walk2.users == 1
    assert "kept with a fake user" in capfd.readouterr().out
    name = ob.name
    path = tmp_path / "kept.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert {"wave", "walk 2"} <= set(bpy.data.actions.keys())
    ob = bpy.data.objects[name]
    assert ob.animation_data.action.name == "wave"
    lo, hi = bpy.data.actions["walk 2"].frame_range
    assert hi - lo > 10


def test_an_import_onto_a_baked_armature_does_not_hide_the_bake(bl):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert ob.animation_data.action is None
    assert bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WAVE), target="ACTIVE", action_name="wave") \
        == {"FINISHED"}
    assert ob.animation_data.action is None and bpy.data.actions["wave"].use_fake_user


# ---------------------------------------------------------------------------------
# imports are never mistimed
# ---------------------------------------------------------------------------------

@pytest.mark.parametrize("path", [WALK_120, REACTION_100], ids=["120fps", "100fps"])
@pytest.mark.parametrize("target", ["NEW", "ACTIVE"])
def test_the_default_frame_rate_plays_in_real_time_in_a_24_fps_scene(bl, path, target):
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = 24, 1.0
    if target == "ACTIVE":
        bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WALK))
    assert bpy.ops.painanim.import_bvh(filepath=str(path), target=target, action_name="clip") == {"FINISHED"}
    act = bpy.data.actions["clip"]
    assert abs(_played_seconds(act, sc) - _seconds(path)) < 1.5 / 24
    assert act["painanim_clip_fps"] == 24.0
    assert abs(act["painanim_source_fps"] - bvh.read_channels(path).fps) < 1e-9
    assert (sc.render.fps, sc.render.fps_base) == (24, 1.0)


def test_one_key_per_frame_is_still_there_and_warns(bl, capfd):
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps = 24
    capfd.readouterr()
    assert bpy.ops.painanim.import_bvh(filepath=str(WALK_120), fps_mode="KEEP", action_name="slow") == {"FINISHED"}
    act = bpy.data.actions["slow"]
    # 994 keys, one per frame: 41.4 s at 24 fps for 8.3 s of motion.
    assert abs(_played_seconds(act, sc) - _seconds(WALK_120) * 120 / 24) < 0.1
    warned = _warnings(capfd)
    assert any("slow:" in w and "5.00x slower" in w for w in warned), warned


def test_a_clip_at_the_scene_rate_is_not_resampled(bl):
    """The file is keyed as it is when the scene already runs at its rate (0.008333 s
    frames are 120.005 fps): the same keys as One Key per Frame."""
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps = 120
    bpy.ops.painanim.import_bvh(filepath=str(WALK_120), action_name="a")
    bpy.ops.painanim.import_bvh(filepath=str(WALK_120), action_name="b", fps_mode="KEEP")
    a, b = bpy.data.actions["a"], bpy.data.actions["b"]
    assert tuple(a.frame_range) == tuple(b.frame_range) == (1.0, 994.0)


def test_a_bake_of_clips_keyed_for_another_rate_warns(bl, capfd):
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps = 24
    bpy.ops.painanim.import_bvh(filepath=str(REACTION_100), fps_mode="KEEP", rotation_mode="QUATERNION",
                                action_name="hit 100")
    ob = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(WALK_120), target="ACTIVE", fps_mode="KEEP", action_name="walk 120")
    p = ob.painanim
    p.walk_action, p.reaction_action = bpy.data.actions["walk 120"], bpy.data.actions["hit 100"]
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    warned = _warnings(capfd)
    assert any(w.startswith("Warning: walk 120:") and "5.00x slower" in w for w in warned), warned
    assert any(w.startswith("Warning: hit 100:") and "4.17x slower" in w for w in warned), warned


def test_a_bake_at_the_clips_rate_does_not_warn_about_it(bl, capfd):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 24
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert not [w for w in _warnings(capfd) if "real time" in w]


# ---------------------------------------------------------------------------------
# the scene is the user's
# ---------------------------------------------------------------------------------

@pytest.mark.parametrize("fps", [24, 30, 60])
def test_load_samples_fits_the_scene_and_leaves_its_rate_and_range(bl, fps):
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = fps, 1.0
    sc.frame_start, sc.frame_end = 5, 250
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    assert (sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end) == (fps, 1.0, 5, 250)
    p = bpy.context.view_layer.objects.active.painanim
    assert abs(_played_seconds(p.walk_action, sc) - _seconds(WALK_120)) < 1.5 / fps
    assert abs(_played_seconds(p.reaction_action, sc) - _seconds(REACTION_100)) < 1.5 / fps


@pytest.fixture
def baked(bl):
    """The samples at 30 fps, baked, with the scene range and active action noted before."""
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps = 30
    sc.frame_start, sc.frame_end = 1, 250
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    before = _active(ob)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert (sc.frame_start, sc.frame_end) != (1, 250)   # the bake fitted the range
    return ob, before


@pytest.mark.parametrize("op, kwargs", [
    ("build_hurt_loop", {"seconds": 4.0, "seed": 1, "result_name": "made"}),
    ("blend_clips", {"frame_a": 60, "frame_b": 600, "blend_frames": 10, "result_name": "made"}),
    ("partial_blend", {"regions": {"right_arm"}, "blend_frames": 5, "result_name": "made"}),
])
def test_the_other_operators_do_not_hide_a_bake_and_clear_restores_it_all(bl, baked, op, kwargs, capfd):
    ob, before = baked
    bpy = bl.bpy
    sc = bpy.context.scene
    frames = [1, 200, 400]
    heads = evaluated_heads(bpy.context, ob, frames)
    cls = getattr(bpy.types, f"PAINANIM_OT_{op}")
    if hasattr(cls, "fill_from_pain_tab"):
        # What the dialog opens with (headless bpy never calls invoke): the Pain tab's clips.
        fields = SimpleNamespace(action_a="", action_b="", frame_a=kwargs.get("frame_a", 0),
                                 blend_frames=kwargs["blend_frames"])
        cls.fill_from_pain_tab(fields, bpy.context)
        assert (fields.action_a, fields.action_b) == (ob.painanim.walk_action.name, ob.painanim.reaction_action.name)
        kwargs = dict(kwargs, action_a=fields.action_a, action_b=fields.action_b)
    capfd.readouterr()
    assert getattr(bpy.ops.painanim, op)(**kwargs) == {"FINISHED"}
    made = bpy.data.actions["made"]
    assert made.use_fake_user and ob.animation_data.action is None
    assert "kept with a fake user" in capfd.readouterr().out
    assert np.abs(evaluated_heads(bpy.context, ob, frames) - heads).max() < 1e-6
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    assert _active(ob) == before
    assert (sc.frame_start, sc.frame_end) == (1, 250)
    assert "made" in bpy.data.actions


def test_clear_restores_the_range_and_action_after_several_bakes(bl, baked):
    ob, before = baked
    bpy = bl.bpy
    sc = bpy.context.scene
    ob.painanim.frame_start = 40
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert sc.frame_start == 40
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    assert _active(ob) == before and (sc.frame_start, sc.frame_end) == (1, 250)


@pytest.mark.parametrize("op", ["blend_clips", "partial_blend"])
def test_empty_clip_fields_say_what_to_do(bl, op):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    with pytest.raises(RuntimeError, match=r"Clip A is empty: choose an action of PainAnim Demo"):
        getattr(bpy.ops.painanim, op)(action_a="", action_b="")
    with pytest.raises(RuntimeError, match=r"Clip B: no action named 'nope'"):
        getattr(bpy.ops.painanim, op)(action_a="Walk (CMU 131)", action_b="nope")


def test_an_import_onto_an_armature_without_action_assigns_it(bl):
    """Blend Clips' result (like an import) is what the armature plays when it plays
    nothing and has no bake."""
    bpy = bl.bpy
    bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WALK), action_name="walk", rotation_mode="QUATERNION")
    ob = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WAVE), target="ACTIVE", action_name="wave")
    ob.animation_data.action = None
    assert bpy.ops.painanim.blend_clips(action_a="walk", action_b="wave", frame_a=30, frame_b=10,
                                        result_name="blended") == {"FINISHED"}
    assert ob.animation_data.action == bpy.data.actions["blended"]


# ---------------------------------------------------------------------------------
# a reaction without a hit
# ---------------------------------------------------------------------------------

def test_a_reaction_with_no_hit_warns(bl, capfd):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    bpy.ops.painanim.import_bvh(filepath=str(BANDAI_TIRED), target="ACTIVE", action_name="tired")
    ob.painanim.reaction_action = bpy.data.actions["tired"]
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    warned = _warnings(capfd)
    assert any(w.startswith("Warning: tired: no hit, push or fall found") for w in warned), warned


@pytest.mark.parametrize("how", ["same action", "same file"])
def test_the_walk_as_reaction_warns(bl, capfd, how):
    """The CMU walk holds what the events call a push, so a walk is told by being the
    Walk clip itself, or an import of the same file."""
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    if how == "same action":
        p.reaction_action = p.walk_action
    else:
        bpy.ops.painanim.import_bvh(filepath=str(WALK_120), target="ACTIVE", action_name="walk again")
        p.reaction_action = bpy.data.actions["walk again"]
    name = p.reaction_action.name
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    warned = _warnings(capfd)
    assert any(w.startswith(f"Warning: {name} is both the Walk and the Reaction clip") for w in warned), warned


def test_a_real_reaction_does_not_warn(bl, capfd):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert _warnings(capfd) == []


def test_a_scene_rate_changed_after_the_import_warns_at_the_bake(bl, capfd):
    """Clips resampled to 30 fps, then the scene set to 24 fps: the keys are 30 fps
    motion, so the bake would play 1.25x slower than real time; it says so."""
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    sc.render.fps = 24
    capfd.readouterr()
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    warned = _warnings(capfd)
    for name in ("Walk (CMU 131)", "Reaction (boxing)"):
        assert any(w.startswith(f"Warning: {name}:") and "1.25x slower" in w for w in warned), warned


def test_several_files_onto_an_armature_assign_the_first_and_keep_the_rest(bl, tmp_path):
    bpy = bl.bpy
    bpy.ops.painanim.import_bvh(filepath=str(BANDAI_WALK), action_name="walk")
    ob = bpy.context.view_layer.objects.active
    bpy.data.actions.remove(bpy.data.actions["walk"])
    assert ob.animation_data.action is None
    folder = BANDAI_WAVE.parent
    assert bpy.ops.painanim.import_bvh(directory=str(folder), files=[{"name": BANDAI_WAVE.name},
                                                                      {"name": BANDAI_TIRED.name}],
                                       target="ACTIVE") == {"FINISHED"}
    wave, tired = (bpy.data.actions[p.stem] for p in (BANDAI_WAVE, BANDAI_TIRED))
    assert ob.animation_data.action == wave and not wave.use_fake_user
    assert tired.use_fake_user and tired.users == 1


def test_blend_clips_starts_with_all_of_the_walk_then_the_reaction(bl):
    """Blend Clips' dialog with nothing set: Clip A the Walk, played to its end, blended
    into the Reaction from its first frame."""
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    fields = SimpleNamespace(action_a="", action_b="", frame_a=0, blend_frames=10)
    bpy.types.PAINANIM_OT_blend_clips.fill_from_pain_tab(fields, bpy.context)
    lo, hi = p.walk_action.frame_range
    n_walk = int(round(hi - lo)) + 1
    assert fields.frame_a == n_walk - 10
    assert bpy.ops.painanim.blend_clips(action_a=fields.action_a, action_b=fields.action_b, frame_a=fields.frame_a,
                                        blend_frames=10, result_name="walk then hit") == {"FINISHED"}
    lo_r, hi_r = p.reaction_action.frame_range
    lo_b, hi_b = bpy.data.actions["walk then hit"].frame_range
    assert int(round(hi_b - lo_b)) + 1 == n_walk - 10 + int(round(hi_r - lo_r)) + 1
