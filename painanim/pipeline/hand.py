"""The hand stages ``hand_reach``, ``hand_hold``, ``hand_release`` (docs/design.md §4, §9).

The palm goes to the impact point after the hit, holds it through lower_return and lets
go when the upper body returns.  ``HAND_OPTIONS`` (reach policies: swivel, path) of
``reach.reach_hand`` are
tried in turn: the default carries the source elbow's swivel to the goal on a path about
the shoulder, which suits a hanging arm; from a raised (guarding) arm that path can swing
the elbow round in a frame, which the paper's straight path does not; the source elbow as
the pole comes last, since its plane turns over whenever the goal crosses the upper arm's
line, mid-hold too.  ``t_hand`` is the shortest a reach or release takes: where one pops
(its arm's pop ratio above ``HAND_POP_LIMIT``) it is lengthened in proportion to the
excess.  Of the options tried (no pop first), the first whose arm never steps more than
``ARM_STEP_LIMIT`` times the body's nearby steps from the reach to the release, and whose
release's wrist is no faster than ``RELEASE_LIMIT`` times the source arm's, is kept, else
the one that fails least.  The arm keeps out of the head (:class:`painanim.reach.HeadRoom`):
the hand lies on it, the arm turns off it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import anatomy
from .. import blend as _blend
from .. import body as _body
from .. import reach as _reach
from ..motion import Motion
from ..reach import GoalPath, ReachPolicy, Swivel
from ..settings import PainSettings
from .quality import Pops, transition_list

HAND_OPTIONS = tuple(ReachPolicy(swivel=sw, path=pa) for sw, pa in (
    (Swivel.CARRY, GoalPath.POLAR), (Swivel.CARRY, GoalPath.LINEAR), (Swivel.POLE, GoalPath.LINEAR),
    (Swivel.POLE, GoalPath.POLAR)))
HAND_POP_LIMIT = 1.25   # pop ratio the reach and the release aim at (POP_LIMIT with a margin)
ARM_STEP_LIMIT = 1.5    # the arm's step over the body's nearby steps, anywhere from reach to release
HAND_MAX_SECONDS = 1.5  # a reach or release is lengthened to at most this (or 3 t_hand)
RELEASE_AIM = 1.0       # the release's peak wrist speed over the source arm's around it, at most
RELEASE_ROUNDS = 3      # rounds of lengthening the release towards RELEASE_AIM
RELEASE_LIMIT = 1.2     # an option whose release outruns the source arm more than this fails (docs/design.md §8)
RELEASE_WINDOW = 1      # frames at 30 fps either side of the frames feeding the release (as §8 measures)
HEAD_MARGIN = 0.003      # the arm's bones keep this share of the figure height off the head (5 mm on 1.7 m)
CONTACT_ROUNDS = 3      # rounds of the palm-contact fixed point (it converges ~30x per round)


@dataclass(frozen=True)
class HandPlan:
    """When the hand moves: the reach starts on ``reach_start`` and takes ``t_reach``
    frames, the release starts on ``release_at`` and takes ``t_release`` frames, or up to
    ``max_release`` where it must be slower."""

    reach_start: int
    t_reach: int
    release_at: int
    t_release: int
    max_release: int


@dataclass(frozen=True)
class Hand:
    reach: object        # _reach.HandReach
    profile: object      # _reach.ReachProfile actually used
    options: dict        # swivel, path, reach/release frames, pop ratios, arm swing ratio
    bone: int            # the struck joint
    point: np.ndarray    # the impact point in its local frame
    contact: np.ndarray  # the palm point put on the target
    side: str
    impact_side: str     # which side of the struck bone the point lies on
    impact_reason: str   # ... and why


class ArmWindows:
    """For a hand profile, the transitions whose pop windows meet the reach and the
    release (the body stages' transitions with the hand's own), and the frames covered."""

    def __init__(self, body_stages, loop_frames, loop_first: int, sources, settings: PainSettings, fps: float,
                 pops: Pops, num_frames: int):
        self.body_stages, self.loop_frames, self.loop_first = list(body_stages), loop_frames, loop_first
        self.sources, self.settings, self.fps, self.pops, self.num_frames = sources, settings, fps, pops, num_frames

    def around(self, profile) -> list:
        """``[(lo, hi, rows)]`` for the reach and for the release."""
        st = self.body_stages + [("hand_reach", profile.reach[0], profile.reach[1] - 1),
                                 ("hand_hold", profile.hold[0], profile.hold[1] - 1),
                                 ("hand_release", profile.release[0], profile.release[1] - 1)]
        trans = transition_list(st, self.loop_frames, self.loop_first, self.sources, self.settings, self.fps)
        rows = self.pops.windows(self.num_frames, trans)
        out = []
        for first, stop in (profile.reach, profile.release):
            mine = [row for row in rows if row[3] < stop and row[4] >= first]
            if not mine:
                out.append((first, first, []))
                continue
            out.append((min(r[3] for r in mine), max(r[4] for r in mine) + 1, mine))
        return out


def _speeds(pts: np.ndarray) -> np.ndarray:
    """Per-frame speed (central differences, per frame) of points ``(F, 3)``."""
    return np.linalg.norm(np.gradient(pts, axis=0), axis=-1) if len(pts) >= 2 else np.zeros(len(pts))


def impact_joint(skeleton, bone: str) -> int:
    """The joint ``settings.impact_bone`` names (a joint name or a bone role)."""
    if bone in skeleton.names:
        return skeleton.index(bone)
    try:
        j = _blend.role_index(skeleton, bone)
    except ValueError:
        j = None
    if j is None:
        raise ValueError(f"setting 'impact_bone': {bone!r} is neither a joint name nor a bone role found on "
                         f"this skeleton ({', '.join(skeleton.names[:6])}, ...)")
    return j


class _Search:
    """The reach of one side onto one target, tried with each option (see module doc)."""

    def __init__(self, base: Motion, s: PainSettings, plan: HandPlan, windows: ArmWindows, pops: Pops,
                 target, side, contact, rolemap, clips=None, head=None):
        self.base, self.s, self.plan, self.windows, self.pops = base, s, plan, windows, pops
        self.clips, self.head = clips, head
        self.target, self.side, self.contact, self.rolemap = target, side, contact, rolemap
        self.arc = "auto" if s.arc is None else tuple(s.arc)
        sk = base.skeleton
        self.arm = sk.descendants(anatomy.arm_joints(sk, side, rolemap)[0])
        self.cap = max(3 * plan.t_reach, 3 * plan.t_release, int(round(HAND_MAX_SECONDS * base.fps)))
        self.frame_reference = pops.frame_reference()

    def profile(self, t_in: int, t_out: int):
        p = self.plan
        return _reach.reach_profile(self.base.num_frames, p.reach_start, t_in, hold_until=p.release_at,
                                t_release=t_out, curve=self.s.hand_curve)

    def solve(self, profile, policy: ReachPolicy):
        return _reach.reach_hand(self.base, self.target, profile, self.side, arc=self.arc, contact=self.contact,
                                 rolemap=self.rolemap, policy=policy, head=self.head)

    def pop_ratios(self, profile, motion=None, policy: ReachPolicy = None) -> list:
        """Worst pop ratio of the arm's joints around the reach and around the release
        (the rest of the body is the stages' business): of ``motion``, or of the two
        parts solved alone with ``policy``."""
        out = []
        for lo, hi, rows in self.windows.around(profile):
            if not rows:
                out.append(0.0)
                continue
            if motion is None:
                sl = slice(lo, hi)
                # (the arm's turns off the head ease in well inside the hold: not here)
                part = _reach.reach_hand(self.base.frames(lo, hi), self.target[sl], profile.weight[sl], self.side,
                                         bump=profile.bump[sl], arc=self.arc, contact=self.contact,
                                         rolemap=self.rolemap, policy=policy).motion
            else:
                part = motion.frames(lo, hi)
            table = self.pops.table(part.world_positions()[:, self.arm], [r[:3] for r in rows], offset=lo)
            out.append(max(row["pop_ratio"] for row in table))
        return out

    def lengthen(self, pops, t_in: int, t_out: int) -> tuple:
        p = self.plan
        if pops[0] > HAND_POP_LIMIT:
            t_in = min(int(np.ceil(t_in * pops[0] / HAND_POP_LIMIT)), p.release_at - p.reach_start, max(self.cap, t_in))
        if pops[1] > HAND_POP_LIMIT:
            t_out = min(int(np.ceil(t_out * pops[1] / HAND_POP_LIMIT)), p.max_release, max(self.cap, t_out))
        return t_in, t_out

    def swing(self, motion: Motion, profile) -> float:
        """Worst step of the arm from the start of the reach to the end of the release,
        over the largest nearby source step (``Pops.frame_reference``)."""
        lo, hi = profile.reach[0], max(profile.release[1], profile.reach[1])
        arm = motion.frames(lo, hi).world_positions()[:, self.arm]
        if len(arm) < 2:
            return 0.0
        steps = np.linalg.norm(np.diff(arm, axis=0), axis=-1).max(axis=1)
        return float((steps / np.maximum(self.frame_reference[lo:hi - 1], 1e-300)).max())

    def timing(self, policy: ReachPolicy) -> tuple:
        """``(t_reach, t_release, pops)`` of one option: the parts solved alone,
        lengthened (up to four times) while they pop and while that helps."""
        tr, tl = self.plan.t_reach, self.plan.t_release
        pops = self.pop_ratios(self.profile(tr, tl), policy=policy)
        for _ in range(4):
            if max(pops) <= HAND_POP_LIMIT:
                break
            t_in, t_out = self.lengthen(pops, tr, tl)
            if (t_in, t_out) == (tr, tl):
                break
            longer = self.pop_ratios(self.profile(t_in, t_out), policy=policy)
            if max(longer) >= max(pops):
                break  # slower does not help: the pop is not the hand's speed
            tr, tl, pops = t_in, t_out, longer
        return tr, tl, pops

    def best_option(self) -> tuple:
        """``(reach, policy, t_reach, t_release, profile)`` of the first option
        that neither pops nor swings, else of the one that fails least."""
        best = None
        for policy in HAND_OPTIONS:
            tr, tl, pops = self.timing(policy)
            profile = self.profile(tr, tl)
            reach = self.solve(profile, policy)
            swing = self.swing(reach.motion, profile)
            release = self.release_speed(reach.motion, profile) / RELEASE_LIMIT
            fails = max(pops) > HAND_POP_LIMIT or swing > ARM_STEP_LIMIT or release > 1.0
            score = (fails, max(max(pops) / HAND_POP_LIMIT, swing / ARM_STEP_LIMIT, release))
            if best is None or score < best[0]:
                best = (score, reach, policy, tr, tl, profile)
            if not fails:
                break
        return best[1:]

    def settle_contact(self, reach, profile, policy: ReachPolicy):
        """``anatomy.palm_point`` measures the palm side on the motion it is given, so the palm
        of the result is a little off the palm of the base (1.6 cm on the boxer): a fixed
        point of "contact = palm of the result" makes the palm anyone measures on the
        result the one that was put on the target."""
        tol = 1e-3 * self.base.figure_height()
        head = self.head
        if head is not None:   # the arm's turns off the head chosen once: they turn the hand
            self.head = dataclasses.replace(head, turn=reach.turn)
        for _ in range(CONTACT_ROUNDS):
            new = anatomy.palm_point(reach.motion, self.side, rolemap=self.rolemap)
            if float(np.linalg.norm(new - self.contact)) <= tol:
                break
            self.contact = new
            reach = self.solve(profile, policy)
        self.head = head
        return reach

    def release_speed(self, motion: Motion, profile) -> float:
        """The wrist's peak speed over the release (central differences, per frame) over
        the same wrist's peak in the source clips (``clips``: walk and reaction as
        prepared) within ``RELEASE_WINDOW`` frames of the frames feeding the release
        (docs/design.md §8, "Release"); 0 without clips or a release."""
        first, stop = profile.release
        if self.clips is None or stop - first < 2:
            return 0.0
        wrist = anatomy.arm_joints(self.base.skeleton, self.side, self.rolemap)[2]
        win = max(1, int(round(RELEASE_WINDOW * self.base.fps / 30.0)))
        lo, hi = max(0, first - 1), min(self.base.num_frames, stop + 1)
        own = _speeds(motion.frames(lo, hi).world_positions()[:, wrist])[first - lo:stop - lo].max()
        src = self.windows.sources
        ref = 0.0
        for clip, cols in zip(self.clips, (src.walk_columns(), src.reaction_columns())):
            f = cols[first:stop].ravel()
            f = np.unique(np.round(f[np.isfinite(f)]).astype(np.int64))
            if len(f) == 0 or clip.num_frames < 2:
                continue
            near = np.zeros(clip.num_frames, dtype=bool)
            for x in f:
                near[max(0, x - win):min(clip.num_frames, x + win + 1)] = True
            ref = max(ref, float(_speeds(clip.world_positions()[:, wrist])[near].max()))
        return float(own / ref) if ref > 0 else 0.0

    def slow_release(self, reach, profile, policy: ReachPolicy, t_reach: int, t_release: int) -> tuple:
        """``(reach, profile, t_release)``: the release lengthened (up to ``max_release``
        frames, ``RELEASE_ROUNDS`` rounds) while its wrist outruns the source arm by more
        than ``RELEASE_AIM`` (:meth:`release_speed`), kept where that helps."""
        ratio = self.release_speed(reach.motion, profile)
        for _ in range(RELEASE_ROUNDS):
            longer = min(int(np.ceil(t_release * ratio / RELEASE_AIM)), self.plan.max_release,
                         self.base.num_frames - self.plan.release_at)
            if ratio <= RELEASE_AIM or longer <= t_release:
                break
            new_profile = self.profile(t_reach, longer)
            new = self.solve(new_profile, policy)
            new_ratio = self.release_speed(new.motion, new_profile)
            if new_ratio >= ratio:
                break
            reach, profile, t_release, ratio = new, new_profile, longer, new_ratio
        return reach, profile, t_release

    def run(self) -> tuple:
        """``(reach, profile, options)``."""
        reach, policy, t_reach, t_release, profile = self.best_option()
        reach = self.settle_contact(reach, profile, policy)
        pops = self.pop_ratios(profile, reach.motion)
        if max(pops) > HAND_POP_LIMIT:
            # The whole motion's elbow hinge differs a little from the parts': one more round.
            t_in, t_out = self.lengthen(pops, t_reach, t_release)
            if (t_in, t_out) != (t_reach, t_release):
                longer_profile = self.profile(t_in, t_out)
                longer = self.solve(longer_profile, policy)
                longer_pops = self.pop_ratios(longer_profile, longer.motion)
                if max(longer_pops) < max(pops):
                    t_reach, t_release, profile, reach, pops = t_in, t_out, longer_profile, longer, longer_pops
        reach, profile, t_release = self.slow_release(reach, profile, policy, t_reach, t_release)
        if self.head is not None:
            reach = self.settle_contact(reach, profile, policy)   # the turns of the final timing
        pops = self.pop_ratios(profile, reach.motion)
        options = {"swivel": str(policy.swivel), "path": str(policy.path), "reach_frames": t_reach,
                   "release_frames": t_release, "pop_ratio": [float(x) for x in pops],
                   "arm_swing_ratio": self.swing(reach.motion, profile)}
        return reach, profile, options


def _impact(base: Motion, s: PainSettings, rolemap, struck_from: str | None) -> tuple:
    """``(bone, point, side, reason)``: the struck joint, the impact point in its local
    frame, and which side of it and why.  An explicit point wins; on the head the
    automatic point lies on the side the blow came from (``struck_from``: the face for
    a blow from the front, the back of the head for one from behind), else on the rear
    surface (the paper's choice)."""
    sk = base.skeleton
    bone = impact_joint(sk, s.impact_bone)
    head = _blend.role_index(sk, "head", rolemap)
    if s.impact_point is not None:
        return bone, np.asarray(s.impact_point, dtype=float), "given", "the impact point setting"
    if bone != head:
        raise ValueError(f"setting 'impact_point': needed when the impact bone ({sk.names[bone]!r}) is not the head")
    if struck_from is None:
        point = anatomy.default_impact_point(base, bone, radius=s.head_radius, rolemap=rolemap)
        return bone, point, "back", "no event found: the rear of the head (the paper's choice)"
    r = anatomy.head_radius(base, bone, rolemap) if s.head_radius is None else float(s.head_radius)
    forward, left, up = anatomy.body_axes(base, bone, rolemap)
    towards = {"front": forward, "back": -forward, "left": left, "right": -left}[struck_from]
    return bone, r * up + r * towards, struck_from, f"the blow came from the {struck_from}"


def _side(base: Motion, s: PainSettings, plan: HandPlan, target, world, rolemap, struck_from=None) -> str:
    """The reaching hand: the setting; with "auto" the hand of the side the blow came
    from (``struck_from`` "left" or "right", the automatic point being on that side),
    else the one nearer the target on the first frame the reach moves."""
    if s.hand != "auto":
        return s.hand
    if struck_from in ("left", "right") and s.impact_point is None:
        return struck_from
    F = base.num_frames
    k = min(plan.reach_start + (1 if plan.t_reach > 1 else 0), F - 1)  # as _reach.reach_hand: the first frame moved
    dist = {}
    for sd in ("right", "left"):
        c = anatomy.palm_point(base, sd, rolemap=rolemap)
        h = anatomy.arm_joints(base.skeleton, sd, rolemap)[2]
        dist[sd] = float(np.linalg.norm(_reach.contact_positions(base, h, c, world)[k] - target[k]))
    return min(dist, key=lambda sd: (dist[sd], sd != "right"))


def _solve(base: Motion, s: PainSettings, plan: HandPlan, windows: ArmWindows, pops: Pops, struck_from,
           rolemap, world, clips=None, body=None) -> Hand:
    bone, point, impact_side, impact_reason = _impact(base, s, rolemap, struck_from)
    target = _reach.impact_target(base, bone, point, world)
    side = _side(base, s, plan, target, world, rolemap, struck_from)
    contact = anatomy.palm_point(base, side, rolemap=rolemap)
    search = _Search(base, s, plan, windows, pops, target, side, contact, rolemap, clips,
                     _head_room(body, side, world, contact))
    reach, profile, options = search.run()
    return Hand(reach, profile, options, bone, point, search.contact, side, impact_side, impact_reason)


def _head_room(body, side: str, world, contact=None):
    """The :class:`painanim.reach.HeadRoom` the ``side`` arm keeps out of: the head of
    ``body`` (:func:`_body_of`) with ``HEAD_MARGIN`` of the figure height, the palm side
    of the hand from ``contact`` (the palm point measured on the base motion); None
    without a body."""
    if body is None:
        return None
    centre = body.segments(world, ("head",))[0][:, 0]
    tip = body.capsules[f"fingers_{side[0]}"].point_b
    return _reach.HeadRoom(centre, body.capsules["head"].radius + HEAD_MARGIN * body.height, tip,
                           body.segments(world, ("neck", "chest", "abdomen")), palm=contact)


def _failure(hand: Hand) -> float:
    """How far the reach misses its limits: the worse of pop and arm-swing ratio over
    their limits (at most 1 when it holds)."""
    o = hand.options
    return max(max(o["pop_ratio"]) / HAND_POP_LIMIT, o["arm_swing_ratio"] / ARM_STEP_LIMIT)


def _head_depth(hand: Hand, body) -> float:
    """How deep and how long the reaching arm is inside the head over the hand stages:
    the sum over frames of its capsules' depth in the head of ``body``
    (:func:`painanim.body.clearance`); 0 when it stays out or without a ``body``."""
    lo, hi = hand.profile.reach[0], max(hand.profile.release[1], hand.profile.reach[1])
    m = hand.reach.motion.frames(lo, hi)
    if body is None or m.num_frames == 0:
        return 0.0
    c = _body.clearance(m, _body.limb_names(hand.side), volumes=("head",), body=body)
    return float(np.maximum(-c.min(axis=(1, 2)), 0.0).sum())


def _probe_depth(base: Motion, s: PainSettings, plan: HandPlan, side: str, struck_from, rolemap, world,
                 body) -> float:
    """:func:`_head_depth` of one plain reach of the ``side`` hand onto the point it
    would hold (``struck_from`` as for :func:`_impact`), with the plan's timing and the
    default policy: a cheap look at an option before searching it."""
    if body is None:
        return 0.0
    s = dataclasses.replace(s, hand=side)
    bone, point, _, _ = _impact(base, s, rolemap, struck_from)
    target = _reach.impact_target(base, bone, point, world)
    profile = _reach.reach_profile(base.num_frames, plan.reach_start, plan.t_reach, hold_until=plan.release_at,
                                   t_release=plan.t_release, curve=s.hand_curve)
    contact = anatomy.palm_point(base, side, rolemap=rolemap)
    reach = _reach.reach_hand(base, target, profile, side, arc="auto" if s.arc is None else tuple(s.arc),
                              contact=contact, rolemap=rolemap, head=_head_room(body, side, world, contact))
    return _head_depth(Hand(reach, profile, {}, bone, point, None, side, "", ""), body)


def _body_of(base: Motion, s: PainSettings, rolemap, world):
    """:func:`painanim.body.body_model` of ``base``, or None when its skeleton lacks a
    role the body needs."""
    try:
        return _body.body_model(base, s.head_radius, rolemap, world)
    except ValueError:
        return None


def build(base: Motion, s: PainSettings, plan: HandPlan, windows: ArmWindows, pops: Pops,
          struck_from: str | None = None, clips=None) -> Hand:
    """The palm to the impact point on ``base`` (the body stages) as ``plan`` says;
    ``struck_from`` is the side the blow came from (front, back, left, right), if known.
    With ``hand="auto"`` the hand on the struck side reaches first.  A side of the head
    the arm cannot hold without popping or swinging its elbow round gives way to the
    rear of the head (held by that hand) when that holds better, unless with
    ``hand="auto"`` the other hand holds that side with its arm no deeper in the head
    than the rear's hold (reaching across, an arm may pass through the head); the
    reason says so.  A hand the settings chose that would reach across the head to the
    far side holds the rear of the head when its arm goes less deep into the head there.  ``clips``:
    ``(walk, reaction)`` as prepared (result skeleton and rate), whose arm the release
    may not outrun."""
    rolemap = _blend._detect_roles(base.skeleton)
    world = base.forward_kinematics()
    body = _body_of(base, s, rolemap, world)
    hand = _solve(base, s, plan, windows, pops, struck_from, rolemap, world, clips, body)
    lateral = struck_from in ("left", "right") and s.impact_point is None
    rear = None   # the rear of the head held by the hand of ``hand``, solved once if needed
    depth = _head_depth(hand, body) if lateral and s.hand != "auto" and hand.side != struck_from else 0.0
    if depth > 0.0:
        # the hand the settings chose reaches across the head to the far side: the rear of
        # the head instead, when its arm goes less deep into the head there
        rear = _solve(base, s, plan, windows, pops, None, rolemap, world, clips, body)
        if _head_depth(rear, body) < depth:
            why = (f"the blow came from the {struck_from}, but the {hand.side} arm (the Hand setting) would pass "
                   f"through the head reaching across to that side: the rear of the head")
            return dataclasses.replace(rear, impact_reason=why)
    if not (lateral and _failure(hand) > 1.0):
        if lateral and s.hand == "auto":
            why = f"the blow came from the {struck_from}; the {hand.side} hand holds it (the hand on that side)"
            return dataclasses.replace(hand, impact_reason=why)
        return hand
    nor = ""
    if s.hand == "auto":
        # the other hand, if it holds the struck side, before giving up the side, unless
        # reaching across it passes through the head deeper than the rear's hold would
        other = "left" if hand.side == "right" else "right"
        if _probe_depth(base, s, plan, other, struck_from, rolemap, world, body) > _probe_depth(
                base, s, plan, hand.side, None, rolemap, world, body):
            nor = f", and the {other} arm would pass through the head reaching across"
        else:
            alt = _solve(base, dataclasses.replace(s, hand=other), plan, windows, pops, struck_from, rolemap, world,
                         clips, body)
            if _failure(alt) <= 1.0:
                why = (f"the blow came from the {struck_from}; the {other} hand holds it (the {hand.side} arm's "
                       f"elbow would swing or pop holding that side)")
                return dataclasses.replace(alt, impact_reason=why)
    if rear is None:
        rear = _solve(base, dataclasses.replace(s, hand=hand.side), plan, windows, pops, None, rolemap, world, clips,
                      body)
    if _failure(rear) < _failure(hand):
        why = (f"the blow came from the {struck_from}, but the {hand.side} arm cannot hold that side smoothly "
               f"(its elbow swings or pops){nor}: the rear of the head")
        return dataclasses.replace(rear, impact_reason=why)
    return hand
