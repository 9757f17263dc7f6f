"""The report of a pain bake: what was chosen automatically and the quality figures
(docs/design.md §8, §9), as typed records.

``PainResult.report`` is a :class:`PainReport`.  ``to_dict`` / ``to_json`` give plain
JSON data (the batch command's ``--report``, the armature's stored last report);
``from_dict`` / ``from_json`` read it back and raise ValueError naming a missing or
unknown field, so a renamed field fails loudly instead of showing 0.  :func:`cached`
parses a stored JSON text once and hands back the same record while the text is the same
(a panel redraws often).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import typing
from dataclasses import dataclass, field

import numpy as np


def _plain(x):
    """``x`` as JSON data (numpy scalars and arrays, tuples and records converted)."""
    if dataclasses.is_dataclass(x):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x)
    return x


class _Record:
    """Plain-data conversion shared by the report's records."""

    def to_dict(self) -> dict:
        return _plain(self)

    def to_json(self, **kwargs) -> str:
        return json.dumps(self.to_dict(), **kwargs)

    @classmethod
    def from_dict(cls, data: dict):
        if not isinstance(data, dict):
            raise ValueError(f"{cls.__name__}: expected an object, got {type(data).__name__}")
        hints = typing.get_type_hints(cls)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown field {unknown[0]!r}")
        required = {f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
        missing = sorted(required - set(data))
        if missing:
            raise ValueError(f"{cls.__name__}: missing field {missing[0]!r}")
        return cls(**{k: _read(hints[k], v) for k, v in data.items()})

    @classmethod
    def from_json(cls, text: str):
        return cls.from_dict(json.loads(text))


def _read(hint, value):
    """``value`` (JSON data) as the type ``hint`` says: records and lists of records."""
    if isinstance(hint, type) and issubclass(hint, _Record):
        return None if value is None else hint.from_dict(value)
    args = typing.get_args(hint)
    records = [a for a in args if isinstance(a, type) and issubclass(a, _Record)]
    if records and typing.get_origin(hint) is not list:   # Optional[record]
        return None if value is None else records[0].from_dict(value)
    if typing.get_origin(hint) is list and args and isinstance(args[0], type) and issubclass(args[0], _Record):
        return [args[0].from_dict(v) for v in value]
    return value


@dataclass
class Transition(_Record):
    """One transition's pop figure: the result's largest joint jump around it over the
    largest source jump there (docs/design.md §8)."""

    kind: str
    frame: int
    frames: list          # [lo, hi]: the result frames measured
    jump: float
    walk_jump: float
    reaction_jump: float
    pop_ratio: float


@dataclass
class HandOptions(_Record):
    """How the reach was solved: the option that was kept and its figures."""

    swivel: str
    path: str
    reach_frames: int
    release_frames: int
    pop_ratio: list       # [reach, release]
    arm_swing_ratio: float


@dataclass
class PainSchedule(_Record):
    """The pain model and the frames it gave (docs/design.md §6)."""

    P0: float
    tau: float
    theta_lower: float
    theta_upper: float
    t_lower: float
    t_upper: float
    hit_result_frame: int
    lower_frame: int
    upper_frame: int


@dataclass
class LoopSummary(_Record):
    """The hurt loop's motion graph and walk (docs/design.md §5)."""

    nodes: int
    edges: int
    transitions_used: int
    worst_transition_cost: float
    d_threshold: float
    delta: float
    frames: int
    reference_frame: int
    end_frame: int
    exit_frame: int
    end_distance: float
    recovery_from: int | None
    recovery_join_frames: int
    tabu_violations: int
    seed: int
    frames_sha1: str


@dataclass
class EventSummary(_Record):
    """The reaction-clip event the timeline reacts to (docs/design.md §9); frames are
    the prepared reaction's (output rate)."""

    kind: str
    first: int
    last: int
    peak: int
    strength: float
    direction: str | None
    from_side: str | None
    posture: str | None


@dataclass
class StageQuality(_Record):
    """One body stage's feet, lean and travel figures and its sources' (docs/design.md §8;
    :mod:`painanim.quality`); lengths in the motion's unit, speeds per second."""

    stage: str
    first: int
    last: int
    floor: float | None            # median lowest stance point - the reaction's floor (None: no stance)
    floor_lowest: float | None     # the deepest stance frame's, likewise
    source_floor: float | None     # the floor of the source frames feeding the stage (the nearer clip's), likewise
    source_floor_lowest: float | None
    slide: float                   # worst stance slide
    source_slide: float | None     # ... of the clips feeding the stage (the larger)
    glide: float                   # mean glide speed of the most planted foot point
    source_glide: float | None
    lean: float                    # median forward trunk lean, degrees (negative: backward)
    travel_angle: float | None = None         # worst travel vs facing while walking, degrees
    source_travel_angle: float | None = None  # ... of the walk frames feeding it


@dataclass
class FrozenGroup(_Record):
    """A body group's longest still run while its sources move (docs/design.md §8)."""

    group: str
    seconds: float
    frame: int
    stage: str


@dataclass
class Boundary(_Record):
    """The largest joint acceleration around a stage's first frame and its sources'."""

    stage: str
    frame: int
    acceleration: float
    source_acceleration: float
    ratio: float


@dataclass
class Quality(_Record):
    """The animator's-eye figures (docs/design.md §8; definitions in :mod:`painanim.quality`).
    Lengths in the motion's unit; ``unit_scale`` is that unit per metre of a 1.7 m body."""

    unit_scale: float
    reaction_floor: float | None
    stages: list[StageQuality]
    frozen: list[FrozenGroup]
    head_clearance: float | None      # the reaching arm's least distance to the head sphere (negative: inside)
    head_inside_seconds: float
    torso_clearance: float | None
    torso_inside_seconds: float       # ... more than the margin inside the torso capsule
    release_wrist_speed: float | None
    source_wrist_speed: float | None
    release_ratio: float | None
    boundaries: list[Boundary]
    worst_boundary_ratio: float
    loop_repeats: int                 # 0.5 s windows of the loop that reappear later
    loop_repeat_frame: int | None
    walk_lean: float | None           # the walk clip's median forward lean while walking, degrees
    over_limit: list = field(default_factory=list)   # names of the figures over their limits

    def lines(self) -> list:
        """``(text, over its limit)`` for the sidebar: the figures in plain words, lengths
        in cm for a 1.7 m body."""
        cm = 100.0 / self.unit_scale
        bad = set(self.over_limit)
        flagged = lambda prefix: any(b == prefix or b.startswith(prefix + ":") for b in bad)  # noqa: E731
        out = []
        for key, flag, fmt in (("floor", "floor", lambda s: f"Floor: {s.floor * cm:+.1f} cm in {s.stage}"),
                               ("slide", "slide", lambda s: f"Foot slide: {s.slide * cm:.1f} cm in {s.stage}"),
                               ("glide", "glide", lambda s: f"Foot glide: {s.glide * cm:.0f} cm/s in {s.stage}"),
                               ("travel_angle", "travel",
                                lambda s: f"Walks {s.travel_angle:.0f} deg off its facing in {s.stage}")):
            rows = [s for s in self.stages if getattr(s, key) is not None]
            if rows:
                out.append((fmt(max(rows, key=lambda r: abs(getattr(r, key)))), flagged(flag)))
        if self.head_clearance is not None:
            out.append((f"Arm to head: {self.head_clearance * cm:+.1f} cm, inside {self.head_inside_seconds:.2f} s",
                        flagged("head")))
        frozen = max(self.frozen, key=lambda g: g.seconds, default=None)
        if frozen is not None:
            out.append((f"Longest still: {frozen.group.replace('_', ' ')} {frozen.seconds:.2f} s", flagged("frozen")))
        if self.release_ratio is not None:
            out.append((f"Release wrist: {self.release_ratio:.2f}x the clips'", flagged("release")))
        out.append((f"Stage boundaries: {self.worst_boundary_ratio:.2f}x the clips' acceleration", flagged("boundary")))
        out.append((f"Loop windows seen twice: {self.loop_repeats}", flagged("loop_repeat")))
        return out


@dataclass
class PainReport(_Record):
    """Everything ``make_it_hurt`` chose and measured.  Frames are result frames at
    ``fps`` unless a name says ``source``; lengths in the motion's unit."""

    fps: float
    settings: dict
    seconds: dict                     # where the time went, by stage (and the bake's write)
    reaction_range: list
    loop_range: list
    walk_range: list
    walk_start: int
    hit_frame: int
    hit_seconds: float
    hit_source_frame: int
    loop_reference_frame: int
    walk_cycle: list | None
    bone_length_error: float
    transitions: list[Transition]
    worst_pop_ratio: float
    pop_limit: float
    loop_back_to_back_repeats: int
    final_walk_error: float
    final_walk_frames: int
    hand: str
    hand_joints: list
    hand_options: HandOptions
    impact_bone: str
    impact_point: list
    palm_point: list
    stages: list
    stage_seconds: dict
    frames: int
    full_return_frame: int
    pain: PainSchedule
    loop: LoopSummary
    worst_frame_ratio: float | None = None
    worst_frame: int | None = None
    palm_error_max: float | None = None
    palm_error_contact: float | None = None
    held_frames: int | None = None
    unreachable_held_frames: int | None = None
    event: EventSummary | None = None   # None: reaction_range given, or no event found
    event_reason: str = ""              # why that event (or why none)
    events: list[EventSummary] = field(default_factory=list)  # the clip's hits, pushes, falls (numbered from 0)
    loop_material: str = ""             # stationary stretch / settled tail / given
    loop_source: str = ""               # which clip and span it loops, in words ("idle clip 'Idle', ...")
    loop_note: str = ""                 # what was done to make it loop, if anything
    impact_side: str = ""               # the side of the struck bone the hand goes to
    impact_side_reason: str = ""        # ... and why
    unit: str = ""                      # the motion's unit ("m" in Blender, "file" as read)
    figure_height: float = 0.0          # standing height of the result's figure, in that unit
    quality: Quality | None = None      # the animator's-eye figures (docs/design.md §8)

    def notices(self) -> list:
        """What an artist should look at, most important first: plain sentences (empty
        when the bake is clean).  Limits as in docs/design.md §8, lengths for a 1.7 m
        body."""
        out = []
        if self.event is None and self.event_reason.startswith("no hit"):
            out.append("No hit found in the reaction clip: it plays as it is")
        if self.worst_pop_ratio > self.pop_limit:
            worst = max(self.transitions, key=lambda tr: tr.pop_ratio)
            out.append(f"{worst.kind.replace('_', ' ').capitalize()} at frame {worst.frame} jumps "
                       f"{worst.pop_ratio:.1f}x faster than the clips around it (limit {self.pop_limit:g}x)")
        scale = 1.7 / self.figure_height if self.figure_height > 0 else None
        if scale is not None and (self.palm_error_max or 0.0) * scale > PALM_LIMIT_M:
            out.append(f"The palm misses the impact point by {self.palm_error_max * scale * 100:.1f} cm "
                       f"(for a 1.7 m body) on held frames")
        if self.unreachable_held_frames:
            out.append(f"The impact point is out of the arm's reach on {self.unreachable_held_frames} held frames")
        if "cannot hold" in self.impact_side_reason:
            out.append(self.impact_side_reason[0].upper() + self.impact_side_reason[1:])
        if self.loop_note:
            out.append("Hurt loop: " + self.loop_note)
        return out


PALM_LIMIT_M = 0.01   # the palm holds the impact point within 1 cm (1.7 m body)


@functools.lru_cache(maxsize=8)
def cached(text: str) -> PainReport | None:
    """The :class:`PainReport` stored as ``text`` (JSON), parsed once per distinct text;
    None for an empty text or one that is not a report."""
    if not text:
        return None
    try:
        return PainReport.from_json(text)
    except (ValueError, TypeError):
        return None
