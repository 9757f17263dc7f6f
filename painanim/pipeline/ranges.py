"""Which parts of the clips the timeline uses (docs/design.md §5, §9).

:func:`choose_ranges` reads the settings' frame ranges (source frames, at each clip's own
rate, or seconds from its first frame with ``range_unit = "seconds"``) or finds them: the
stationary stretch to loop (the longest stretch where the root barely moves), the hit
before it (:func:`detect_hit`), the walk's longest walking stretch and the frame it is
steady from, and the walk's gait cycle.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .. import contacts, events, motiongraph, roles
from ..motion import Motion
from ..settings import PainSettings
from . import walk as _walk

LOOP_MIN_SECONDS = 1.0     # the stationary stretch the hurt loop prefers
LOOP_SHORT_SECONDS = 0.4   # else the settled tail ends where a stationary stretch this long ends
LOOP_TAIL_SECONDS = 2.0    # the settled tail's length (longer than the graph's tabu window)
SETTLE_BACK_SECONDS = 1.0  # an automatic reaction end moves back at most this far to both feet down
STANDING_HEAD = 0.9        # ... to a frame with the head at least this share of its standing height


@dataclass(frozen=True)
class Ranges:
    """Frames (at the output rate) the timeline takes from each clip, inclusive."""

    reaction_first: int     # the hit: the reaction frame the impact blends into
    reaction_last: int
    loop_first: int         # the stationary stretch the hurt loop is made from
    loop_last: int
    loop_reference: int     # its first stationary frame: where the loop starts
    walk_first: int         # the walking stretch
    walk_last: int
    walk_start: int         # where the approach (and the restart) begin
    walk_cycle: tuple | None  # (a, b): the walk may jump from b to a + 1
    loop_material: str = "given"  # stationary stretch / short stationary stretch / settled tail / given
    event: events.Event | None = None  # the event reacted to (reaction_range left to the tool)
    event_reason: str = ""     # why that one
    events: tuple = ()         # the clip's hits, pushes and falls (what an event number counts)
    walk_given: bool = False   # the walk range is the user's, not the one found


def to_fps(frame, src_fps, dst_fps) -> int:
    """A frame number at ``src_fps`` as the nearest frame at ``dst_fps``."""
    return int(round(frame * dst_fps / src_fps))


def detect_hit(reaction: Motion, loop_first: int, world=None, earliest: int = 0) -> int:
    """The frame of the hit: where the head drops fastest relative to the pelvis.

    Searched between 6 s and 2 s before the stationary stretch (a hit throws the head
    before the character staggers and comes to rest); the head's height above the
    root-motion joint, smoothed over 0.1 s, falling fastest over 0.2 s marks it.
    ``world`` may pass ``reaction.forward_kinematics()``; the hit is not before
    ``earliest``.  Does not mutate ``reaction``.
    """
    fps = reaction.fps
    p = reaction.world_positions() if world is None else world[0]
    head = roles.detect(reaction.skeleton).index("head", reaction.skeleton)
    if head is None:
        head = len(reaction.skeleton) - 1
    u = reaction.up_index
    rel = p[:, head, u] - p[:, reaction.hips_index(), u]
    k = max(1, int(round(0.1 * fps)))
    rel = np.convolve(np.pad(rel, (k, k), mode="edge"), np.ones(k) / k, mode="same")[k:-k]
    lag = max(1, int(round(0.2 * fps)))
    drop = np.full(len(rel), -np.inf)
    drop[lag:] = rel[:-lag] - rel[lag:]
    lo = max(lag, loop_first - int(round(6.0 * fps)), earliest + lag)
    hi = max(lo + 1, loop_first - int(round(2.0 * fps)))
    if hi <= lo or lo >= len(rel):
        return max(earliest, min(loop_first - 1, loop_first - int(round(3.0 * fps))))
    return int(lo + np.argmax(drop[lo:hi]) - lag)


def clip_range(value, name: str, src_fps: float, fps: float, num_frames: int, src_frames: int,
               seconds: bool = False) -> tuple:
    """A settings range (source frames at ``src_fps`` of a clip of ``src_frames`` frames,
    or with ``seconds`` times from its first frame) at the output rate, where the clip
    has ``num_frames`` frames: checked against the clip's real span, then mapped to the
    nearest output frames (a range ending on the clip's last frame, or in seconds less
    than a source frame after it, ends on the last output frame, whatever the two rates:
    a clip resampled on import may end up to a frame before the file's duration).
    Raises ValueError naming the setting and the clip's span."""
    last_src = src_frames - 1
    span = f"frames 0 .. {last_src} at {src_fps:g} fps, 0 .. {last_src / src_fps:.6g} s"
    if seconds:
        # up to the clip's end: a resampled clip's last frame may fall up to a frame before it
        if not (0 <= value[0] < value[1] and value[1] * src_fps < last_src + 1 - 1e-6):
            raise ValueError(f"setting {name!r}: {list(value)} seconds are not a range inside the clip ({span})")
        src = [min(float(x) * src_fps, last_src) for x in value]
        shown = f"{list(value)} seconds"
    else:
        if not 0 <= value[0] < value[1] <= last_src:
            raise ValueError(f"setting {name!r}: frames {list(value)} are not a range inside the clip ({span})")
        src, shown = value, f"frames {list(value)} (at {src_fps:g} fps)"
    first, last = (min(to_fps(f, src_fps, fps), num_frames - 1) for f in src)
    if not first < last:
        raise ValueError(f"setting {name!r}: {shown} are less than one frame apart at the output rate "
                         f"({fps:g} fps)")
    return first, last


def _event_span(R: Motion, fps: float, evs: list, number: int | None) -> tuple:
    """``(first, last, event, reason, rest_from)``: the reaction to event ``number`` of
    :func:`events.reactable` (None: the one :func:`events.choose` picks; ``event`` None
    and the whole clip when it finds none) and the frame from which it may come to rest
    (:func:`events.settle_from`).  Raises ValueError naming ``reaction_event`` when the
    clip has no such event."""
    if number is None:
        i, why = events.choose(evs, fps)
    else:
        pick = events.reactable(evs)
        if number >= len(pick):
            raise ValueError(f"setting 'reaction_event': {number} is not an event of the reaction clip, which has "
                             f"{len(pick)} (hits, pushes and falls, numbered from 0)")
        i, why = evs.index(pick[number]), f"event {number} chosen in the settings"
    if i is None:
        return 0, R.num_frames - 1, None, why, None
    first, last = events.reaction_span(evs, i, R.num_frames, fps)
    return first, last, evs[i], why, events.settle_from(evs, i, last)


def settled_end(R: Motion, first: int, last: int, world=None) -> int:
    """The frame an automatic reaction range ends on, in ``first .. last`` (no further
    back than ``SETTLE_BACK_SECONDS``), with the head at least ``STANDING_HEAD`` of its
    standing height (:func:`events.signals`): the last frame where both feet are flat
    on the floor (heel and toe planted, :func:`contacts.foot_contacts`), else the last
    where both are planted (heel or toe), else ``last`` (also when the skeleton has no
    feet by role).  The walk-off blends the legs out of the reaction's last pose, held:
    a clip that ends mid-step (the boxer walks away as he gets up) would hand it a foot
    in mid-swing that stops dead in one frame, or one heel-up that the walk's planted
    foot drags (docs/design.md §9).  Does not mutate ``R``."""
    first = max(int(first), int(last) - int(round(SETTLE_BACK_SECONDS * R.fps)))
    if first >= last:
        return int(last)
    world = world if world is not None else R.forward_kinematics()
    try:
        feet = contacts.foot_contacts(R, world)
    except ValueError:
        return int(last)
    up = events.signals(R, world).head[first:last + 1] >= STANDING_HEAD
    for ok in ((feet.heel & feet.toe).all(axis=1), feet.planted.all(axis=1)):
        at = np.flatnonzero(ok[first:last + 1] & up)
        if len(at):
            return int(first + at[-1])
    return int(last)


def _settled_span_end(R: Motion, evs: list, last: int, lo: int, world) -> int:
    """:func:`settled_end` of an automatic reaction range ending on ``last``, searched
    from ``lo`` (after the loop and where the body may rest) once the body is rising
    (from the start of its last get-up there): the loop and what it is made of stay as
    found, only the recovery after it is cut."""
    ups = [x.first for x in evs if x.kind == "get_up" and lo <= x.last <= last]
    return settled_end(R, max([lo] + ups), last, world)


def _event_within(evs: list, fps: float, first: int, last: int) -> tuple:
    """``(event, reason)``: the event :func:`events.choose` picks among those that peak
    in ``first .. last`` (a range the user gave: the hit stays its first frame; the
    event tells which side the blow came from)."""
    evs = [e for e in evs if first <= e.peak <= last]
    i, why = events.choose(evs, fps)
    return (None if i is None else evs[i]), f"reaction_range given; in it, {why}"


def _loop_material(R: Motion, search: tuple, fps: float, world) -> tuple:
    """``(first, last, kind)``: what the hurt loop is made of, inside ``search``
    (frames ``start .. stop-1``): the longest stationary stretch of ``LOOP_MIN_SECONDS``
    and of the graph's tabu window plus ``LOOP_SHORT_SECONDS`` (a shorter one has no
    frame to jump back to), else the window's settled tail: its last
    ``LOOP_TAIL_SECONDS``, ending where a shorter stationary stretch
    (``LOOP_SHORT_SECONDS``) ends if there is one (a short hit or a stumble comes to
    rest there; the loop replays its small sway)."""
    # a stretch the graph can jump back in: longer than its tabu window by a short stretch
    need = max(LOOP_MIN_SECONDS, motiongraph.TABU_SECONDS + LOOP_SHORT_SECONDS)
    try:
        first, last = motiongraph.longest_stationary_stretch(R, need, search=search, world=world)
        return first, last, "stationary stretch"
    except ValueError:
        pass
    start, stop = search[0] or 0, search[1]
    try:
        _, end = motiongraph.longest_stationary_stretch(R, LOOP_SHORT_SECONDS, search=search, world=world)
    except ValueError:
        end = stop - 1
    tail = max(2, int(round(LOOP_TAIL_SECONDS * fps)))
    end = max(end, min(stop - 1, start + tail - 1))
    return max(start, end - tail + 1), end, "settled tail"


def _reaction_ranges(R: Motion, s: PainSettings, src_fps: float, fps: float, world, src_frames: int,
                     blend: int) -> dict:
    """The hit, the reaction's end, the loop and what it is made of, the event.  A
    reaction or loop range given that is the one found (alone or with the other found
    too) is used as found: the same hit, loop material and event, so locking the ranges
    a bake shows bakes the same."""
    evs = events.analyze(R, world)
    seconds = s.range_unit == "seconds"
    given = {name: clip_range(getattr(s, name), name, src_fps, fps, R.num_frames, src_frames, seconds)
             for name in ("reaction_range", "loop_range") if getattr(s, name) is not None}
    if given:
        try:
            found = _ranges_of(R, evs, s.reaction_event, None, None, fps, world, blend)
        except ValueError:
            found = None
        if found is not None and all(given[name] == found[key] for name, key in
                                     (("reaction_range", "reaction"), ("loop_range", "loop")) if name in given):
            return found
    return _ranges_of(R, evs, s.reaction_event, given.get("reaction_range"), given.get("loop_range"), fps, world,
                      blend)


def _ranges_of(R: Motion, evs: list, event_number, reaction: tuple | None, loop: tuple | None, fps: float, world,
               blend: int) -> dict:
    """:func:`_reaction_ranges` of the output-rate ranges ``reaction`` and ``loop``
    (None: found)."""
    rest_from = None
    if reaction is not None:
        r_first, r_last = reaction
        earliest = r_first
        event, why = _event_within(evs, fps, r_first, r_last)
    else:
        earliest, r_last, event, why, rest_from = _event_span(R, fps, evs, event_number)
        r_first = None
    if loop is not None:
        l_first, l_last = loop
        kind = "given"
    else:
        start = r_first + int(round(1.0 * fps)) if r_first is not None else (earliest or None)
        if rest_from is not None:
            # from where the body may come to rest, but never less than a tail's length
            # (a short hit that ends mid-stagger loops its last seconds)
            tail = int(round(LOOP_TAIL_SECONDS * fps))
            start = max(start or 0, min(rest_from, r_last + 1 - tail))
        l_first, l_last, kind = _loop_material(R, (start, r_last + 1), fps, world)
    if r_first is None and kind == "settled tail" and event is not None:
        r_first = max(earliest, event.first)   # a short reaction: the event is the hit
    if r_first is None:
        r_first = detect_hit(R, l_first, world, earliest)
    if kind != "given" and l_first <= r_first + blend:
        # The blend into the reaction comes first: a shorter tail or stretch (a clip that is
        # still from its first frame, with no hit found, loops after the blend).
        l_first = r_first + blend + 1
    if reaction is None:   # an automatic end: both feet down, after the loop and the get-up
        r_last = _settled_span_end(R, evs, r_last, max(l_last + 1, rest_from or 0), world)
    if not (r_first < l_first < l_last <= r_last):
        name = "loop_range" if loop is not None else "reaction_range"
        raise ValueError(f"setting {name!r}: the loop range must lie after the hit and inside the reaction "
                         f"range (hit {r_first}, loop {l_first}-{l_last}, last {r_last}, frames at {fps:g} fps)")
    return dict(r_first=r_first, r_last=r_last, l_first=l_first, l_last=l_last, material=kind, event=event,
                reason=why, events=tuple(events.reactable(evs)), reaction=(r_first, r_last), loop=(l_first, l_last))


def _loop_reference(R: Motion, l_first: int, l_last: int, fps: float, world, material: str) -> int:
    """The loop starts on its reference posture, the first stationary frame of its range
    (its first frame when the material is a settled tail, which need not be still)."""
    if material == "settled tail":
        return l_first
    still = motiongraph.stationary_frames(R, world=world)[l_first:l_last + 1]
    if not still.any():
        raise ValueError(f"setting 'loop_range': no stationary frame in {l_first}..{l_last} (at {fps:g} fps)")
    return l_first + int(np.argmax(still))


def _walk_ranges(W: Motion, s: PainSettings, src_fps: float, fps: float, src_frames: int) -> tuple:
    """``(first, last, start, cycle, given)`` of the walk: a range given starts where
    it begins (``given`` True), unless it is the one found, which starts where it is
    steady, as found (locking the range a bake shows bakes the same)."""
    if s.walk_range is None:
        found = w_first, w_last = _walk.walking_range(W)
    else:
        w_first, w_last = clip_range(s.walk_range, "walk_range", src_fps, fps, W.num_frames, src_frames,
                                     s.range_unit == "seconds")
        try:
            with warnings.catch_warnings():   # what the default range would leave out is not news here
                warnings.simplefilter("ignore")
                found = _walk.walking_range(W)
        except ValueError:   # a walk that never moves has no stretch to find
            found = None
    given = (w_first, w_last) != found
    w_start = w_first if given else _walk.steady_start(W, w_first, w_last)
    cycle = _walk.walk_cycle(W, w_first, w_last)
    if cycle is not None and w_start > cycle[1] - max(2, int(round(_walk.WALK_CYCLE_SECONDS * fps))):
        w_start = w_first  # a walk that only gets steady at its very end: use it all
    return w_first, w_last, w_start, cycle, given


def choose_ranges(W: Motion, R: Motion, s: PainSettings, fps: float, *, walk_source: Motion, reaction_source: Motion,
                  reaction_world, blend: int) -> Ranges:
    """The :class:`Ranges` of the prepared clips ``W`` and ``R`` (output rate); the
    settings' ranges are in frames of ``walk_source`` / ``reaction_source`` (the clips as
    given, at their own rates); ``blend`` is the impact's blend (frames), which a loop
    made of a settled tail starts after.  Raises ValueError naming the setting when a
    range does not fit.  Mutates nothing."""
    r = _reaction_ranges(R, s, reaction_source.fps, fps, reaction_world, reaction_source.num_frames, blend)
    ref = _loop_reference(R, r["l_first"], r["l_last"], fps, reaction_world, r["material"])
    w_first, w_last, w_start, cycle, walk_given = _walk_ranges(W, s, walk_source.fps, fps, walk_source.num_frames)
    return Ranges(reaction_first=r["r_first"], reaction_last=r["r_last"], loop_first=r["l_first"],
                  loop_last=r["l_last"], loop_reference=ref, walk_first=w_first, walk_last=w_last, walk_start=w_start,
                  walk_cycle=cycle, loop_material=r["material"], event=r["event"], event_reason=r["reason"],
                  events=r["events"], walk_given=walk_given)
