"""The pain model and the frame schedule it implies (docs/design.md §6, §9).

``P(t) = P0 exp(-t / tau)``, ``t`` in seconds from the hit.  It falls to a threshold
``theta`` at ``t_theta = tau ln(P0 / theta)`` (0 if ``P0 <= theta``).  :class:`Schedule`
turns the settings into frame counts at the output rate, once; the stages read their
lengths from it and never round seconds themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..settings import PainSettings


def pain_curve(settings: PainSettings, seconds) -> np.ndarray:
    """P(t) = P0 exp(-t / tau), ``t`` in seconds after the hit.  Does not mutate its inputs."""
    return settings.pain_strength * np.exp(-np.asarray(seconds, dtype=float) / settings.pain_decay)


def _time_to(settings: PainSettings, theta: float) -> float:
    """Seconds after the hit until P(t) falls to ``theta`` (0 if it starts below)."""
    return max(0.0, settings.pain_decay * float(np.log(settings.pain_strength / theta)))


def pain_times(settings: PainSettings) -> tuple:
    """``(t_lower, t_upper)``: seconds after the hit until P(t) reaches each threshold."""
    return _time_to(settings, settings.theta_lower), _time_to(settings, settings.theta_upper)


@dataclass(frozen=True)
class Schedule:
    """Frame counts of the timeline at the output rate ``fps`` (all ints, at least 1
    where a stage cannot be empty).  ``lower_frame`` / ``upper_frame`` are the first
    result frames with ``P <= theta_lower`` / ``theta_upper`` (the hit is result frame
    ``approach``)."""

    fps: float
    approach: int          # walking before the hit
    blend: int             # t_b, the blend from the walk into the reaction
    t_lower: float         # seconds from the hit to theta_lower
    t_upper: float         # ... to theta_upper
    lower_frame: int
    upper_frame: int
    loop_fixed: int | None  # the loop's length when stationary_seconds gives it
    loop_min: int          # shortest loop when the pain gives its length
    lower_min: int         # shortest lower_return
    upper_blend: int       # the upper body's blend back into the walk
    hand: int              # t_hand: the reach and the release
    hand_delay: int        # from the hit to the start of the reach
    final_walk: int        # plain walk at the end
    restart: int           # the walk's restart ramp

    @classmethod
    def from_settings(cls, s: PainSettings, fps: float) -> Schedule:
        def sec(x):
            return int(round(x * fps))

        t_lower, t_upper = pain_times(s)
        n_app = max(1, sec(s.approach_seconds))
        return cls(fps=fps, approach=n_app, blend=max(1, sec(s.blend_seconds)), t_lower=t_lower, t_upper=t_upper,
                   lower_frame=n_app + sec(t_lower), upper_frame=n_app + sec(t_upper),
                   loop_fixed=None if s.stationary_seconds is None else max(1, sec(s.stationary_seconds)),
                   loop_min=max(1, sec(s.min_loop_seconds)), lower_min=max(1, sec(s.min_lower_return_seconds)),
                   upper_blend=max(1, sec(s.return_seconds)), hand=max(1, sec(s.hand_seconds)),
                   hand_delay=sec(s.hand_delay_seconds), final_walk=max(1, sec(s.final_walk_seconds)),
                   restart=max(1, sec(s.walk_restart_seconds)))

    def frames(self, seconds: float) -> int:
        """``seconds`` at the output rate, rounded to whole frames."""
        return int(round(seconds * self.fps))

    @property
    def full_return(self) -> int:
        """Frames from the start of ``return`` until the upper body is back and the hand
        has let go (the longer of the two blends)."""
        return max(self.upper_blend, self.hand)

    def loop_length(self, loop_first: int) -> int:
        """Frames of the hurt loop starting on result frame ``loop_first``: until the pain
        falls to ``theta_lower``, at least ``loop_min`` (or exactly ``loop_fixed``)."""
        if self.loop_fixed is not None:
            return self.loop_fixed
        return max(self.loop_min, self.lower_frame - loop_first)

    def lower_length(self, lower_first: int) -> int:
        """Frames of ``lower_return`` starting on ``lower_first``: until the pain falls to
        ``theta_upper``, at least ``lower_min``."""
        return max(self.lower_min, self.upper_frame - lower_first)
