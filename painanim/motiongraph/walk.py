"""The random walk through a motion graph (paper §8.2).

Seeded and reproducible; natural runs of 0.25 s or more (0.75 s on average) joined by
transitions, cheap ones preferred; never a jump onto a frame played within the tabu
window (1.1 s), so no one-second window can repeat back to back; starts at the
reference posture and ends at or near it (exact-length reachability plans the final
approach), so it can hand over to the next stage.
"""

from __future__ import annotations

import numpy as np

from .defaults import BLEND_SECONDS, END_LEVELS, END_TOLERANCE, MEAN_RUN_SECONDS, MIN_RUN_SECONDS, TABU_SECONDS
from .distance import posture_distance
from .graph import MotionGraph

# -- random walk ------------------------------------------------------------------------------

def _plan_horizon(num_steps: int, num_nodes: int) -> int:
    # Exact-length reachability needs (horizon x nodes) booleans; a few times the node
    # count ahead every node reaches every other in practice, so planning further ahead
    # adds nothing but memory.
    return int(min(num_steps, max(64, 4 * num_nodes), max(64, 20_000_000 // max(num_nodes, 1))))


class _Walker:
    """State of one random walk: the graph's arrays, tabu bookkeeping, lookahead."""

    def __init__(self, graph: MotionGraph, tabu: int, lookahead: int):
        self.g = graph
        self.tabu = tabu
        self.lookahead = lookahead
        self.N = graph.num_nodes
        src = graph.sources
        self.src = src
        nat = ~graph.transition
        self.nat_next = np.full(self.N, -1)
        self.nat_next[src[nat]] = graph.targets[nat]
        # run_end[v]: last node of v's natural run (natural successors are v+1, v+2, ...).
        run_end = np.arange(self.N)
        for v in range(self.N - 2, -1, -1):
            if self.nat_next[v] == v + 1:
                run_end[v] = run_end[v + 1]
        self.run_end = run_end
        self.last_visit = np.full(self.N, -10 ** 9, dtype=np.int64)

    def free(self, edges: np.ndarray, t: int) -> np.ndarray:
        """Transition edges whose target was not played within the tabu window."""
        return edges[t - self.last_visit[self.g.targets[edges]] > self.tabu]

    def escapes(self, v: int, t: int, steps_left: int) -> bool:
        """Whether a walk at node ``v`` at time ``t`` can leave its natural run by a free
        transition, if it plays the run on naturally, or ends within it (``steps_left``
        more frames).  Looks ``lookahead`` nodes ahead; farther than that, the run itself
        ages every target out of the tabu window."""
        end = self.run_end[v]
        if end - v > self.lookahead or end - v >= steps_left:
            return True
        g = self.g
        lo, hi = g.indptr[v], g.indptr[end + 1]
        tr = np.nonzero(g.transition[lo:hi])[0] + lo
        if len(tr) == 0:
            return False
        s = self.src[tr]
        w = g.targets[tr]
        # A skip ahead within the same run only brings the same dead end nearer.
        leaves = (w < v) | (w > end)
        s, w = s[leaves], w[leaves]
        t_s = t + (s - v)
        on_run = (w >= v) & (w <= s)  # played on the way, at its predicted time
        lv = np.where(on_run, t + (w - v), self.last_visit[w])
        return bool(np.any(t_s - lv > self.tabu))


def random_walk(graph: MotionGraph, num_frames: int, seed=0, *, tabu_seconds: float = TABU_SECONDS,
                min_run_seconds: float = MIN_RUN_SECONDS, mean_run_seconds: float = MEAN_RUN_SECONDS,
                end_frame: int = None, end_posture=None, end_run: int = None,
                end_tolerance: float = None, max_backtracks: int = None, return_info: bool = False):
    """A seeded random walk of exactly ``num_frames`` source frames through ``graph``.

    Start: the reference frame (through ``graph.lead_in`` when the reference is not
    itself a node).  End: the node nearest in posture to ``end_frame`` (a node's frame),
    to ``end_posture`` (root-relative positions ``(J, 3)``) or by default to the
    reference posture, among those the walk can reach in exactly the steps left and
    arrive at by a natural run of ``end_run`` frames (default 0.1 s, the blend length),
    so the last frame shows that posture itself, not a blend.  The final approach is
    planned by forward and backward reachability of exact length over the last
    ``_plan_horizon`` steps.  When no such ending keeps the tabu, ends a little
    farther from the best reachable one are accepted: a quarter, a half, all of
    ``end_tolerance`` (default half of ``d_threshold``) farther, and as a last resort
    any end (only walks too short to come back in time get there).

    Runs: after a transition the walk follows natural successors for at least
    ``min_run_seconds``, then leaves with a constant chance per frame so that runs
    last ``mean_run_seconds`` on average.  Transitions are drawn with weight
    ``exp(-3 cost / d_threshold)``, so cheap ones are preferred.  Tabu: a transition
    is never taken while its target frame was played within ``tabu_seconds`` (which
    also covers reusing a recent transition).  A back-to-back repetition of a window of
    W frames needs a jump onto a frame played W frames earlier, so with
    ``tabu_seconds >= W`` none can happen.  A lookahead avoids choices whose natural
    run ahead has no free way out; when the tabu still leaves no way out, the walk
    rolls back (one tabu window, then twice as far for each failure in a row) and walks
    again with fresh draws.  Only after ``max_backtracks`` roll-backs in a row (default
    12), or ``max(4 max_backtracks, num_frames / 8)`` in all, does it take the least
    recent tabu jump, counted as ``tabu_violations`` in the info.

    ``seed`` goes to ``numpy.random.default_rng``: the same graph, length and seed give
    the same frames.  Returns the frames ``(num_frames,)`` int64, or ``(frames, info)``
    with ``return_info``.  Does not mutate ``graph``.
    """
    num_frames = int(num_frames)
    if num_frames < 1:
        raise ValueError("num_frames must be at least 1")
    rng = np.random.default_rng(seed)
    g = graph
    N = g.num_nodes
    targets, is_tr = g.targets, g.transition
    fps = g.fps
    tabu = int(round(tabu_seconds * fps))
    min_run = int(round(min_run_seconds * fps))
    p_jump = 1.0 / max(1.0, (mean_run_seconds - min_run_seconds) * fps)
    end_run = max(2, int(round(BLEND_SECONDS * fps))) if end_run is None else max(0, int(end_run))
    budget = 12 if max_backtracks is None else int(max_backtracks)
    total_budget = max(4 * budget, num_frames // 8)
    end_tolerance = END_TOLERANCE * g.d_threshold if end_tolerance is None else float(end_tolerance)
    weights_all = np.exp(-3.0 * g.costs / max(g.d_threshold, 1e-300))
    info = {"tabu_violations": 0, "backtracks": 0, "planned_steps": 0}
    out = [int(f) for f in g.lead_in[:num_frames]]
    if len(out) == num_frames:
        frames = np.asarray(out, dtype=np.int64)
        return (frames, info) if return_info else frames

    if end_posture is not None:
        end_pos = np.asarray(end_posture, dtype=float)
    elif end_frame is None:
        end_pos = g.reference_posture
    else:
        try:
            end_pos = g.positions[g.node_of(int(end_frame))]
        except KeyError:
            raise ValueError(f"end_frame {end_frame} is not a node of the graph; pass its posture "
                             "as end_posture") from None
    end_dist = posture_distance(g.positions, end_pos)

    walker = _Walker(g, tabu, lookahead=2 * tabu + 2)
    src_of = walker.src
    last_visit = walker.last_visit
    base = len(out)
    nodes = []      # node of every walked frame from ``base`` on
    undo = []       # previous last_visit of that node, to roll back
    runs = []       # frames since the last transition, at each walked frame
    plan = None     # (made at t, tail, back): back[m] = nodes reaching the pre-end node in m steps

    def make_plan(cur, rem):
        reach = [np.zeros(N, bool)]
        reach[0][cur] = True
        for _ in range(rem):
            if len(reach) > 1 and reach[-1] is reach[-2]:
                reach.append(reach[-1])     # a fixed point: every later step is the same set
                continue
            nxt = np.zeros(N, bool)
            nxt[targets[reach[-1][src_of]]] = True
            reach.append(reach[-1] if np.array_equal(nxt, reach[-1]) else nxt)
        # The longest natural tail (up to end_run) some reachable end allows.
        for tail in range(min(end_run, rem), -1, -1):
            pre = np.nonzero(reach[rem - tail] & (walker.run_end - np.arange(N) >= tail))[0]
            if len(pre):
                break
        # Any end within end_tolerance of the best reachable one will do: the freedom
        # lets the walk keep its tabu and run lengths on the final approach.
        d_pre = end_dist[pre + tail]
        best = d_pre.min()
        back = np.zeros((rem - tail + 1, N), bool)
        slack = np.inf if np.isinf(END_LEVELS[level]) else end_tolerance * END_LEVELS[level]
        back[0, pre[d_pre <= best + slack]] = True
        for m in range(1, rem - tail + 1):
            if m > 1 and np.array_equal(back[m - 1], back[m - 2]):
                back[m:] = back[m - 1]      # a fixed point: the rest are the same set
                break
            back[m, src_of[back[m - 1][targets]]] = True
        info["planned_steps"] = rem
        info["best_end_distance"] = float(best)
        info["end_tolerance"] = slack
        return tail, back

    def allowed(cur, rem):
        edges = np.arange(g.indptr[cur], g.indptr[cur + 1])
        if plan is not None:
            _, tail, back = plan
            if rem <= tail:
                return edges[~is_tr[edges]]
            return edges[back[rem - tail - 1][targets[edges]]]
        return edges

    def choose(cur, t, rem, since_jump):
        """The next edge, or None when every way out is tabu."""
        edges = allowed(cur, rem)
        natural = edges[~is_tr[edges]]
        free = walker.free(edges[is_tr[edges]], t)
        nat_ok = len(natural) > 0 and walker.escapes(int(targets[natural[0]]), t, rem - 1)
        if len(natural) and (not len(free) or (nat_ok and (since_jump < min_run or rng.random() >= p_jump))):
            return int(natural[0])
        if len(free) == 0:
            return None
        if len(free) > 1:
            # Weighted random order (Efraimidis-Spirakis keys), tried until one escapes.
            keys = rng.random(len(free)) ** (1.0 / weights_all[free])
            free = free[np.argsort(-keys, kind="stable")]
        if not nat_ok:
            # A skip ahead within a run that has no way out has none either.
            tg = targets[free]
            free = free[(tg < cur) | (tg > walker.run_end[cur])]
        for e in free[:64]:
            if walker.escapes(int(targets[e]), t, rem - 1):
                return int(e)
        if nat_ok:
            return int(natural[0])
        return int(free[0]) if len(free) else None

    def walk_to(t0):
        while base + len(nodes) > t0:
            last_visit[nodes.pop()] = undo.pop()
            runs.pop()

    nodes.append(g.entry)
    undo.append(int(last_visit[g.entry]))
    runs.append(0)
    last_visit[g.entry] = base
    horizon = _plan_horizon(num_frames - base - 1, N)
    retries, span, ok_until = 0, tabu, 0
    level = 0  # index into END_LEVELS; grows when a planned ending fails
    while base + len(nodes) < num_frames:
        t = base + len(nodes)
        rem = num_frames - t  # steps still to take, this one included
        cur = nodes[-1]
        if plan is None and rem <= horizon:
            plan = (t,) + make_plan(cur, rem)
        e = choose(cur, t, rem, runs[-1])
        if e is not None and t >= ok_until:
            retries, span = 0, tabu  # past the dead end that caused the last roll-back
        if e is None and retries < budget and info["backtracks"] < total_budget:
            # Roll back and walk again with fresh draws; each failure in a row looks
            # twice as far back for the choice that led here.
            if retries == 0:
                ok_until = t + 1
            retries += 1
            info["backtracks"] += 1
            t0 = max(base + 1, t - span)
            span = min(2 * span, num_frames)
            walk_to(t0)
            if plan is not None and t0 <= plan[0]:
                # The planned ending did not work out: allow ends a little farther.
                plan = None
                level = min(level + 1, len(END_LEVELS) - 1)
            continue
        if e is None:
            # Nothing worked: the jump whose target was played longest ago.
            edges = allowed(cur, rem)
            if len(edges) == 0:
                edges = np.arange(g.indptr[cur], g.indptr[cur + 1])
            e = int(edges[np.argmin(last_visit[targets[edges]])])
            info["tabu_violations"] += 1
            retries, span = 0, tabu
        nxt = int(targets[e])
        nodes.append(nxt)
        undo.append(int(last_visit[nxt]))
        runs.append(0 if is_tr[e] else runs[-1] + 1)
        last_visit[nxt] = t
    frames = np.concatenate((np.asarray(out, dtype=np.int64), g.frames[np.asarray(nodes, dtype=np.int64)]))
    return (frames, info) if return_info else frames
