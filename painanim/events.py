"""What happens in a reaction clip: its events (docs/design.md §9).

:func:`analyze` lists a clip's events in time order, each an :class:`Event` with its
kind, first and last frame, strength and, for jolts, the direction in the body's frame:

``hit``      a jolt of the head or torso: the head's acceleration relative to the pelvis
             peaks far above the clip's own level;
``push``     the whole body is shoved: the pelvis's ground-plane acceleration peaks and
             the pelvis travels on for a while (a stagger), the head staying high;
``fall``     the head drops from standing height to below ``DOWN`` of it;
``get_up``   the head comes back from below ``DOWN`` to above ``UP`` of standing height;
``settled``  the body stays still for ``SETTLED_SECONDS`` or more: ``posture`` says
             standing, seated or lying (from the head's height).

Every signal is measured on world positions, scaled to the figure (standing head height),
so thresholds hold for any unit and frame rate; one pass over the frames, linear in the
clip's length.  :func:`choose` picks the event a pain timeline should react to and says
why; :func:`reaction_span` gives the frames from just before it to the moment the body
has settled (or the next event, or the clip's end).  Nothing is mutated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import anatomy, roles
from .motion import Motion

KINDS = ("hit", "push", "fall", "get_up", "settled")
POSTURES = ("standing", "seated", "lying")
DIRECTIONS = ("front", "back", "left", "right")

UP = 0.75                 # head above this share of standing height: up
DOWN = 0.45               # ... below this: down (a fall has happened)
LYING = 0.30              # a settled head below this share: lying; below SEATED: seated
SEATED = 0.70
SETTLED_SECONDS = 0.5     # stillness at least this long is a settled stretch
STILL_SPEED = 0.12        # mean joint speed (standing heights per second) below which the body is still
SMOOTH_SECONDS = 0.1      # signals are smoothed over this before differentiating
MOVE_SECONDS = 2.0        # a fall's descent or a get-up's rise is looked for this far
EXTEND_TOLERANCE = 0.03   # ... ending within this share of standing height of the head's highest
PEAK_SPACING = 1.0        # two jolts closer than this (s) are one event
HIT_LEVEL = 4.0           # a hit: head-to-pelvis acceleration above this many times its median ...
HIT_MIN = 4.0             # ... and above this many standing heights per s^2
PUSH_MIN = 1.8            # a push: pelvis acceleration above this many standing heights per s^2 ...
PUSH_LEVEL = 3.0          # ... and this many times its median,
PUSH_MAX_TRAVEL = 0.8     # ... but under this in two seconds (further is walking, not a stagger)
PUSH_TRAVEL = 0.08        # the pelvis travelling at least this share of standing height in the next second
BODY_DRIVEN = 0.05        # a hit drives the body when the pelvis moves this share of standing height in 0.4 s
SHOVE_SECONDS = 0.1
PRE_ROLL_SECONDS = 0.3    # the reaction range starts this long before its event
SETTLE_AFTER_SECONDS = 0.5  # a jolt this soon after a get-up is part of it
RECOVERED_SECONDS = 2.0   # a reaction ends at most this long after its get-up
NEXT_EVENT_SECONDS = 2.0  # a jolt this long after a reaction's event (that did not floor the body) starts a new one
FALL_AFTER_SECONDS = 4.0  # a fall this soon after a jolt makes the jolt the one that floored the body


@dataclass(frozen=True)
class Event:
    """One event of a clip; frames are the clip's own, inclusive."""

    kind: str
    first: int
    last: int
    peak: int                   # the frame where its signal is strongest
    strength: float             # the peak signal over its threshold (>= 1 for jolts)
    direction: str | None = None  # hits and pushes: where the body part was thrown (body frame)
    from_side: str | None = None  # ... and the side the blow came from (the opposite)
    posture: str | None = None    # settled: standing / seated / lying

    def seconds(self, fps: float) -> tuple:
        return self.first / fps, self.last / fps

    def describe(self, fps: float) -> str:
        extra = self.posture or (f"from the {self.from_side}" if self.from_side else "")
        return (f"{self.kind} {self.first / fps:.2f}-{self.last / fps:.2f} s"
                + (f" ({extra}, strength {self.strength:.1f})" if extra else f" (strength {self.strength:.1f})"))


@dataclass(frozen=True)
class Signals:
    """Per-frame measurements of a clip (``F`` frames), scaled to its standing height."""

    fps: float
    height: float               # standing head height above the floor (motion units)
    head: np.ndarray            # (F,) head height above the floor / height
    speed: np.ndarray           # (F,) mean joint speed, heights per second
    pelvis_acc: np.ndarray      # (F, 3) ground-plane acceleration of the pelvis, heights / s^2
    pelvis: np.ndarray          # (F, 3) pelvis position / height (ground plane only)
    head_rel: np.ndarray        # (F, 3) the head relative to the pelvis / height
    head_acc: np.ndarray        # (F, 3) its acceleration, heights / s^2
    forward: np.ndarray         # (F, 3) unit ground-plane facing
    left: np.ndarray            # (F, 3) unit ground-plane left


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    """Moving average over ``n`` frames along axis 0 (edges padded), same length."""
    if n <= 1 or len(x) < 2:
        return x
    pad = [(n // 2, n - 1 - n // 2)] + [(0, 0)] * (x.ndim - 1)
    c = np.cumsum(np.pad(x, pad, mode="edge"), axis=0)
    c = np.concatenate((np.zeros((1,) + x.shape[1:]), c))
    return (c[n:] - c[:-n]) / n


def _derivative(x: np.ndarray, fps: float) -> np.ndarray:
    return np.gradient(x, axis=0) * fps if len(x) > 1 else np.zeros_like(x)


def signals(motion: Motion, world=None) -> Signals:
    """The :class:`Signals` of ``motion`` (``world`` may pass its forward kinematics)."""
    world = motion.forward_kinematics() if world is None else world
    p = world[0]
    fps = float(motion.fps)
    sk = motion.skeleton
    rm = roles.detect(sk)
    head = rm.index("head", sk)
    head = len(sk) - 1 if head is None else head
    hips = motion.hips_index()
    u = motion.up_index
    up = np.zeros(3)
    up[u] = 1.0
    lowest = p[..., u].min(axis=1)
    floor = float(np.percentile(lowest, 5)) if len(lowest) else 0.0
    height = max(float(np.percentile(p[:, head, u] - floor, 95)), 1e-9)
    k = max(1, int(round(SMOOTH_SECONDS * fps)))
    ground = np.ones(3)
    ground[u] = 0.0
    pelvis = _smooth(p[:, hips] * ground, k) / height
    pelvis_acc = _smooth(_derivative(_derivative(pelvis, fps), fps), k)
    rel = _smooth(p[:, head] - p[:, hips], k) / height
    head_acc = _derivative(_derivative(rel, fps), fps)
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=1) * fps / height
    speed = _smooth(np.concatenate((step[:1], step)) if len(step) else np.zeros(len(p)), max(1, int(0.25 * fps)))
    forward = anatomy.facing(motion, rolemap=rm, world=world)
    left = np.cross(up, forward)
    return Signals(fps, height, (p[:, head, u] - floor) / height, speed, pelvis_acc, pelvis, rel, head_acc, forward,
                   left)


def _peaks(values: np.ndarray, threshold: float, spacing: int) -> list:
    """Frames of local maxima above ``threshold``, strongest first kept, ``spacing`` apart."""
    if len(values) < 3:
        return []
    cand = np.nonzero((values[1:-1] >= values[:-2]) & (values[1:-1] > values[2:]) & (values[1:-1] > threshold))[0] + 1
    kept = []
    for i in cand[np.argsort(-values[cand], kind="stable")]:
        if all(abs(int(i) - j) >= spacing for j in kept):
            kept.append(int(i))
    return sorted(kept)


def _direction(vec: np.ndarray, forward: np.ndarray, left: np.ndarray) -> tuple:
    """``(direction, from_side)`` of a ground-plane vector in the body's frame."""
    f, lft = float(vec @ forward), float(vec @ left)
    if abs(f) >= abs(lft):
        d = "front" if f > 0 else "back"
    else:
        d = "left" if lft > 0 else "right"
    opposite = {"front": "back", "back": "front", "left": "right", "right": "left"}
    return d, opposite[d]


def _shove(sig: Signals, i: int) -> np.ndarray:
    """The pelvis's change of ground velocity across frame ``i`` (``SHOVE_SECONDS`` each
    side): the direction the body was driven, steadier than one frame's acceleration."""
    k = max(1, int(round(SHOVE_SECONDS * sig.fps)))
    a, b = max(0, i - k), min(len(sig.pelvis) - 1, i + k)
    v = lambda f: sig.pelvis[min(f + 1, len(sig.pelvis) - 1)] - sig.pelvis[max(f - 1, 0)]  # noqa: E731
    return v(b) - v(a)


def _jolts(sig: Signals) -> list:
    """Hits and pushes."""
    fps, F = sig.fps, len(sig.head)
    spacing = max(1, int(round(PEAK_SPACING * fps)))
    second = max(1, int(round(fps)))
    out = []
    acc = np.linalg.norm(sig.head_acc, axis=1)
    level = max(HIT_MIN, HIT_LEVEL * float(np.median(acc)) if F else HIT_MIN)
    for i in _peaks(acc, level, spacing):
        lo, hi = max(0, i - second // 4), min(F, i + second // 4)
        # What was thrown: the whole body when the pelvis is driven away (a body blow folds the
        # torso towards the blow while the pelvis goes back), else the head (a snap).
        a, b = max(0, i - second // 10), min(F - 1, i + (3 * second) // 10)
        if np.linalg.norm(sig.pelvis[b] - sig.pelvis[a]) >= BODY_DRIVEN:
            moved = _shove(sig, i)
        else:
            moved = sig.head_rel[b] - sig.head_rel[a]
        d, src = _direction(moved, sig.forward[i], sig.left[i])
        out.append(Event("hit", lo, hi - 1, i, float(acc[i] / level), d, src))
    acc = np.linalg.norm(sig.pelvis_acc, axis=1)
    level = max(PUSH_MIN, PUSH_LEVEL * float(np.median(acc)) if F else PUSH_MIN)
    for i in _peaks(acc, level, spacing):
        j = min(F - 1, i + second)
        travel = sig.pelvis[j] - sig.pelvis[i]
        on = np.linalg.norm(sig.pelvis[min(F - 1, i + 2 * second)] - sig.pelvis[i])
        if np.linalg.norm(travel) < PUSH_TRAVEL or on > PUSH_MAX_TRAVEL or sig.head[i:j + 1].min() < DOWN:
            continue  # no stagger, a walk setting off, or a fall
        d, src = _direction(_shove(sig, i), sig.forward[i], sig.left[i])
        out.append(Event("push", max(0, i - second // 4), j, i, float(acc[i] / level), d, src))
    return out


def _extend(h: np.ndarray, i: int, step: int, limit: int) -> int:
    """From frame ``i``, the nearest frame (``step`` -1: back, +1: forward, at most
    ``limit`` frames away) where ``h`` is within ``EXTEND_TOLERANCE`` of its highest
    over those frames: where a fall's descent starts, or a get-up's rise ends (``-h``:
    where it starts)."""
    lo, hi = (max(0, i - limit), i + 1) if step < 0 else (i, min(len(h), i + limit + 1))
    near = np.nonzero(h[lo:hi] >= h[lo:hi].max() - EXTEND_TOLERANCE)[0]
    return int(lo + (near[-1] if step < 0 else near[0]))


def _crossings(sig: Signals) -> list:
    """Falls and get-ups: the head through ``DOWN`` and back above ``UP`` of standing
    height; a fall spans its descent, a get-up its rise (each at most ``MOVE_SECONDS``)."""
    h = _smooth(sig.head, max(1, int(round(SMOOTH_SECONDS * sig.fps))))
    limit = max(1, int(round(MOVE_SECONDS * sig.fps)))
    out = []
    state = "up" if len(h) and h[0] > DOWN else "down"
    for i, x in enumerate(h):
        if state == "up" and x <= DOWN:
            out.append(Event("fall", _extend(h, i, -1, limit), i, i, 1.0))
            state = "down"
        elif state == "down" and x >= UP:
            start = _extend(-h, i, -1, limit)   # where the rise starts: the head near its lowest
            out.append(Event("get_up", start, _extend(h, i, 1, limit), i, 1.0))
            state = "up"
    return out


def _settled(sig: Signals) -> list:
    still = sig.speed < STILL_SPEED
    m = np.concatenate(([False], still, [False])).astype(np.int8)
    starts, stops = np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0]
    out = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        if b - a < SETTLED_SECONDS * sig.fps:
            continue
        h = float(np.median(sig.head[a:b]))
        posture = "lying" if h < LYING else ("seated" if h < SEATED else "standing")
        out.append(Event("settled", a, b - 1, (a + b) // 2, 1.0, posture=posture))
    return out


def analyze(motion: Motion, world=None) -> list:
    """The events of ``motion`` in time order (first frame, then kind).  ``world`` may
    pass ``motion.forward_kinematics()``.  Does not mutate ``motion``."""
    sig = signals(motion, world)
    events = _jolts(sig) + _crossings(sig) + _settled(sig)
    return sorted(events, key=lambda e: (e.first, KINDS.index(e.kind)))


def _recovered(events: list, event: Event) -> Event | None:
    """The first settled-standing stretch (or get-up) after ``event`` that ends its reaction."""
    fell = False
    for e in events:
        if e.first <= event.first:
            continue
        if e.kind == "fall":
            fell = True
        elif e.kind == "get_up":
            fell = False
        elif e.kind == "settled" and e.posture == "standing" and not fell:
            return e
    return None


def _standing_jolts(events: list, fps: float) -> list:
    """``(index, event)`` of the hits and pushes that strike a standing body: not during
    a fall, on the ground or while getting up (nor ``SETTLE_AFTER_SECONDS`` after)."""
    first = next((e for e in events if e.kind in ("fall", "get_up")), None)
    busy, down_from = [], 0 if first is not None and first.kind == "get_up" else None   # the clip starts down
    margin = int(round(SETTLE_AFTER_SECONDS * fps))
    for e in events:
        if e.kind == "fall":
            down_from = e.first
        elif e.kind == "get_up" and down_from is not None:
            busy.append((down_from, e.last + margin))
            down_from = None
    if down_from is not None:
        busy.append((down_from, 1 << 62))
    return [(i, e) for i, e in enumerate(events)
            if e.kind in ("hit", "push") and not any(a <= e.peak <= b for a, b in busy)]


def choose(events: list, fps: float) -> tuple:
    """``(index, reason)``: the event a pain timeline reacts to by default, or
    ``(None, reason)`` when the clip holds no reaction.

    One whose recovery is in the clip comes first: of the hits and pushes that strike a
    standing body, the first that a fall follows within ``FALL_AFTER_SECONDS`` and the
    body gets up again, or after which it settles standing; else the first fall the body
    gets up from; else, for a clip that starts down, its get-up.  Only then one the clip
    ends before the body is up again: the first hit or push that a fall follows, the
    first fall, or the strongest hit or push (a short hit clip that ends mid-stagger)."""
    jolts = _standing_jolts(events, fps)
    falls = [e for e in events if e.kind == "fall"]
    ups = [e for e in events if e.kind == "get_up"]

    def floored(e, get_up: bool) -> bool:
        fall = next((f for f in falls if 0 <= f.first - e.peak <= FALL_AFTER_SECONDS * fps), None)
        return fall is not None and (not get_up or any(u.first > fall.last for u in ups))

    for i, e in jolts:
        if floored(e, True):
            return i, f"the first {e.kind} whose recovery is in the clip ({e.peak / fps:.2f} s): it floors the body, " \
                      f"which gets up again"
        if _recovered(events, e) is not None:
            return i, f"the first {e.kind} whose recovery is in the clip ({e.peak / fps:.2f} s)"
    for i, e in enumerate(events):
        if e.kind == "fall" and any(u.first > e.last for u in ups):
            return i, f"the first fall whose recovery is in the clip ({e.first / fps:.2f} s): no blow found before it"
    if ups and not any(f.first < ups[0].first for f in falls):
        e = ups[0]
        return events.index(e), f"the get-up at {e.first / fps:.2f} s: the clip starts down (fallen before its " \
                                f"first frame) and no blow in it has its recovery in the clip"
    for i, e in jolts:
        if floored(e, False):
            return i, f"the {e.kind} at {e.peak / fps:.2f} s, followed by a fall (the clip ends before the body is up)"
    for i, e in enumerate(events):
        if e.kind == "fall":
            return i, f"the first fall ({e.first / fps:.2f} s): no blow found before it, and the clip ends before " \
                      f"the body is up again"
    if jolts:
        i, e = max(jolts, key=lambda ie: ie[1].strength)
        return i, f"the strongest {e.kind} ({e.peak / fps:.2f} s); the clip ends before the body has settled " \
                  f"(a short reaction: the hurt loop replays its end)"
    return None, "no hit, push or fall found in the clip"


def reaction_span(events: list, index: int, num_frames: int, fps: float) -> tuple:
    """``(first, last)`` frames of the reaction to ``events[index]``: from
    ``PRE_ROLL_SECONDS`` before it to the moment the body has settled: the end of the
    first settled standing stretch after it (not while down), at most
    ``RECOVERED_SECONDS`` after a get-up, and before the next hit, push or fall that
    starts once the body is up again (or ``NEXT_EVENT_SECONDS`` after the event when it
    never went down); else the clip's last frame.  The get-up of a clip that starts down
    runs from ``PRE_ROLL_SECONDS`` before its rise passes ``UP`` (its peak: the walk buckles
    into the rise instead of dropping to the floor pose the clip starts in) to at most
    ``RECOVERED_SECONDS`` after it, likewise."""
    e = events[index]
    first = max(0, e.first - int(round(PRE_ROLL_SECONDS * fps)))
    last = num_frames - 1
    down, up_again = False, None
    if e.kind == "get_up":   # a clip that starts down: its get-up is the reaction
        up_again, last = e.last, min(last, e.last + int(round(RECOVERED_SECONDS * fps)))
        first = max(0, e.peak - int(round(PRE_ROLL_SECONDS * fps)))
    # a blow that floors the body: standing still before the fall is not its end
    falling = any(x.kind == "fall" and 0 <= x.first - e.peak <= FALL_AFTER_SECONDS * fps for x in events)
    for x in events:
        if x.first <= e.first or x is e:
            continue
        if x.kind == "fall" and (down or up_again is not None):
            return first, min(last, x.first - 1)   # a new fall after the recovery
        if x.kind == "fall":
            down, falling = True, False
        elif x.kind == "get_up":
            down, up_again = False, x.last
            last = min(last, x.last + int(round(RECOVERED_SECONDS * fps)))
        elif x.kind == "settled" and x.posture == "standing" and not down and not falling:
            return first, min(last, int(x.last))
        elif x.kind in ("hit", "push") and not down and not falling:
            calm = up_again + int(round(SETTLE_AFTER_SECONDS * fps)) if up_again is not None else \
                e.last + int(round(NEXT_EVENT_SECONDS * fps))
            if x.peak > calm:
                return first, min(last, x.first - 1)
    return first, int(last)


REACTABLE = ("hit", "push", "fall")


def reactable(events: list) -> list:
    """The events a timeline can react to (hits, pushes, falls), in time order: what an
    event number (``PainSettings.reaction_event``) counts."""
    return [e for e in events if e.kind in REACTABLE]


def settle_from(events: list, index: int, last: int) -> int:
    """The frame from which the reaction to ``events[index]`` (ending on ``last``) may
    come to rest: the end of the fall it leads to, if any, else the event's end."""
    e = events[index]
    fall = next((x for x in events if x.kind == "fall" and e.first < x.first <= last), None)
    return int(fall.last) if fall is not None else int(e.last)
