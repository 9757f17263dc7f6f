"""PainSettings: every knob of the pain timeline, with its unit and default.

Kept apart from the pipeline so the Blender side (properties, the batch command's
JSON) can list and validate the fields without running anything.  Times are in
seconds and lengths in the motion's own unit unless a field says otherwise; frame
numbers index the reaction clip from 0.  Defaults give a believable result on the
sample clips (the CMU walk and the boxing hit/fall/get-up clip).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

CURVE_KINDS = ("linear", "sine", "parabolic", "ease_in_out")
HANDS = ("right", "left", "auto")
ALIGN_MODES = ("ground", "xyz", "none")


@dataclass
class PainSettings:
    """Parameters of ``painanim.pipeline.make_it_hurt`` (paper §5-§9)."""

    # -- what was hit -------------------------------------------------------------
    impact_bone: str = "head"
    """Struck bone: a joint name or a role ("head", "chest", "forearm_l", ...)."""
    impact_point: tuple | None = None
    """Contact point in the struck bone's local frame (motion units); None: the rear
    surface of the head at radius ``head_radius`` (the paper's choice)."""
    head_radius: float | None = None
    """Radius of the head (motion units); None: from the head's End Site or 6 % of the
    figure's height."""
    hand: str = "right"
    """Reaching hand: "right" (the paper), "left" or "auto" (the nearer one)."""

    # -- which parts of the clips -------------------------------------------------------
    reaction_range: tuple | None = None
    """(first, last) frame of the reaction clip to use, at the clip's own frame rate;
    None: from the hit (found automatically: the strongest jolt of the head before the
    stationary stretch) to the end of the clip."""
    loop_range: tuple | None = None
    """(first, last) reaction-clip frames of the stationary stretch to loop; None: the
    longest stretch where the root barely moves (standing, sitting or lying)."""
    walk_range: tuple | None = None
    """(first, last) frame of the walk clip to use; None: its longest walking stretch."""
    approach_seconds: float = 1.5
    """Walking before the hit (s)."""

    # -- pain and its decay (§9) --------------------------------------------------------
    pain_strength: float = 1.0
    """P0, pain right after the impact (dimensionless)."""
    pain_decay: float = 8.0
    """tau of P(t) = P0 exp(-t / tau), seconds."""
    theta_lower: float = 0.4
    """Below this pain the lower body starts walking (dimensionless)."""
    theta_upper: float = 0.2
    """Below this pain the upper body returns to the walk and the hand lets go."""
    stationary_seconds: float | None = None
    """Length of the hurt loop (s); None: from the end of the impact stage until the
    pain P(t) (t from the hit) falls to ``theta_lower``, at least ``min_loop_seconds``."""
    min_loop_seconds: float = 1.0
    """Shortest hurt loop when its length comes from the pain (s): a reaction that takes
    longer than the pain to come to rest still rests this long."""
    min_lower_return_seconds: float = 1.0
    """Shortest time the lower body walks while the upper body still hurts (s); else
    the lower return lasts until the pain falls to ``theta_upper``."""

    # -- blending (§6) -------------------------------------------------------------------
    blend_curve: str = "ease_in_out"
    """Interpolation curve for clip blends: linear, sine, parabolic, ease_in_out."""
    blend_seconds: float = 0.3
    """Length of the blend from the walk into the reaction, t_b (s)."""
    align: str = "ground"
    """Root alignment for blends: "ground" (plane + heading), "xyz" (the paper), "none"."""
    return_seconds: float = 1.0
    """Length of each partial blend back into the walk (lower body, then upper) (s)."""
    walk_restart_seconds: float = 1.5
    """How slowly the walk restarts: time for the walk's playback speed to ramp from 0
    to full (s)."""
    final_walk_seconds: float = 2.0
    """Plain walk at the end of the result, after the upper body is back and the hand
    has let go (s)."""

    # -- the hand (§7) -------------------------------------------------------------------
    hand_delay_seconds: float = 0.15
    """From the start of the impact stage to the start of the reach (s)."""
    hand_seconds: float = 0.5
    """t_hand, duration of the reach and of the release (s); the pipeline makes either
    longer where the arm would otherwise move much faster than the body around it."""
    hand_curve: str = "ease_in_out"
    """Curve of the reach and release."""
    arc: tuple | None = None
    """lambda (forward, outward, up) of the reach's arc, motion units; None: 8 %, 8 %
    and 5 % of the figure's height."""

    # -- the hurt loop (§8) --------------------------------------------------------------
    loop_delta: float | None = None
    """delta: keep postures within this posture distance of the reference (motion
    units summed over joints); None: automatic."""
    loop_threshold: float | None = None
    """d_threshold for motion-graph transitions (posture distance); None: automatic."""
    loop_blend_frames: int = 6
    """Frames blended at each motion-graph transition (at least ``loop_blend_seconds``
    worth of frames)."""
    loop_blend_seconds: float = 0.2
    """Shortest blend at a motion-graph transition (s), whatever the frame rate (6
    frames are 0.2 s at 30 fps but 0.06 s at 100 fps, where they pop); 0: exactly
    ``loop_blend_frames``."""
    seed: int = 0
    """Random seed of the motion-graph walk (same seed, same frames)."""

    # -- output -----------------------------------------------------------------------
    fps: float | None = 30.0
    """Frame rate of the result (both clips are resampled to it); None: the reaction's."""
    skeleton: str = "reaction"
    """Which clip's skeleton the result uses when they differ ("reaction" or "walk");
    the other clip is retargeted onto it."""

    def validate(self) -> PainSettings:
        """Raise ValueError naming the first bad field; returns self."""
        def bad(name, msg):
            raise ValueError(f"setting {name!r}: {msg}")

        if self.hand not in HANDS:
            bad("hand", f"must be one of {', '.join(HANDS)}")
        for name in ("blend_curve", "hand_curve"):
            if getattr(self, name) not in CURVE_KINDS:
                bad(name, f"must be one of {', '.join(CURVE_KINDS)}")
        if self.align not in ALIGN_MODES:
            bad("align", f"must be one of {', '.join(ALIGN_MODES)}")
        if self.skeleton not in ("reaction", "walk"):
            bad("skeleton", "must be 'reaction' or 'walk'")
        if not self.pain_strength > 0:
            bad("pain_strength", "must be positive")
        if not self.pain_decay > 0:
            bad("pain_decay", "must be positive (seconds)")
        if not (0 < self.theta_upper < self.theta_lower):
            bad("theta_upper", "must satisfy 0 < theta_upper < theta_lower")
        for name in ("approach_seconds", "blend_seconds", "return_seconds", "walk_restart_seconds",
                     "hand_seconds", "hand_delay_seconds", "min_lower_return_seconds", "min_loop_seconds",
                     "final_walk_seconds", "loop_blend_seconds"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                bad(name, "must be a non-negative number of seconds")
        if self.stationary_seconds is not None and not self.stationary_seconds > 0:
            bad("stationary_seconds", "must be positive or null")
        if self.fps is not None and not self.fps > 0:
            bad("fps", "must be positive or null")
        for name in ("reaction_range", "loop_range", "walk_range"):
            v = getattr(self, name)
            if v is not None:
                if len(v) != 2 or not all(isinstance(x, int) for x in v) or v[0] < 0 or v[1] <= v[0]:
                    bad(name, "must be [first, last] frames with 0 <= first < last")
        for name in ("impact_point", "arc"):
            v = getattr(self, name)
            if v is not None and len(v) != 3:
                bad(name, "must be three numbers")
        if int(self.loop_blend_frames) < 1:
            bad("loop_blend_frames", "must be at least 1")
        return self

    @classmethod
    def field_names(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, data: dict) -> PainSettings:
        """Build from plain data (e.g. JSON); unknown keys raise ValueError naming the key."""
        if not isinstance(data, dict):
            raise ValueError("settings must be a JSON object")
        names = set(cls.field_names())
        for key in data:
            if key not in names:
                raise ValueError(f"unknown setting {key!r}")
        clean = {}
        for key, value in data.items():
            if key in ("impact_point", "arc", "reaction_range", "loop_range", "walk_range") and value is not None:
                if not isinstance(value, (list, tuple)):
                    raise ValueError(f"setting {key!r}: must be a list")
                value = tuple(value)
            clean[key] = value
        return cls(**clean).validate()

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}
