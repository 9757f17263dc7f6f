"""PainSettings: every knob of the pain timeline, declared once.

Each field carries its description in ``dataclasses.field(metadata=...)``: the words an
artist reads (label, tooltip with its unit), its kind and unit, its limits, its choices,
the sidebar section it is drawn in and, for a field that may be None, what None does
("automatic").  The Blender side (``operators/props.py``, ``panels/sidebar.py``) and the
batch command's JSON are built from that metadata, so a new field is one declaration
here.  Times are in seconds and lengths in the motion's own unit (metres in Blender and
in the batch command's settings); frame numbers index a clip from 0.  Defaults give a
believable result on the sample clips (the CMU walk and the boxing hit/fall/get-up clip).
Kept apart from the pipeline so it can be listed and validated without running anything.

Validation (docs/design.md §11) is this one layer: :meth:`PainSettings.validate` (and
:meth:`PainSettings.from_dict`, for plain data) checks each field's type (a bool is not a
number, 1.5 is not a seed), finiteness and limits from its metadata, then the fields
together: ``theta_upper`` below ``theta_lower``, and the result's length, derived from
the pain and the times, within ``MAX_RESULT_SECONDS`` (and ``MAX_RESULT_FRAMES`` at the
output rate), so the pipeline is never asked for a result without bound.  It raises only
ValueError, naming the field, the value and what is allowed.

Metadata keys (see :func:`setting`): ``kind`` ("number", "integer", "choice", "text",
"vector", "frames"), ``label``, ``description``, ``section``, and as they apply ``unit``
("seconds", "length", "factor", "frames"), ``min``/``max`` (inclusive, what
:meth:`PainSettings.validate` enforces), ``soft_min``/``soft_max`` (the usual span, for
sliders), ``items`` ((value, label, description) triples), ``auto`` (what None means; its
presence makes the field optional), ``custom`` (the value a UI offers when one switches
the automatic behaviour off), ``switch`` ((property name, label) of that switch in
Blender), ``blank`` (for text: what an empty entry means), ``search`` (for text: the
armature collection the entry is picked from), ``props`` and ``clip`` (for frame ranges:
the Blender properties of the first and last frame, and which clip they index),
``vector`` ("point" or "xyz"), ``decided_by`` (set by the host, not by the user).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from dataclasses import dataclass

CURVE_ITEMS = (
    ("ease_in_out", "Ease In Ease Out", "Slow out of the first clip and slow into the second"),
    ("linear", "Linear", "Constant blend speed"),
    ("sine", "Sine", "Fast start, slow end"),
    ("parabolic", "Parabolic", "Slow start, fast end"),
)
HAND_ITEMS = (
    ("right", "Right", "The right hand reaches for the impact point"),
    ("left", "Left", "The left hand reaches for the impact point"),
    ("auto", "Automatic", "The hand on the side the blow came from (else the nearer one), or the other if it "
     "holds the struck side better"),
)
ALIGN_ITEMS = (
    ("ground", "Ground + Heading", "Align on the ground plane and turn to the same heading"),
    ("xyz", "Full Translation", "Translate so the roots coincide in all three axes"),
    ("none", "None", "Do not move the second clip"),
)
SKELETON_ITEMS = (
    ("reaction", "Reaction", "The result uses the reaction clip's skeleton; the walk is retargeted onto it"),
    ("walk", "Walk", "The result uses the walk clip's skeleton; the reaction is retargeted onto it"),
)
CURVE_KINDS = tuple(v for v, _, _ in CURVE_ITEMS)
HANDS = tuple(v for v, _, _ in HAND_ITEMS)
ALIGN_MODES = tuple(v for v, _, _ in ALIGN_ITEMS)

# Sections of the settings, in the order a UI shows them: (key, title).
SECTIONS = (("clips", "Clips"), ("impact", "Impact"), ("timing", "Pain and Timing"), ("blending", "Blending"),
            ("hand", "Hand"), ("loop", "Hurt Loop"), ("output", "Output"))

MAX_SECONDS = 600.0          # the longest any one time setting may be (10 minutes)
MAX_LENGTH = 1.0e4           # largest point coordinate, radius or arc (motion units)
MAX_POSTURE_DISTANCE = 1.0e6  # largest posture distance (motion units summed over joints)
MAX_FRAME = 1048574          # largest clip frame a range may name (Blender's last frame)
MAX_SEED = 2 ** 31 - 1
MAX_EVENT = 10000            # largest event number a setting may name
MAX_NAME = 256               # longest bone name or role
# The result's budget: what the settings ask for beyond the reaction clip's own frames (the
# approach, the hurt loop, the returns, the final walk; see PainSettings.result_parts).
MAX_RESULT_SECONDS = 600.0
MAX_RESULT_FRAMES = 36000    # at the output rate: 10 minutes at 60 fps, 5 minutes at 120 fps
KINDS = ("number", "integer", "choice", "text", "vector", "frames")


def setting(default, kind: str, *, label: str, description: str, section: str, **meta):
    """A ``dataclasses.field`` with ``default`` and the metadata described in the module
    docstring (``kind``, ``label``, ``description``, ``section`` and any of the optional
    keys).  Raises ValueError for an unknown kind or section."""
    if kind not in KINDS:
        raise ValueError(f"unknown setting kind {kind!r}; expected one of {', '.join(KINDS)}")
    if section not in dict(SECTIONS):
        raise ValueError(f"unknown settings section {section!r}; expected one of {', '.join(dict(SECTIONS))}")
    meta.update(kind=kind, label=label, description=description, section=section)
    return dataclasses.field(default=default, metadata=meta)


def _seconds(default, label, description, section, *, lo=0.0, hi=MAX_SECONDS, **meta):
    return setting(default, "number", label=label, description=description + ", in seconds", section=section,
                   unit="seconds", min=lo, max=hi, **meta)


def _factor(default, label, description, *, lo, hi, **meta):
    return setting(default, "number", label=label, description=description, section="timing", unit="factor",
                   min=lo, max=hi, **meta)


_LENGTH = " (a length: metres in Blender)"


@dataclass
class PainSettings:
    """Parameters of ``painanim.pipeline.make_it_hurt`` (docs/design.md §9)."""

    # -- what was hit -------------------------------------------------------------
    impact_bone: str = setting(
        "head", "text", label="Impact Bone", section="impact", search="bones",
        blank="the head, found by its name",
        description="Bone that was hit: a bone name or a body part (head, chest, forearm_l, ...)")
    impact_point: tuple | None = setting(
        None, "vector", label="Impact Point", section="impact", unit="length", vector="point",
        min=-MAX_LENGTH, max=MAX_LENGTH, soft_min=-1.0, soft_max=1.0, custom=(0.0, 0.0, 0.0),
        switch=("use_impact_point", "Custom Point"), auto="the back of the head, at the head radius",
        description="Point of impact in the impact bone's rest frame (the armature's axes, from the bone's "
                    "head)" + _LENGTH + "; set it from the 3D cursor with Set Impact from Cursor")
    head_radius: float | None = setting(
        None, "number", label="Head Radius", section="impact", unit="length",
        min=1.0e-4, max=MAX_LENGTH, soft_min=0.01, soft_max=1.0, custom=0.1,
        switch=("use_head_radius", "Custom Head Radius"),
        auto="the larger of half the head bone's End Site and 5.5 % of the body's rest height",
        description="Radius of the head: the automatic impact point lies on its back" + _LENGTH)
    hand: str = setting(
        "auto", "choice", label="Hand", section="impact", items=HAND_ITEMS,
        description="Which hand reaches for the impact point")

    # -- which parts of the clips -------------------------------------------------------
    reaction_range: tuple | None = setting(
        None, "frames", label="Reaction Frames", section="clips", unit="frames", min=0, max=MAX_FRAME,
        clip="reaction", props=("reaction_start", "reaction_end"), custom=(1, 250),
        switch=("use_reaction_range", "Reaction Range"),
        auto="from the hit (found by the strongest jolt of the head before the character comes to rest) "
             "to the end of the clip",
        description="First and last frame of the reaction clip to use")
    reaction_event: int | None = setting(
        None, "integer", label="Event", section="clips", min=0, max=MAX_EVENT, custom=0,
        switch=("use_reaction_event", "Pick Event"),
        auto="the first hit or push whose recovery is in the clip",
        description="Which of the reaction clip's hits, pushes and falls the character reacts to, counted from 0 in "
                    "time order (the Last Bake box lists them); used when the reaction frames are automatic")
    loop_range: tuple | None = setting(
        None, "frames", label="Loop Frames", section="loop", unit="frames", min=0, max=MAX_FRAME,
        clip="reaction", props=("loop_start", "loop_end"), custom=(1, 100),
        switch=("use_loop_range", "Loop Range"),
        auto="the longest stretch where the character barely moves (standing, sitting or lying)",
        description="First and last frame of the reaction clip's still stretch that the hurt loop plays over")
    walk_range: tuple | None = setting(
        None, "frames", label="Walk Frames", section="clips", unit="frames", min=0, max=MAX_FRAME,
        clip="walk", props=("walk_start", "walk_end"), custom=(1, 250),
        switch=("use_walk_range", "Walk Range"), auto="its longest steady walking stretch",
        description="First and last frame of the walk clip to use")
    idle_range: tuple | None = setting(
        None, "frames", label="Idle Frames", section="clips", unit="frames", min=0, max=MAX_FRAME,
        clip="idle", props=("idle_start", "idle_end"), custom=(1, 100),
        switch=("use_idle_range", "Idle Range"), auto="the whole idle clip",
        description="First and last frame of the idle clip that the hurt loop plays over (with an idle clip)")
    range_unit: str = setting(
        "frames", "choice", label="Ranges In", section="clips",
        items=(("frames", "Frames", "Ranges are frames of each clip, counted from its first frame"),
               ("seconds", "Seconds", "Ranges are times in seconds from each clip's first frame (any fraction)")),
        description="Whether the walk, reaction and loop ranges are frames or seconds of their clips")
    walk_off_heading: str = setting(
        "clip", "choice", label="Walk Off", section="clips",
        items=(("clip", "As in the Clip", "The walk restarts facing the way the hurt pose faces and follows the "
                "walk clip's own heading"),
               ("approach", "Keep the Approach's", "The character turns, while it starts walking, onto the way it "
                "came, whichever way it ended up facing")),
        description="Which way the character walks off after the pain")
    approach_seconds: float = _seconds(1.5, "Approach", "Walking before the hit", "timing", soft_max=10.0)

    # -- pain and its decay (docs/design.md §6) -----------------------------------------
    pain_strength: float = _factor(
        1.0, "Pain", "How much it hurts right after the hit, a number without unit (1 by default; Legs Walk At "
        "and Let Go At are on the same scale): more pain keeps the character hurt longer",
        lo=0.01, hi=100.0, soft_max=5.0)
    pain_decay: float = _seconds(
        8.0, "Decay", "How fast the pain fades: the time it takes to fall to about a third", "timing",
        lo=0.05, soft_max=30.0)
    theta_lower: float = _factor(
        0.4, "Legs Walk At", "Pain level (same scale as Pain) below which the legs start walking again while "
        "the upper body still hurts", lo=0.001, hi=100.0, soft_max=1.0)
    theta_upper: float = _factor(
        0.2, "Let Go At", "Pain level (same scale as Pain, below Legs Walk At) below which the hand lets go "
        "and the upper body walks again", lo=0.001, hi=100.0, soft_max=1.0)
    stationary_seconds: float | None = _seconds(
        None, "Loop Time", "How long the character stays in the hurt loop", "timing", lo=0.01, soft_max=60.0,
        custom=4.0, switch=("use_stationary_time", "Fixed Loop Time"),
        auto="until the pain, counted from the hit, falls to Legs Walk At, and at least Min Loop")
    min_loop_seconds: float = _seconds(
        1.0, "Min Loop", "Shortest hurt loop when its length comes from the pain: a reaction that takes "
        "longer than the pain to come to rest still rests this long", "timing", soft_max=10.0)
    min_lower_return_seconds: float = _seconds(
        1.0, "Min Limp", "Shortest time the legs walk while the upper body still hurts (otherwise until "
        "the pain falls to Let Go At)", "timing", soft_max=10.0)

    # -- blending (docs/design.md §2, §3) --------------------------------------------------
    blend_curve: str = setting(
        "ease_in_out", "choice", label="Curve", section="blending", items=CURVE_ITEMS,
        description="Interpolation curve of the clip blends")
    blend_seconds: float = _seconds(
        0.3, "Blend", "Length of the blend from the walk into the reaction", "blending", hi=10.0, soft_max=2.0)
    align: str = setting(
        "ground", "choice", label="Alignment", section="blending", items=ALIGN_ITEMS,
        description="How the clips are aligned before blending")
    feet: str = setting(
        "planted", "choice", label="Feet", section="blending", items=(
            ("planted", "Planted", "A foot planted in the clips stays planted through the blends (leg IK)"),
            ("blended", "As Blended", "The legs as the blends make them: a planted foot may slide")),
        description="Whether feet planted in the clips are kept planted where the clips are blended")
    return_seconds: float = _seconds(
        1.0, "Return Blend", "Length of each partial blend back into the walk (legs, then upper body)",
        "blending", hi=10.0, soft_max=3.0)
    walk_restart_seconds: float = _seconds(
        1.5, "Walk Restart", "How slowly the walk starts again: the time for its speed to ramp up to full",
        "timing", hi=60.0, soft_max=5.0)
    final_walk_seconds: float = _seconds(
        2.0, "Final Walk", "Plain walk at the end, after the upper body is back and the hand has let go",
        "timing", soft_max=10.0)

    # -- the hand (docs/design.md §4) --------------------------------------------------------
    hand_delay_seconds: float = _seconds(
        0.15, "Reach Delay", "Time from the hit to the start of the reach", "hand", hi=10.0)
    hand_seconds: float = _seconds(
        0.5, "Reach Time", "Duration of the reach and of the release (either is made longer where the arm "
        "would otherwise move much faster than the body around it)", "hand", hi=10.0, soft_max=2.0)
    hunch: float = setting(
        1.0, "number", label="Hunch", section="hand", unit="factor", min=0.0, max=3.0, soft_max=2.0,
        description="How far the trunk bends around the struck spot while the character walks off in pain, "
                    "easing as the pain fades (1: about 15 degrees of lean at the first steps; 0: upright)")
    hand_curve: str = setting(
        "ease_in_out", "choice", label="Reach Curve", section="hand", items=CURVE_ITEMS,
        description="Interpolation curve of the reach and release")
    arc: tuple | None = setting(
        None, "vector", label="Arc", section="hand", unit="length", vector="xyz", min=0.0, max=MAX_LENGTH,
        soft_max=0.5, custom=(0.12, 0.12, 0.08), switch=("use_arc", "Custom Arc"),
        auto="a fraction of the character's height",
        description="How far the hand swings away from the body on its way: forward, outward, up" + _LENGTH)

    # -- the hurt loop (docs/design.md §5) ---------------------------------------------------
    loop_delta: float | None = setting(
        None, "number", label="Pose Limit", section="loop", unit="length", min=0.0, max=MAX_POSTURE_DISTANCE,
        soft_max=10.0, custom=1.0, switch=("use_loop_delta", "Custom Pose Limit"),
        auto="from the stretch's own postures",
        description="The hurt loop keeps only poses this close to its first pose: how far the joints may be from "
                    "where they are in that pose, added up over all joints" + _LENGTH)
    loop_threshold: float | None = setting(
        None, "number", label="Jump Limit", section="loop", unit="length", min=0.0, max=MAX_POSTURE_DISTANCE,
        soft_max=10.0, custom=0.5, switch=("use_loop_threshold", "Custom Jump Limit"),
        auto="from the stretch's own postures",
        description="The hurt loop may jump between two poses only when they are this close: the joints' "
                    "distances added up over all joints" + _LENGTH)
    loop_blend_frames: int = setting(
        6, "integer", label="Jump Frames", section="loop", unit="frames", min=1, max=300, soft_max=30,
        description="Fewest frames blended at each jump of the hurt loop (at least Jump Blend's worth of frames)")
    loop_blend_seconds: float = _seconds(
        0.2, "Jump Blend", "Shortest blend at each jump of the hurt loop, whatever the frame rate (6 "
        "frames are 0.2 s at 30 fps but pop at 100 fps); 0: exactly Jump Frames", "loop", hi=5.0,
        soft_max=1.0)
    seed: int = setting(
        0, "integer", label="Seed", section="loop", min=0, max=MAX_SEED,
        description="Random seed of the hurt loop (the same seed gives the same loop)")

    # -- output -----------------------------------------------------------------------
    fps: float | None = setting(
        30.0, "number", label="Frame Rate", section="output", min=1.0, max=1000.0, decided_by="the scene's",
        auto="the reaction clip's",
        description="Frame rate of the result in frames per second (both clips are resampled to it)")
    skeleton: str = setting(
        "reaction", "choice", label="Skeleton", section="output", items=SKELETON_ITEMS,
        decided_by="the armature's",
        description="Which clip's skeleton the result uses when they differ; the other clip is retargeted")

    def validate(self) -> PainSettings:
        """Check every field against its metadata (type, finiteness, limits), then the
        fields together (``theta_upper < theta_lower``, the result's budget, see
        :meth:`result_seconds`).  Returns self; raises ValueError naming the first bad
        field, its value and what is allowed, and nothing else.  Does not mutate self."""
        seconds = isinstance(self.range_unit, str) and self.range_unit == "seconds"   # ranges in seconds
        for f in dataclasses.fields(self):
            check_field(f, getattr(self, f.name), seconds=seconds and f.metadata["kind"] == "frames")
        if not self.theta_upper < self.theta_lower:
            lo = _field_of(self, "theta_upper").metadata["min"]
            raise ValueError(f"setting 'theta_upper': {_shown(self.theta_upper)} must be below theta_lower "
                             f"({_shown(self.theta_lower)}); allowed: {lo:g} <= theta_upper < theta_lower")
        self.check_result_budget(self.fps)
        return self

    def result_parts(self) -> dict:
        """Seconds of result each part of the timeline asks for, beyond the reaction clip's
        own frames (the impact and the recovery, which the clip bounds), at most: ``{what:
        seconds}``.  The fields must be in range (:func:`check_field`).  Does not mutate
        self."""
        t_lower, t_upper = (self.pain_decay * max(0.0, math.log(self.pain_strength / theta))
                            for theta in (self.theta_lower, self.theta_upper))
        loop = self.stationary_seconds if self.stationary_seconds is not None else max(self.min_loop_seconds,
                                                                                       t_lower)
        return {"approach_seconds + blend_seconds": self.approach_seconds + self.blend_seconds,
                "hurt loop (stationary_seconds, or the pain to theta_lower and min_loop_seconds)": loop,
                "lower return (the pain to theta_upper, min_lower_return_seconds)": max(
                    self.min_lower_return_seconds, t_upper),
                "return_seconds or hand_seconds": max(self.return_seconds, self.hand_seconds),
                "final_walk_seconds": self.final_walk_seconds}

    def result_seconds(self) -> float:
        """The most seconds of result these settings ask for beyond the reaction clip's own
        frames (the sum of :meth:`result_parts`)."""
        return float(sum(self.result_parts().values()))

    def check_result_budget(self, fps: float | None) -> None:
        """Raise ValueError when the result would be longer than ``MAX_RESULT_SECONDS`` or,
        at ``fps`` frames per second (None: not checked in frames), than
        ``MAX_RESULT_FRAMES``; the message names the parts and their settings."""
        parts = self.result_parts()
        total = sum(parts.values())
        frames = None if fps is None else math.ceil(total * fps)
        if total <= MAX_RESULT_SECONDS and (frames is None or frames <= MAX_RESULT_FRAMES):
            return
        detail = " + ".join(f"{what} {secs:.4g} s" for what, secs in parts.items())
        at = "" if fps is None else f", {frames} frames at {fps:g} fps"
        raise ValueError(f"settings: the result would last {total:.4g} s beyond the reaction clip{at} ({detail}); "
                         f"allowed: at most {MAX_RESULT_SECONDS:g} s and {MAX_RESULT_FRAMES} frames")

    @classmethod
    def field_names(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, data: dict) -> PainSettings:
        """Build and validate from plain data (e.g. JSON: lists for the tuples).  Raises
        ValueError, and nothing else, naming an unknown key (with the nearest known one) or
        the first bad field with its value and what is allowed.  Does not mutate ``data``."""
        if not isinstance(data, dict):
            raise ValueError(f"settings must be a JSON object of settings, not a {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for key in data:
            if key not in fields:
                near = difflib.get_close_matches(key, fields, n=1) if isinstance(key, str) else []
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                raise ValueError(f"unknown setting {_shown(key)}{hint}; known: {', '.join(fields)}")
        clean = {}
        for key, value in data.items():
            if fields[key].metadata["kind"] in ("vector", "frames") and value is not None:
                if not isinstance(value, (list, tuple)):
                    raise ValueError(f"setting {key!r}: {_shown(value)} is not a list; "
                                     f"allowed: {allowed(fields[key])}")
                value = tuple(value)
            clean[key] = value
        return cls(**clean).validate()

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}


def is_optional(f: dataclasses.Field) -> bool:
    """Whether the field may be None (its metadata says what None does, ``auto``)."""
    return "auto" in f.metadata


def section_fields(section: str, settings_cls=PainSettings) -> tuple:
    """The fields of ``settings_cls`` (PainSettings or a dataclass derived from it) drawn
    in ``section``, in declaration order."""
    return tuple(f for f in dataclasses.fields(settings_cls) if f.metadata.get("section") == section)


# -- checking a value against its field's metadata (docs/design.md §11) -------------------------

def _field_of(settings, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(settings) if f.name == name)


def _shown(value) -> str:
    """``value`` for a message: its repr, cut to 40 characters (never raises)."""
    try:
        text = repr(value)
    except Exception:   # e.g. an integer too long to print
        if isinstance(value, int):
            return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
        return f"a {type(value).__name__}"
    return text if len(text) <= 40 else text[:37] + "..."


def allowed(f: dataclasses.Field, seconds: bool = False) -> str:
    """What field ``f`` accepts, in words, from its metadata (``seconds``: a range in seconds)."""
    m = f.metadata
    unit = {"seconds": " seconds", "length": " (a length)", "frames": " frames"}.get(m.get("unit"), "")
    kind = m["kind"]
    if kind == "number":
        text = f"a number from {m['min']:g} to {m['max']:g}{unit}"
    elif kind == "integer":
        text = f"an integer from {m['min']} to {m['max']}{unit}"
    elif kind == "choice":
        text = "one of " + ", ".join(repr(item[0]) for item in m["items"])
    elif kind == "text":
        text = f"a name of 1 to {MAX_NAME} characters"
    elif kind == "vector":
        text = f"three numbers, each from {m['min']:g} to {m['max']:g}{unit}"
    elif seconds:
        text = f"[first, last], seconds with {m['min']} <= first < last <= {m['max']}"
    else:
        text = f"[first, last], whole frames with {m['min']} <= first < last <= {m['max']}"
    return text + (f", or null ({m['auto']})" if is_optional(f) else "")


def _problem(f: dataclasses.Field, value, seconds: bool = False) -> str | None:
    """What is wrong with ``value`` for field ``f`` (None: nothing; ``seconds``: a frames
    field holding seconds).  Never raises."""
    m = f.metadata
    kind = m["kind"]
    if value is None:
        return None if is_optional(f) else "null is not allowed"
    if kind in ("number", "integer"):
        return _number_problem(value, m["min"], m["max"], integer=kind == "integer")
    if kind == "choice":
        ids = [item[0] for item in m["items"]]
        return None if isinstance(value, str) and value in ids else f"{_shown(value)} is not one of them"
    if kind == "text":
        ok = isinstance(value, str) and 0 < len(value) <= MAX_NAME
        return None if ok else f"{_shown(value)} is not a name of 1 to {MAX_NAME} characters"
    size = 3 if kind == "vector" else 2
    if not isinstance(value, (list, tuple)) or len(value) != size:
        return f"{_shown(value)} is not a list of {size}"
    for x in value:
        bad = _number_problem(x, m["min"], m["max"], integer=kind == "frames" and not seconds)
        if bad:
            return f"in {_shown(value)}, {bad}"
    if kind == "frames" and not value[0] < value[1]:
        return f"{_shown(value)}: the first frame is not before the last"
    return None


def _number_problem(value, lo, hi, *, integer: bool) -> str | None:
    """What is wrong with ``value`` as a number (an integer if ``integer``) in
    ``lo..hi`` (None: nothing).  Never raises."""
    if isinstance(value, bool):
        return f"{_shown(value)} is a true/false value, not a number"
    if integer and not isinstance(value, numbers.Integral):
        return f"{_shown(value)} is not a whole number"
    if not isinstance(value, numbers.Real):
        return f"{_shown(value)} is not a number"
    try:
        if not isinstance(value, numbers.Integral) and not math.isfinite(value):
            return f"{_shown(value)} is not a finite number"
        inside = lo <= value <= hi
    except (TypeError, ValueError, ArithmeticError):
        return f"{_shown(value)} cannot be compared with {lo:g} .. {hi:g}"
    return None if inside else f"{_shown(value)} is out of range"


def check_field(f: dataclasses.Field, value, seconds: bool = False) -> None:
    """Raise ValueError naming field ``f``, ``value`` and what is allowed when ``value``
    does not fit ``f``'s metadata (type, finiteness, limits; ``seconds``: a frame range
    given in seconds); nothing else is raised."""
    bad = _problem(f, value, seconds)
    if bad:
        raise ValueError(f"setting {f.name!r}: {bad}; allowed: {allowed(f, seconds)}")
