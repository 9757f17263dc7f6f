"""The NLA tracks PainAnim owns on an armature: writing them, finding them, removing them.

A bake writes one action, slot, track and strip per stage (:class:`Layer`), each action
marked with the owner property (:data:`.keys.OWNER_KEY`) and each track named
``PainAnim: <stage>``.  A track is PainAnim's only when both hold, so a user's own
tracks and actions are never touched.  The object's active action, which Blender
evaluates on top of the NLA, is set aside while PainAnim's tracks are there and
restored when they are cleared.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from ..painanim.motion import Motion
from .keys import OWNER_KEY, OWNER_VALUE, write_motion
from .rig import Rig

TRACK_PREFIX = "PainAnim: "
SAVED_ACTION_KEY = "painanim_saved_action"
SAVED_SLOT_KEY = "painanim_saved_slot"
SAVED_RANGE_KEY = "painanim_saved_scene_range"   # the scene's (start, end) before the first bake


@dataclass
class Layer:
    """One NLA track to write: a stage's frames of a motion, on some bones.

    ``first``/``last`` are motion frame indices (inclusive); ``joints`` the joints whose
    rotations the strip keys (None: all) and ``locations`` those whose location it keys
    (None: the joints with position channels).  ``hold`` keeps the strip's last pose
    after its end (body stages stack in time, each above the previous one).
    """

    stage: str
    motion: Motion
    first: int
    last: int
    joints: list = None
    locations: list = None
    hold: bool = True


def is_owned(idblock) -> bool:
    """Whether ``idblock`` (an action or None) carries PainAnim's owner mark."""
    return idblock is not None and idblock.get(OWNER_KEY) == OWNER_VALUE


def owned_tracks(ob) -> list:
    """PainAnim's NLA tracks on ``ob``: named "PainAnim: ..." and holding only our actions."""
    ad = ob.animation_data
    if ad is None:
        return []
    out = []
    for t in ad.nla_tracks:
        if t.name.startswith(TRACK_PREFIX) and len(t.strips) and all(is_owned(s.action) for s in t.strips):
            out.append(t)
    return out


def keep_action(ob, action, slot) -> str:
    """Keep a new ``action`` made for ``ob`` (``slot`` its slot) without hiding anything:
    it becomes ``ob``'s active action when ``ob`` plays none and carries no PainAnim
    bake (the active action is evaluated on top of the NLA and would override it);
    otherwise it gets a fake user, so it survives save and reopen unassigned.  Returns
    what was done, as words for a report."""
    ad = ob.animation_data
    if (ad is None or ad.action is None) and not owned_tracks(ob) and SAVED_ACTION_KEY not in ob:
        ad = ad or ob.animation_data_create()
        ad.action = action
        ad.action_slot = slot
        return f"assigned as the active action of {ob.name}"
    action.use_fake_user = True
    playing = "the PainAnim bake" if owned_tracks(ob) else f"its active action {ad.action.name!r}"
    return (f"kept with a fake user, not assigned ({ob.name} keeps playing {playing}; choose it as Walk or "
            f"Reaction in the Pain tab or in the Action editor)")


def clear_owned(ob, scene=None) -> dict:
    """Remove PainAnim's tracks on ``ob`` and the actions only they used.

    Restores the active action and slot that the bake set aside, if nothing else was
    assigned since, and ``scene``'s frame range as it was before the first bake (when
    ``scene`` is given).  Returns counts ``{"tracks": n, "actions": m}``.  User data
    is never touched.
    """
    counts = clear_owned_tracks_only(ob)
    saved_range = ob.get(SAVED_RANGE_KEY)
    if saved_range is not None:
        if scene is not None:
            scene.frame_start, scene.frame_end = (int(v) for v in saved_range)
        del ob[SAVED_RANGE_KEY]
    ad = ob.animation_data
    if ad is None:
        return counts
    saved = ob.get(SAVED_ACTION_KEY)
    if saved is not None:
        if ad.action is None and isinstance(saved, bpy.types.Action):
            ad.action = saved
            handle = ob.get(SAVED_SLOT_KEY)
            for slot in saved.slots:
                if slot.handle == handle:
                    ad.action_slot = slot
        del ob[SAVED_ACTION_KEY]
        if SAVED_SLOT_KEY in ob:
            del ob[SAVED_SLOT_KEY]
    return counts


def _set_aside_active_action(ob) -> None:
    """The active action is evaluated on top of the NLA; park it (restored by clear)."""
    ad = ob.animation_data
    if ad.action is None:
        return
    if SAVED_ACTION_KEY not in ob:
        ob[SAVED_ACTION_KEY] = ad.action
        ob[SAVED_SLOT_KEY] = ad.action_slot.handle if ad.action_slot else -1
    ad.action = None


def write_layers(ob, rig: Rig, layers, *, frame_start: int = 1, action_prefix: str = "PainAnim") -> list:
    """Write each :class:`Layer` as its own action, slot, NLA track and strip.

    Tracks are stacked in the order given (first = bottom), named ``PainAnim: <stage>``;
    each strip covers its stage's scene frames and evaluates with REPLACE.  Any previous
    PainAnim tracks on ``ob`` are removed first.  Returns the new tracks.
    """
    ad = ob.animation_data or ob.animation_data_create()
    clear_owned_tracks_only(ob)
    _set_aside_active_action(ob)
    if SAVED_RANGE_KEY not in ob:
        # The bake may fit the scene's range to its result: Clear puts this back.
        sc = bpy.context.scene
        ob[SAVED_RANGE_KEY] = (sc.frame_start, sc.frame_end)
    tracks = []
    prev = ad.nla_tracks[-1] if len(ad.nla_tracks) else None
    for layer in layers:
        sub = layer.motion.frames(layer.first, layer.last + 1)
        f0 = frame_start + layer.first
        action, slot = write_motion(ob, sub, rig, action_name=f"{action_prefix}: {layer.stage}", frame_start=f0,
                                    rotation_mode="KEEP", assign=False, joints=layer.joints,
                                    locations=layer.locations)
        action["painanim_stage"] = layer.stage
        track = ad.nla_tracks.new(prev=prev) if prev is not None else ad.nla_tracks.new()
        track.name = TRACK_PREFIX + layer.stage
        strip = track.strips.new(layer.stage, int(f0), action)
        strip.action_slot = slot
        strip.blend_type = "REPLACE"
        strip.extrapolation = "HOLD_FORWARD" if layer.hold else "NOTHING"
        strip.use_auto_blend = False
        strip.blend_in = strip.blend_out = 0.0
        tracks.append(track)
        prev = track
    return tracks


def clear_owned_tracks_only(ob) -> dict:
    """Remove PainAnim's tracks and the actions only they used; keep a set-aside action."""
    counts = {"tracks": 0, "actions": 0}
    ad = ob.animation_data
    if ad is None:
        return counts
    actions = []
    for t in owned_tracks(ob):
        actions.extend(s.action for s in t.strips)
        ad.nla_tracks.remove(t)
        counts["tracks"] += 1
    for act in {a.name: a for a in actions}.values():
        if act.users == 0:
            bpy.data.actions.remove(act)
            counts["actions"] += 1
    return counts
