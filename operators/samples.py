"""``painanim.load_samples``: the sample clips on one demo armature, ready to bake.

The reaction clip (boxing hit, fall and get-up) builds the armature; the walk is
retargeted onto it, so both are actions of one rig.  Both clips are resampled to the
scene's frame rate, so they play in real time whatever it is; the scene's rate and
frame range are the user's and stay as they are (the bake fits the range to its result
when asked, and Clear puts it back).
"""

from __future__ import annotations

from pathlib import Path

from . import bvh_import

SAMPLES = Path(__file__).resolve().parents[1] / "sample_bvh"
WALK = SAMPLES / "walk_cmu_131_01.bvh"
REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"


def load_samples(context, *, report=print):
    """Import the samples at the scene's frame rate; returns the armature object with
    its Pain settings filled in.  The scene's rate and frame range do not change."""
    ob, reaction = bvh_import.load(context, REACTION, fps_mode="RESAMPLE", action_name="Reaction (boxing)",
                                   rotation_mode="QUATERNION", update_scene_range=False, report=report)
    ob.name = "PainAnim Demo"
    _, walk = bvh_import.load(context, WALK, fps_mode="RESAMPLE", action_name="Walk (CMU 131)",
                              rotation_mode="QUATERNION", target=ob, update_scene_range=False, report=report)
    ad = ob.animation_data
    ad.action = reaction
    p = ob.painanim
    p.walk_action = walk
    p.reaction_action = reaction
    for act in (walk, reaction):
        act.use_fake_user = True
    return ob
