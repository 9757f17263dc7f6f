"""The hurt loop's synthesis (paper §8): selection, graph and walk, blended into a Motion.

:func:`synthesize_loop` plays the walk's frames with a short blend at each transition
(an offset from the frame the old run would have shown next, faded out by slerp on
rotations and lerp on translations), and carries the root-motion joint's ground-plane
position continuously across transitions, easing it back onto the source, so the
character neither slides nor jumps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import quat
from ..motion import Motion
from .defaults import (
    BLEND_SECONDS,
    COVERAGE,
    MEAN_RUN_SECONDS,
    MIN_RUN_SECONDS,
    ROOT_SETTLE_SECONDS,
    TABU_SECONDS,
)
from .distance import body_joints, posture_distance, root_relative_positions
from .graph import MotionGraph, build_graph
from .stationary import LoopSelection, default_speed_threshold, longest_stationary_stretch, selective_loop
from .walk import random_walk

# -- synthesis --------------------------------------------------------------------------------

@dataclass
class LoopReport:
    """Figures of a synthesized hurt loop.

    nodes, edges        size of the pruned graph (edges include natural successors)
    transitions_used    number of transitions the walk took
    worst_transition_cost  largest posture distance among them (motion units; 0 if none)
    reference_frame     the §8.1 reference frame (the loop's first frame)
    first, last         the loop range searched (inclusive source frames)
    delta, d_threshold  posture-distance limits used (motion units)
    seconds             timings of each step
    frames              source frame of every output frame ``(num_frames,)``
    transitions         ``(output frame, from source frame, to source frame, cost)``
    end_frame           source frame of the last output frame
    end_distance        posture distance of the output's last frame to the reference (or
                        to ``end_frame``'s posture when one was asked for), motion units
    best_end_distance   the smallest such distance the graph allowed for this length
    kept_frames         frames kept by §8.1 (graph nodes before pruning)
    graph_transitions   transition edges of the pruned graph
    tabu_violations     transitions the walk was forced to take although tabu
    backtracks          roll-backs the walk needed to keep its tabu
    speed_threshold     ground-speed threshold used (motion units per second)
    blend_frames        length of each transition blend
    figure_height       the figure's height (motion units), for relative figures
    """

    nodes: int
    edges: int
    transitions_used: int
    worst_transition_cost: float
    reference_frame: int
    first: int
    last: int
    delta: float
    d_threshold: float
    seconds: dict
    frames: np.ndarray = None
    transitions: list = field(default_factory=list)
    end_frame: int = -1
    end_distance: float = 0.0
    best_end_distance: float = 0.0
    kept_frames: int = 0
    graph_transitions: int = 0
    tabu_violations: int = 0
    backtracks: int = 0
    speed_threshold: float = 0.0
    blend_frames: int = 0
    figure_height: float = 0.0


def _fade(m: np.ndarray, length: int) -> np.ndarray:
    """Weight of a transition offset ``m`` frames after it: 1 at 0, easing to 0 at ``length``."""
    x = np.clip(np.asarray(m, dtype=float) / max(length, 1), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def blend_transitions(motion: Motion, frames, blend_frames: int, *,
                      root_settle_frames: int = None, world=None) -> Motion:
    """The source ``frames`` played in order, with every jump blended so it does not pop.

    At each jump the pose the old run would have shown next (its natural successor) is
    taken as the start, and the difference to the new run is faded out over
    ``blend_frames`` with an ease-in-ease-out weight: slerp from that offset to
    identity on every joint's local rotation (shorter arc), lerp on local
    translations.  The root-motion joint's ground-plane position is carried on
    continuously at the jump and eased back onto the source over
    ``root_settle_frames`` (default 1 s), so a stationary figure neither jumps nor
    drifts away over a long loop; its height follows the clip.  ``world`` may pass
    ``motion.forward_kinematics()``.  Does not mutate ``motion``.
    """
    frames = np.asarray(frames, dtype=np.int64)
    if root_settle_frames is None:
        root_settle_frames = max(1, int(round(ROOT_SETTLE_SECONDS * motion.fps)))
    b = max(1, int(blend_frames))
    settle = max(1, int(root_settle_frames))
    src_root = motion.root_positions(world)[:, list(motion.ground_axes)]
    rot = motion.rotations[frames].copy()
    tr = motion.translations[frames].copy()
    jumps = np.nonzero(frames[1:] != frames[:-1] + 1)[0] + 1
    DQ, DT, DG = _jump_offsets(motion, src_root, frames, jumps, b, settle)
    ground = np.zeros((len(frames), 2))
    if len(jumps):
        ground = _fade_offsets(rot, tr, jumps, DQ, DT, DG, b, settle)
    _pin_root(motion, rot, tr, src_root[frames] + ground)
    return motion.replace(skeleton=motion.skeleton.copy(), translations=tr, rotations=rot,
                          warnings=list(motion.warnings))


def _jump_offsets(motion: Motion, src_root: np.ndarray, frames: np.ndarray, jumps: np.ndarray, b: int,
                  settle: int) -> tuple:
    """The offsets a blend fades out at each jump: ``(DQ (K, J, 4), DT (K, J, 3), DG (K, 2))``.

    Rotation, translation and ground-position offsets from the new run's first source
    frame to the pose the output would have shown next.  In order, because a jump can
    fall inside the previous one's blend (``b`` frames; ``settle`` for the ground): the
    start pose is then what the output would have shown next, offset included.  The
    rotation offsets of the jumps past the previous one's blend (its offset faded to
    exactly the identity: most of them) are made all at once.
    """
    rot_src, tr_src = motion.rotations, motion.translations
    F, J = motion.num_frames, rot_src.shape[1]
    K = len(jumps)
    ident = quat.identity((J,))
    came = np.minimum(frames[jumps - 1] + 1, F - 1)     # the frame the old run would have shown next
    went = frames[jumps]
    w = [0.0] * min(K, 1) + [float(_fade(int(jumps[n] - jumps[n - 1]), b)) for n in range(1, K)]
    DQ = np.empty((K, J, 4))
    DT = np.empty((K, J, 3))
    DG = np.empty((K, 2))
    alone = np.flatnonzero(np.asarray(w) == 0.0)
    if len(alone):
        DQ[alone] = quat.normalize(quat.mul(quat.mul(np.broadcast_to(ident, (len(alone), J, 4)),
                                                     rot_src[came[alone]]), quat.conjugate(rot_src[went[alone]])))
    for n_j in range(K):
        c, s = came[n_j], went[n_j]
        if n_j:
            if w[n_j] != 0.0:       # within the previous jump's blend: its offset goes on
                off_q = quat.slerp(ident, DQ[n_j - 1], np.full(J, w[n_j]))
                DQ[n_j] = quat.normalize(quat.mul(quat.mul(off_q, rot_src[c]), quat.conjugate(rot_src[s])))
            off_t = w[n_j] * DT[n_j - 1]
            off_g = _fade(int(jumps[n_j] - jumps[n_j - 1]), settle) * DG[n_j - 1]
        else:
            off_t, off_g = 0.0, 0.0
        DT[n_j] = tr_src[c] + off_t - tr_src[s]
        DG[n_j] = src_root[c] + off_g - src_root[s]
    return DQ, DT, DG


def _fade_offsets(rot: np.ndarray, tr: np.ndarray, jumps: np.ndarray, DQ, DT, DG, b: int, settle: int) -> np.ndarray:
    """Apply each jump's offsets (:func:`_jump_offsets`), faded out after it, in place.

    ``rot`` and ``tr`` are the played local rotations and translations ``(n, J, ...)``,
    modified in place over the ``b`` frames after each jump.  Returns the ground
    offset ``(n, 2)`` of every output frame, faded out over ``settle`` frames.
    """
    n = len(rot)
    ground = np.zeros((n, 2))
    seg = np.searchsorted(jumps, np.arange(n), side="right") - 1
    has = seg >= 0
    m = np.arange(n) - jumps[np.maximum(seg, 0)]
    w = np.where(has, _fade(m, b), 0.0)
    act = np.nonzero(w > 0)[0]
    if len(act):
        dq = DQ[seg[act]]
        wa = np.broadcast_to(w[act, None], dq.shape[:2])
        ident = quat.identity((rot.shape[1],))
        off = quat.slerp(np.broadcast_to(ident, dq.shape), dq, wa)
        rot[act] = quat.normalize(quat.mul(off, rot[act]))
        tr[act] += w[act, None, None] * DT[seg[act]]
    wg = np.where(has, _fade(m, settle), 0.0)
    ground[has] = wg[has, None] * DG[seg[has]]
    return ground


def _pin_root(motion: Motion, rot: np.ndarray, tr: np.ndarray, ground: np.ndarray) -> None:
    """Move the root-motion joint so its ground position is ``ground (n, 2)``, in place on ``tr``.

    Through its own translation (in its parent's frame), so a still joint above it
    (Bandai's joint_Root) stays still and stays the one that does not move.
    """
    g_axes = list(motion.ground_axes)
    hip = motion.hips_index()
    pos, grot = motion.replace(translations=tr, rotations=rot).forward_kinematics()
    shift = np.zeros((len(tr), 3))
    shift[:, g_axes] = ground - pos[:, hip, g_axes]
    parent = motion.skeleton.parents[hip]
    tr[:, hip] += shift if parent < 0 else quat.rotate(quat.conjugate(grot[:, parent]), shift)


@dataclass
class LoopGraph:
    """A loop range made ready for walks: its §8.1 selection and §8.2 graph, with the
    world pose and root-relative positions they were measured on and the timings."""

    selection: LoopSelection
    graph: MotionGraph
    world: tuple
    positions: np.ndarray
    seconds: dict


def loop_graph(motion: Motion, first: int, last: int, delta: float = None, d_threshold: float = None, *,
               speed_threshold: float = None, remove_heading: bool = False, minima: str = None,
               coverage: float = COVERAGE, min_gap: int = None, tabu_seconds: float = TABU_SECONDS,
               world=None) -> LoopGraph:
    """:func:`selective_loop` then :func:`build_graph` on ``first .. last`` (backward
    jumps shorter than the tabu window left out), as :func:`synthesize_loop` does;
    ``world`` may pass ``motion.forward_kinematics()``."""
    world = world if world is not None else motion.forward_kinematics()
    t = time.perf_counter()
    positions = root_relative_positions(motion, remove_heading=remove_heading, world=world)
    sel = selective_loop(motion, first, last, delta, speed_threshold=speed_threshold, world=world,
                         positions=positions)
    seconds = {"select": time.perf_counter() - t}
    graph = build_graph(motion, sel.frames, d_threshold, reference=sel.reference, min_gap=min_gap,
                        min_back=int(round(tabu_seconds * motion.fps)) + 1, minima=minima,
                        coverage=coverage, world=world, positions=positions)
    seconds.update({"graph_" + k: v for k, v in graph.seconds.items() if k != "total"})
    return LoopGraph(sel, graph, world, positions, seconds)


def synthesize_loop(motion: Motion, num_frames: int, first: int = None, last: int = None, seed=0,
                    delta: float = None, d_threshold: float = None, blend_frames: int = None, *,
                    search=None, search_seconds=None, end_frame: int = None,
                    remove_heading: bool = False, minima: str = None, coverage: float = COVERAGE,
                    tabu_seconds: float = TABU_SECONDS, min_run_seconds: float = MIN_RUN_SECONDS,
                    mean_run_seconds: float = MEAN_RUN_SECONDS,
                    root_settle_seconds: float = ROOT_SETTLE_SECONDS,
                    speed_threshold: float = None, min_gap: int = None, prepared: LoopGraph = None) -> tuple:
    """The hurt loop (§8): ``(Motion of exactly num_frames frames, LoopReport)``.

    ``first``/``last`` (inclusive) give the loop range; by default it is
    :func:`longest_stationary_stretch` within ``search``/``search_seconds``.  Then
    :func:`selective_loop` (``delta``, ``speed_threshold``), :func:`build_graph`
    (``d_threshold``, ``coverage``, ``min_gap``, ``minima``, ``remove_heading``;
    backward jumps shorter than the tabu window are left out), :func:`random_walk`
    (``seed``, ``tabu_seconds``, ``min_run_seconds``, ``mean_run_seconds``,
    ``end_frame``) and :func:`blend_transitions` (``blend_frames``, default 0.1 s of
    frames but at least 2; ``root_settle_seconds``).  ``prepared``: the
    :func:`loop_graph` of these same arguments, when the caller has it already.  The output starts at the
    reference posture and ends at or near the posture of ``end_frame`` (any source
    frame; default the reference), so it can hand over to the next stage.  Frame order
    inside natural runs is the source's.  The result has the input's skeleton (a
    copy), fps, axes and unit.  Does not mutate ``motion``.
    """
    t0 = time.perf_counter()
    seconds = {}
    world = prepared.world if prepared is not None else motion.forward_kinematics()
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    first, last = _loop_range(motion, first, last, prepared is not None, search=search,
                              search_seconds=search_seconds, speed_threshold=speed_threshold, world=world)
    seconds["stretch"] = time.perf_counter() - t0

    if prepared is None:
        prepared = loop_graph(motion, first, last, delta, d_threshold, speed_threshold=speed_threshold,
                              remove_heading=remove_heading, minima=minima, coverage=coverage, min_gap=min_gap,
                              tabu_seconds=tabu_seconds, world=world)
    sel, graph, positions = prepared.selection, prepared.graph, prepared.positions
    seconds.update(prepared.seconds)

    t = time.perf_counter()
    end_posture = None if end_frame is None else positions[int(end_frame)]
    if blend_frames is None:
        blend_frames = max(2, int(round(BLEND_SECONDS * motion.fps)))
    frames, info = random_walk(graph, num_frames, seed, tabu_seconds=tabu_seconds,
                               min_run_seconds=min_run_seconds, mean_run_seconds=mean_run_seconds,
                               end_posture=end_posture, end_run=blend_frames, return_info=True)
    seconds["walk"] = time.perf_counter() - t

    t = time.perf_counter()
    settle = max(1, int(round(root_settle_seconds * motion.fps)))
    out = blend_transitions(motion, frames, blend_frames, root_settle_frames=settle, world=world)
    out.name = f"{motion.name} hurt loop" if motion.name else "hurt loop"
    seconds["blend"] = time.perf_counter() - t

    trans = _taken_transitions(graph, positions, frames)
    # Measured on the output itself (its last frame), without heading removal.
    plain = root_relative_positions(motion, world=world) if remove_heading else positions
    end_distance = _end_distance(motion, out, plain[sel.reference if end_frame is None else int(end_frame)])
    seconds["total"] = time.perf_counter() - t0
    report = LoopReport(
        nodes=graph.num_nodes, edges=graph.num_edges, transitions_used=len(trans),
        worst_transition_cost=max((c for *_, c in trans), default=0.0),
        reference_frame=sel.reference, first=int(first), last=int(last), delta=sel.delta,
        d_threshold=graph.d_threshold, seconds=seconds, frames=frames, transitions=trans,
        end_frame=int(frames[-1]), end_distance=end_distance,
        best_end_distance=float(info.get("best_end_distance", end_distance)),
        kept_frames=len(sel.frames), graph_transitions=graph.num_transitions,
        tabu_violations=info["tabu_violations"], backtracks=info["backtracks"],
        speed_threshold=float(speed_threshold), blend_frames=int(blend_frames),
        figure_height=motion.figure_height())
    return out, report


def _loop_range(motion: Motion, first, last, prepared: bool, **stretch) -> tuple:
    """``(first, last)`` of the loop: as given, the missing ones from
    :func:`longest_stationary_stretch` (``stretch`` are its keyword arguments).

    Raises ValueError when a ``prepared`` loop graph comes without both.
    """
    if prepared and (first is None or last is None):
        raise ValueError("synthesize_loop: 'prepared' needs the first and last it was made from")
    if first is None or last is None:
        f0, l0 = longest_stationary_stretch(motion, **stretch)
        first = f0 if first is None else first
        last = l0 if last is None else last
    return first, last


def _taken_transitions(graph: MotionGraph, positions: np.ndarray, frames: np.ndarray) -> list:
    """``(output frame, from source frame, to source frame, cost)`` of every jump in ``frames``."""
    jumps = np.nonzero(frames[1:] != frames[:-1] + 1)[0] + 1
    trans = []
    for k in jumps:
        try:
            c = graph.edge_cost(int(frames[k - 1]), int(frames[k]))
        except KeyError:  # a jump inside the lead-in, from a node outside the component
            c = float(posture_distance(positions[frames[k - 1]], positions[frames[k] - 1]))
        trans.append((int(k), int(frames[k - 1]), int(frames[k]), c))
    return trans


def _end_distance(motion: Motion, out: Motion, goal: np.ndarray) -> float:
    """Posture distance of the last frame of ``out`` to the root-relative posture ``goal``."""
    last_pos = out.frames(out.num_frames - 1).world_positions()[0]
    # (The source's root-motion joint: a one-frame motion cannot tell which joint moves.)
    hip = motion.hips_index()
    return float(posture_distance((last_pos - last_pos[hip])[body_joints(motion)], goal))
