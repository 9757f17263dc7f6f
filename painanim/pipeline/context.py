"""What every stage reads (:class:`Context`) and what each returns (:class:`StagePart`).

A stage is a function ``build(ctx, ...) -> <its result>`` in a module of its own; its
result holds a :class:`StagePart` (its name, frames and source frames) and whatever a
later stage needs from it, as named fields.  Nothing is mutated after it is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import contacts, resample, retarget, roles
from ..motion import Motion
from ..settings import PainSettings
from .ranges import Ranges, choose_ranges
from .schedule import Schedule
from .sources import SourceFrames


@dataclass(frozen=True)
class Context:
    """The prepared clips (one skeleton, one space, the output rate), the settings, the
    chosen ranges and the frame schedule."""

    settings: PainSettings
    fps: float
    walk: Motion                 # the walk clip, prepared
    reaction: Motion             # the reaction clip, prepared (unaligned)
    reaction_world: tuple        # reaction.forward_kinematics()
    reaction_source_fps: float   # the reaction clip's own rate (for the report)
    ranges: Ranges
    schedule: Schedule
    floor_offset: float = 0.0    # how far the walk was moved up onto the reaction's floor
    idle: object = None          # idle.IdleMaterial: the idle clip the loop is made from (None: the reaction's)


class Stage(NamedTuple):
    """A stage of the timeline: result frames ``first .. last``, inclusive (``last =
    first - 1`` for an empty stage)."""

    name: str
    first: int
    last: int


@dataclass(frozen=True)
class StagePart:
    """One body stage's frames: ``motion`` (None when the stage is empty) and where each
    frame comes from."""

    name: str
    motion: Motion | None
    sources: SourceFrames

    @property
    def num_frames(self) -> int:
        return len(self.sources)


def _rest(target: Motion):
    """The target's local rotations on its tallest frame (head highest above the lowest
    joint) when its all-identity rest is not a standing pose (LaFAN1), else None: the
    retarget reads bone twist from it (docs/design.md §10), so the retargeted clip's
    limbs turn about their axes as the target's own do and the blends between them do
    not pass through half-turned bones."""
    if retarget.rest_is_upright(target.skeleton):
        return None
    head = roles.detect(target.skeleton).index("head", target.skeleton)
    pos, up = target.forward_kinematics()[0], target.up_index
    tall = (pos[:, head] if head is not None else pos.max(axis=1))[:, up] - pos[..., up].min(axis=1)
    return target.rotations[int(np.argmax(tall))]


def onto_output(clip: Motion, target: Motion) -> Motion:
    """``clip`` on ``target``'s skeleton (retargeted as the walk is, with :func:`_rest`
    of ``target``; as it is when the structures match), at ``target``'s frame rate."""
    if not clip.skeleton.same_structure(target.skeleton):
        clip = retarget.retarget(clip, target.skeleton, target_rest=_rest(target))
    return resample.resample(clip, target.fps)


def same_space(walk: Motion, reaction: Motion, settings: PainSettings) -> tuple:
    """``(walk, reaction, fps)``: both clips on one skeleton, in one space, at the output
    frame rate.  Raises ValueError when their spaces differ."""
    if walk.up != reaction.up or walk.unit != reaction.unit:
        raise ValueError(f"the clips are in different spaces (walk {walk.up} up, {walk.unit}; reaction "
                         f"{reaction.up} up, {reaction.unit}); convert both (e.g. space.to_blender) first")
    if not walk.skeleton.same_structure(reaction.skeleton):
        if settings.skeleton == "reaction":
            walk = retarget.retarget(walk, reaction.skeleton, target_rest=_rest(reaction))
        else:
            reaction = retarget.retarget(reaction, walk.skeleton, target_rest=_rest(walk))
    fps = settings.fps or reaction.fps
    return resample.resample(walk, fps), resample.resample(reaction, fps), float(fps)


def prepare(walk: Motion, reaction: Motion, settings: PainSettings, prepared: tuple) -> Context:
    """The :class:`Context` of the source clips ``walk`` and ``reaction`` (their frame
    rates index the settings' ranges) given ``prepared = same_space(...)``."""
    W, R, fps = prepared
    world = R.forward_kinematics()
    schedule = Schedule.from_settings(settings, fps)
    ranges = choose_ranges(W, R, settings, fps, walk_source=walk, reaction_source=reaction, reaction_world=world,
                           blend=schedule.blend)
    # One floor (docs/design.md §8): the walk, measured where it walks, moves onto the
    # reaction's floor, so feet in stance are at one height in every stage.
    walking = W.frames(ranges.walk_first, ranges.walk_last + 1)
    offset = contacts.floor_height(R, world) - contacts.floor_height(walking)
    W = contacts.lift(W, offset)
    return Context(settings=settings, fps=fps, walk=W, reaction=R, reaction_world=world,
                   reaction_source_fps=reaction.fps, ranges=ranges, schedule=schedule, floor_offset=offset)
