"""The quality figures measured on a result (docs/design.md §7, §8).

"Around a transition": the result frames from ``POP_WINDOW_SECONDS`` before its first
frame to the same after the end of its blend, and in each source clip every source frame
within that window of a frame those result frames come from (:mod:`.sources`).  A pop
ratio is the largest frame-to-frame joint jump of the result there over the largest such
jump of the sources there (limit ``POP_LIMIT``).
"""

from __future__ import annotations

import numpy as np

from .. import anatomy
from .. import quality as _quality
from .. import reach as _reach
from ..motion import Motion
from ..settings import PainSettings
from .hurt_loop import blend_frames
from .hurt_loop import jumps as loop_jumps
from .sources import REACTION_A, REACTION_B, WALK_A, WALK_B, SourceFrames
from .walk import WALK_JUMP_SECONDS

POP_WINDOW_SECONDS = 0.25   # "around" a transition, in the result and in the sources
POP_LIMIT = 1.5             # worst jump near a transition / worst jump in the sources around it
REPEAT_WINDOW_SECONDS = 1.0  # no window this long plays twice in a row in the hurt loop


def _as_array(source_frames) -> np.ndarray:
    if isinstance(source_frames, SourceFrames):
        return source_frames.array()
    return np.asarray(source_frames)


def _jumps(pos: np.ndarray) -> np.ndarray:
    """Largest joint displacement from each frame to the next ``(F-1,)``."""
    if len(pos) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)


def _source_reference(jumps: np.ndarray, frames, window: int) -> float:
    """Largest source jump within ``window`` frames of any of ``frames``."""
    f = np.asarray(frames, dtype=float)
    f = np.unique(np.round(f[np.isfinite(f)]).astype(np.int64))
    if len(f) == 0 or len(jumps) == 0:
        return 0.0
    mask = _quality.window_mask(len(jumps) + 1, f, window)
    ok = mask[:-1] & mask[1:]  # jump i goes from frame i to i + 1
    return float(jumps[ok].max()) if ok.any() else 0.0


class Pops:
    """Pop ratios of transitions (see :func:`quality_figures`), sources measured once."""

    def __init__(self, walk: Motion, reaction: Motion, source_frames, settings: PainSettings, fps: float):
        self.win = max(1, int(round(POP_WINDOW_SECONDS * fps)))
        self.jw = _jumps(walk.world_positions())
        self.jr = _jumps(reaction.world_positions())
        self.src = _as_array(source_frames)

    def frame_reference(self) -> np.ndarray:
        """``(F-1,)``: for the step from each result frame to the next, the largest source
        jump within the window of the source frames of the result frames within the
        window of it (the transition rule, applied around every frame)."""
        win = self.win
        best = np.full(len(self.src), -np.inf)
        for jumps, cols in ((self.jw, (WALK_A, WALK_B)), (self.jr, (REACTION_A, REACTION_B))):
            if len(jumps) == 0:
                continue
            # near[x]: the largest jump joining two frames within win of source frame x.
            padded = np.concatenate((np.full(win, -np.inf), jumps, np.full(win + 1, -np.inf)))
            near = np.lib.stride_tricks.sliding_window_view(padded, 2 * win)[:len(jumps) + 1].max(axis=1)
            for c in cols:
                f = self.src[:, c]
                ok = np.isfinite(f)
                idx = np.clip(np.round(np.where(ok, f, 0)).astype(np.int64), 0, len(near) - 1)
                best = np.maximum(best, np.where(ok, near[idx], -np.inf))
        padded = np.concatenate((np.full(win, -np.inf), best, np.full(win, -np.inf)))
        ref = np.lib.stride_tricks.sliding_window_view(padded, 2 * win + 1).max(axis=1)
        # The step f -> f+1 is judged by the stricter of the windows around its two frames.
        return np.minimum(ref[:-1], ref[1:])

    def windows(self, num_frames: int, transitions) -> list:
        """``(kind, first, length, lo, hi)``: each transition with the result frames
        ``lo .. hi`` (inclusive) around it."""
        return [(kind, first, length, max(0, first - self.win), min(num_frames - 1, first + length + self.win))
                for kind, first, length in transitions]

    def table(self, pos: np.ndarray, transitions, offset: int = 0) -> list:
        """The pop figures of ``transitions``; ``pos`` are the world positions of result
        frames ``offset ..`` (enough of them to cover every transition's window)."""
        jr = _jumps(pos)
        win = self.win
        out = []
        for kind, first, _length, lo, hi in self.windows(offset + len(pos), transitions):
            a, b = lo - offset, hi - offset
            if a < 0:
                raise ValueError("positions do not cover the transition's window")
            result_jump = float(jr[a:b].max()) if b > a else 0.0
            rows = self.src[lo:hi + 1]
            ref_w = _source_reference(self.jw, rows[:, [WALK_A, WALK_B]].ravel(), win)
            ref_r = _source_reference(self.jr, rows[:, [REACTION_A, REACTION_B]].ravel(), win)
            ref = max(ref_w, ref_r)
            ratio = result_jump / ref if ref > 0 else (0.0 if result_jump == 0 else float("inf"))
            out.append({"kind": kind, "frame": int(first), "frames": [int(lo), int(hi)], "jump": result_jump,
                        "walk_jump": ref_w, "reaction_jump": ref_r, "pop_ratio": ratio})
        return out


def transition_list(stages, loop_frames, loop_first: int, source_frames, settings: PainSettings, fps: float) -> list:
    """Every transition of a timeline: ``(kind, first frame, frames it blends over)``.

    Stage boundaries (except the first stage), each jump of the hurt loop and each jump
    of the looped walk.  Does not mutate its inputs.
    """
    sec = lambda x: max(1, int(round(x * fps)))  # noqa: E731
    length = {name: last - first + 1 for name, first, last in stages}
    blends = {"impact": sec(settings.blend_seconds), "lower_return": sec(settings.return_seconds),
              "return": max(sec(settings.return_seconds), length.get("hand_release", 0)),
              "hand_reach": length.get("hand_reach", 0), "hand_release": length.get("hand_release", 0)}
    src = _as_array(source_frames)
    inside_b = np.isfinite(src[:, WALK_B]) | np.isfinite(src[:, REACTION_B])
    out = []
    for name, first, last in stages:
        if name == "approach" or last < first:
            continue
        # A stage that starts with a jump inside one clip (the recovery) blends over it.
        run = int(np.argmin(inside_b[first:])) if not inside_b[first:].all() else len(src) - first
        out.append((name, int(first), max(blends.get(name, 0), run)))
    lf = np.asarray(loop_frames)
    for k in loop_jumps(lf):
        out.append(("loop_transition", int(loop_first + k), blend_frames(settings, fps)))
    walk_b = src[:, WALK_B]
    inside = np.isfinite(walk_b)
    for k in np.nonzero(inside[1:] & ~inside[:-1])[0] + 1:
        out.append(("walk_cycle_jump", int(k), int(round(WALK_JUMP_SECONDS * fps))))
    return sorted(out, key=lambda t: t[1])


def _palm_figures(final: Motion, reach, hand_info: dict, world) -> dict:
    """``palm_error_max`` (the palm as anyone measures it on the result,
    ``anatomy.palm_point``), ``palm_error_contact`` (the contact the IK was given; they
    differ by the fixed point's last step, well under a mm), ``held_frames`` and
    ``unreachable_held_frames`` (see :func:`quality_figures`)."""
    out = {}
    target = _reach.impact_target(final, hand_info["bone"], hand_info["point"], world)
    palm = anatomy.palm_point(final, reach.side)
    held = (reach.weight >= 1.0) & reach.reachable
    for key, c in (("palm_error_max", palm), ("palm_error_contact", reach.contact)):
        err = np.linalg.norm(_reach.contact_positions(final, reach.joints[2], c, world) - target, axis=-1)
        out[key] = float(err[held].max()) if held.any() else 0.0
    out["held_frames"] = int((reach.weight >= 1.0).sum())
    out["unreachable_held_frames"] = int(((reach.weight >= 1.0) & ~reach.reachable).sum())
    return out


def quality_figures(final: Motion, stages, source_frames, walk: Motion, reaction: Motion, settings: PainSettings,
                    fps: float, *, loop_frames, walk_aligned: Motion, full_return: int, reach=None,
                    hand_info=None, pop_table=None, reaction_world=None) -> dict:
    """The quality figures of the result (docs/design.md §7, §8).

    ``transitions``: for every transition (:func:`transition_list`), the largest
    frame-to-frame jump of any joint's world position over the result frames from
    ``POP_WINDOW_SECONDS`` before it to the same after its blend, and the largest such
    jump in each source clip (prepared: result skeleton, output rate) over the source
    frames those result frames come from (``source_frames``), widened by the same
    window; ``pop_ratio`` = result / the larger source figure (limit ``POP_LIMIT``).
    ``worst_frame_ratio`` (at ``worst_frame``): the same rule around every frame.
    ``bone_length_error``: largest difference between a bone's length on any frame and
    its rest length (joints without position channels).  ``palm_error_max``: largest
    distance from the palm (``anatomy.palm_point`` of the result) to the target
    (``_reach.impact_target``) over held frames (weight 1) where the target is within the
    arm's reach (``palm_error_contact``: the same with the contact the IK was given).
    ``loop_back_to_back_repeats``: windows of
    ``REPEAT_WINDOW_SECONDS`` of loop source frames that play twice in a row.
    ``final_walk_error``: largest joint distance between the result and
    ``walk_aligned`` after ``full_return``.  ``quality``: the animator's-eye figures
    (:func:`painanim.quality.measure`; ``reaction_world`` the prepared reaction's
    forward kinematics, when known).  Does not mutate its inputs.
    """
    out = {}
    world = final.forward_kinematics()
    pos = world[0]
    sk = final.skeleton
    fixed = np.nonzero((sk.parents >= 0) & ~sk.position_channels)[0]
    lengths = np.linalg.norm(pos[:, fixed] - pos[:, sk.parents[fixed]], axis=-1)
    rest = np.linalg.norm(sk.offsets[fixed], axis=-1)
    out["bone_length_error"] = float(np.abs(lengths - rest).max()) if len(fixed) else 0.0

    loop_first = [st for st in stages if st[0] == "hurt_loop"][0][1]
    pops = pop_table if pop_table is not None else Pops(walk, reaction, source_frames, settings, fps)
    trans = pops.table(pos, transition_list(stages, loop_frames, loop_first, source_frames, settings, fps))
    out["transitions"] = trans
    out["worst_pop_ratio"] = max((t["pop_ratio"] for t in trans), default=0.0)
    out["pop_limit"] = POP_LIMIT
    # The same rule around every frame, not only around the transitions (stricter: a
    # step is judged by the window of each of its frames).
    steps = _jumps(pos)
    if len(steps):
        ratio = steps / np.maximum(pops.frame_reference(), 1e-300)
        k = int(np.argmax(ratio))
        out["worst_frame_ratio"] = float(ratio[k])
        out["worst_frame"] = k

    if reach is not None:
        out.update(_palm_figures(final, reach, hand_info, world))

    frames = np.asarray(loop_frames)
    w1 = max(1, int(round(REPEAT_WINDOW_SECONDS * fps)))
    repeats = 0
    if len(frames) >= 2 * w1:
        win_view = np.lib.stride_tricks.sliding_window_view(frames, w1)
        repeats = int(np.all(win_view[:-w1] == win_view[w1:], axis=1).sum())
    out["loop_back_to_back_repeats"] = repeats

    done = int(full_return)
    lr_first = [st for st in stages if st[0] == "lower_return"][0][1]
    if done < len(pos):
        wal = walk_aligned.world_positions()[done - lr_first:]
        out["final_walk_error"] = float(np.abs(pos[done:] - wal[:len(pos) - done]).max())
        out["final_walk_frames"] = int(len(pos) - done)
    else:
        out["final_walk_error"] = 0.0
        out["final_walk_frames"] = 0
    src = _as_array(source_frames)
    out["quality"] = _quality.measure(final, stages, src[:, [WALK_A, WALK_B]], src[:, [REACTION_A, REACTION_B]], walk,
                                      reaction, reach.side if reach is not None else settings.hand, world=world,
                                      walk_world=walk.forward_kinematics(), reaction_world=reaction_world)
    return out
