"""``painanim.load_samples``: the sample clips on one demo armature, ready to bake.

The reaction clip (boxing hit, fall and get-up) builds the armature; the walk is
retargeted onto it, so both are actions of one rig.  The scene runs at 30 fps and both
clips are resampled to it.
"""

from __future__ import annotations

from pathlib import Path

from . import bvh_import, scene

SAMPLES = Path(__file__).resolve().parents[1] / "sample_bvh"
WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"
DEMO_FPS = 30


def load_samples(context, *, fps: int = DEMO_FPS, report=print):
    """Import the samples; returns the armature object with its Pain settings filled in."""
    sc = context.scene
    scene.set_scene_fps(sc, fps)
    ob, reaction = bvh_import.load(context, REACTION, fps_mode="RESAMPLE", action_name="Reaction (boxing)",
                                   rotation_mode="QUATERNION", report=report)
    ob.name = "PainAnim Demo"
    _, walk = bvh_import.load(context, WALK, fps_mode="RESAMPLE", action_name="Walk (CMU 131)",
                              rotation_mode="QUATERNION", target=ob, report=report)
    ad = ob.animation_data
    ad.action = reaction
    p = ob.painanim
    p.walk_action = walk
    p.reaction_action = reaction
    for act in (walk, reaction):
        act.use_fake_user = True
    sc.frame_start = 1
    return ob
