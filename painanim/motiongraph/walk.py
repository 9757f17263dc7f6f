"""The random walk through a motion graph (paper §8.2).

Seeded and reproducible; natural runs of 0.25 s or more (0.75 s on average) joined by
transitions, cheap ones preferred; never a jump onto a frame played within the tabu
window (1.1 s), so no one-second window can repeat back to back; starts at the
reference posture and ends at or near it (exact-length reachability plans the final
approach), so it can hand over to the next stage.
"""

from __future__ import annotations

from typing import NamedTuple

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
    fps = g.fps
    tabu = int(round(tabu_seconds * fps))
    end_run = max(2, int(round(BLEND_SECONDS * fps))) if end_run is None else max(0, int(end_run))
    lead = np.asarray(g.lead_in[:num_frames], dtype=np.int64)
    if len(lead) == num_frames:
        info = {"tabu_violations": 0, "backtracks": 0, "planned_steps": 0}
        return (lead, info) if return_info else lead
    end_dist = posture_distance(g.positions, _end_posture(g, end_frame, end_posture))
    walk = _Walk(g, num_frames, rng, len(lead), end_dist, tabu=tabu, min_run=int(round(min_run_seconds * fps)),
                 p_jump=1.0 / max(1.0, (mean_run_seconds - min_run_seconds) * fps), end_run=end_run,
                 end_tolerance=END_TOLERANCE * g.d_threshold if end_tolerance is None else float(end_tolerance),
                 budget=12 if max_backtracks is None else int(max_backtracks))
    frames = np.concatenate((lead, g.frames[walk.run()]))
    return (frames, walk.info) if return_info else frames


def _end_posture(graph: MotionGraph, end_frame, end_posture) -> np.ndarray:
    """The posture a walk ends near (see :func:`random_walk`); raises ValueError when
    ``end_frame`` is not a node."""
    if end_posture is not None:
        return np.asarray(end_posture, dtype=float)
    if end_frame is None:
        return graph.reference_posture
    try:
        return graph.positions[graph.node_of(int(end_frame))]
    except KeyError:
        raise ValueError(f"end_frame {end_frame} is not a node of the graph; pass its posture "
                         "as end_posture") from None


def _run_ends(graph: MotionGraph) -> np.ndarray:
    """Last node of each node's natural run ``(N,)`` (natural successors are v+1, v+2, ...)."""
    N = graph.num_nodes
    nat = ~graph.transition
    nat_next = np.full(N, -1)
    nat_next[graph.sources[nat]] = graph.targets[nat]
    run_end = np.arange(N)
    for v in range(N - 2, -1, -1):
        if nat_next[v] == v + 1:
            run_end[v] = run_end[v + 1]
    return run_end


class _Plan(NamedTuple):
    """A planned final approach, made at output frame ``made_at``: the last ``tail``
    frames are natural, and ``back[m]`` marks the nodes from which an accepted end is
    ``m`` steps (plus the tail) away."""

    made_at: int
    tail: int
    back: np.ndarray


class _Walk:
    """One random walk through a graph while it is made: the rules and every piece of state.

    Rules (fixed): the graph's arrays, ``tabu`` (frames), ``lookahead`` (nodes),
    ``min_run`` (frames), ``p_jump`` (chance per frame to leave a run), ``end_run``,
    ``end_tolerance``, the roll-back ``budget`` (in a row) and ``total_budget``, and the
    planning ``horizon``.  State: ``nodes`` walked from output frame ``base`` on, the
    ``last_visit`` time of every node with ``undo`` (what each step overwrote) and
    ``runs`` (frames since the last transition at each step), so that a roll-back
    restores all of them; the ``plan`` of the final approach (None until the walk is
    within the horizon of its end, or after the plan failed) and ``level``, the index
    into ``END_LEVELS`` of how far from the best end it may land; ``retries`` (roll-backs
    in a row), ``span`` (how far the next one goes back) and ``ok_until`` (the frame
    past the dead end that caused them); and the figures in ``info``.  Per node, made
    when first needed and never changed: its out-edges split into natural and
    transition ones (:meth:`out_edges`) and the ways out of its natural run
    (:meth:`_run_exits`).  Nothing here touches the graph.
    """

    def __init__(self, graph: MotionGraph, num_frames: int, rng, base: int, end_dist: np.ndarray, *,
                 tabu: int, min_run: int, p_jump: float, end_run: int, end_tolerance: float, budget: int):
        self.g = graph
        self.targets, self.is_tr, self.src = graph.targets, graph.transition, graph.sources
        self.N = graph.num_nodes
        self.run_end = _run_ends(graph)
        self.run_end_list = self.run_end.tolist()
        self._exits, self._split = {}, {}   # per node, made when first needed (escapes, out_edges)
        self.weights = np.exp(-3.0 * graph.costs / max(graph.d_threshold, 1e-300))
        self.num_frames, self.rng, self.base, self.end_dist = num_frames, rng, base, end_dist
        self.tabu, self.lookahead, self.min_run, self.p_jump = tabu, 2 * tabu + 2, min_run, p_jump
        self.end_run, self.end_tolerance = end_run, end_tolerance
        self.budget, self.total_budget = budget, max(4 * budget, num_frames // 8)
        self.horizon = _plan_horizon(num_frames - base - 1, self.N)
        self.last_visit = np.full(self.N, -10 ** 9, dtype=np.int64)
        self.nodes, self.undo, self.runs = [], [], []
        self.plan, self.level = None, 0
        self.retries, self.span, self.ok_until = 0, tabu, 0
        self.info = {"tabu_violations": 0, "backtracks": 0, "planned_steps": 0}

    @property
    def t(self) -> int:
        """Output frame of the next step."""
        return self.base + len(self.nodes)

    def run(self) -> np.ndarray:
        """Walk from the graph's entry to the end: the nodes of frames ``base ..`` ``(n,)`` int64."""
        self.push(self.g.entry, self.base, natural=False)
        while self.t < self.num_frames:
            self.step()
        return np.asarray(self.nodes, dtype=np.int64)

    def push(self, node: int, t: int, natural: bool) -> None:
        """Play ``node`` at output frame ``t``, reached by a natural successor or not."""
        self.nodes.append(node)
        self.undo.append(int(self.last_visit[node]))
        self.runs.append(self.runs[-1] + 1 if natural else 0)
        self.last_visit[node] = t

    def rewind(self, t0: int) -> None:
        """Undo every step from output frame ``t0`` on."""
        while self.t > t0:
            self.last_visit[self.nodes.pop()] = self.undo.pop()
            self.runs.pop()

    def step(self) -> None:
        """One frame on, or a roll-back when every way on is tabu (budget permitting)."""
        t = self.t
        rem = self.num_frames - t  # steps still to take, this one included
        cur = self.nodes[-1]
        if self.plan is None and rem <= self.horizon:
            self.plan = self.make_plan(cur, rem, t)
        e = self.choose(cur, t, rem, self.runs[-1])
        if e is not None and t >= self.ok_until:
            self.retries, self.span = 0, self.tabu  # past the dead end that caused the last roll-back
        if e is None and self.retries < self.budget and self.info["backtracks"] < self.total_budget:
            self.roll_back(t)
            return
        if e is None:
            e = self.least_recent_jump(cur, rem)
        self.push(int(self.targets[e]), t, natural=not self.is_tr[e])

    def roll_back(self, t: int) -> None:
        """Go back to walk again with fresh draws; each failure in a row looks twice as far
        back for the choice that led here.  A planned ending rolled back past is dropped
        and ends a little farther are allowed."""
        if self.retries == 0:
            self.ok_until = t + 1
        self.retries += 1
        self.info["backtracks"] += 1
        t0 = max(self.base + 1, t - self.span)
        self.span = min(2 * self.span, self.num_frames)
        self.rewind(t0)
        if self.plan is not None and t0 <= self.plan.made_at:
            self.plan = None
            self.level = min(self.level + 1, len(END_LEVELS) - 1)

    def least_recent_jump(self, cur: int, rem: int) -> int:
        """When nothing worked: the edge whose target was played longest ago (a tabu violation)."""
        edges = self.allowed(cur, rem)
        if len(edges) == 0:
            edges = np.arange(self.g.indptr[cur], self.g.indptr[cur + 1])
        e = int(edges[np.argmin(self.last_visit[self.targets[edges]])])
        self.info["tabu_violations"] += 1
        self.retries, self.span = 0, self.tabu
        return e

    def free(self, edges: np.ndarray, t: int, targets: np.ndarray = None) -> np.ndarray:
        """Transition edges whose target (``targets``, when given: theirs) was not played
        within the tabu window."""
        targets = self.targets[edges] if targets is None else targets
        return edges[self.last_visit[targets] < t - self.tabu]

    def escapes(self, v: int, t: int, steps_left: int) -> bool:
        """Whether a walk at node ``v`` at time ``t`` can leave its natural run by a free
        transition, if it plays the run on naturally, or ends within it (``steps_left``
        more frames).  Looks ``lookahead`` nodes ahead; farther than that, the run itself
        ages every target out of the tabu window."""
        span = self.run_end_list[v] - v
        if span > self.lookahead or span >= steps_left:
            return True
        exits = self._exits.get(v)
        if exits is None:
            exits = self._exits[v] = self._run_exits(v)
        always, ahead, w = exits
        # A jump from the run's node s onto w (s - v steps on) is free when its target was
        # last played more than the tabu window before: t + ahead - last_visit[w] > tabu.
        return always or (len(w) > 0 and bool((ahead - self.last_visit[w] > self.tabu - t).any()))

    def _run_exits(self, v: int) -> tuple:
        """``(always, ahead, w)``: the transitions out of the natural run from node ``v``
        on (to its ``run_end``) that leave it (a skip ahead within the same run only
        brings the same dead end nearer): ``always`` when one lands on a node the walk
        plays on the way longer than the tabu window before it jumps; the others' steps
        ahead of ``v`` and targets."""
        g, end = self.g, self.run_end_list[v]
        lo, hi = g.indptr[v], g.indptr[end + 1]
        tr = np.nonzero(g.transition[lo:hi])[0] + lo
        s, w = self.src[tr], g.targets[tr]
        leaves = (w < v) | (w > end)
        s, w = s[leaves], w[leaves]
        on_run = (w >= v) & (w <= s)  # played on the way, at its predicted time
        always = bool(np.any(s[on_run] - w[on_run] > self.tabu))
        return always, (s - v)[~on_run], w[~on_run]

    def out_edges(self, cur: int, rem: int) -> tuple:
        """``(natural, transitions, their targets)``: the out-edges of ``cur`` (in the
        graph's order) that keep the planned ending reachable (all, without a plan)."""
        split = self._split.get(cur)
        if split is None:
            edges = np.arange(self.g.indptr[cur], self.g.indptr[cur + 1])
            natural, trans = edges[~self.is_tr[edges]], edges[self.is_tr[edges]]
            split = self._split[cur] = (natural, self.targets[natural], trans, self.targets[trans])
        natural, nat_tg, trans, tr_tg = split
        if self.plan is None:
            return natural, trans, tr_tg
        _, tail, back = self.plan
        if rem <= tail:
            return natural, trans[:0], tr_tg[:0]
        ok = back[rem - tail - 1]
        keep = ok[tr_tg]
        return natural[ok[nat_tg]], trans[keep], tr_tg[keep]

    def allowed(self, cur: int, rem: int) -> np.ndarray:
        """Out-edges of ``cur`` that keep the planned ending reachable (all, without a plan)."""
        edges = np.arange(self.g.indptr[cur], self.g.indptr[cur + 1])
        if self.plan is not None:
            _, tail, back = self.plan
            if rem <= tail:
                return edges[~self.is_tr[edges]]
            return edges[back[rem - tail - 1][self.targets[edges]]]
        return edges

    def choose(self, cur: int, t: int, rem: int, since_jump: int):
        """The next edge, or None when every way out is tabu."""
        targets, rng = self.targets, self.rng
        natural, trans, tr_tg = self.out_edges(cur, rem)
        nat_ok = len(natural) > 0 and self.escapes(int(targets[natural[0]]), t, rem - 1)
        if nat_ok and since_jump < self.min_run:
            return int(natural[0])       # within a run's least length: on, whatever is free
        free = self.free(trans, t, tr_tg) if len(trans) else trans
        if len(natural) and (not len(free) or (nat_ok and rng.random() >= self.p_jump)):
            return int(natural[0])
        if len(free) == 0:
            return None
        if len(free) > 1:
            # Weighted random order (Efraimidis-Spirakis keys), tried until one escapes.
            keys = rng.random(len(free)) ** (1.0 / self.weights[free])
            free = free[np.argsort(-keys, kind="stable")]
        if not nat_ok:
            # A skip ahead within a run that has no way out has none either.
            tg = targets[free]
            free = free[(tg < cur) | (tg > self.run_end_list[cur])]
        for e in free[:64]:
            if self.escapes(int(targets[e]), t, rem - 1):
                return int(e)
        if nat_ok:
            return int(natural[0])
        return int(free[0]) if len(free) else None

    def make_plan(self, cur: int, rem: int, t: int) -> _Plan:
        """Plan the last ``rem`` steps from node ``cur`` at output frame ``t``.

        The ends: nodes reachable in exactly ``rem`` steps, arrived at by the longest
        natural tail (up to ``end_run``) some of them allow, whose posture is within the
        current level of ``end_tolerance`` of the best of them: the freedom lets the walk
        keep its tabu and run lengths on the final approach.
        """
        reach = self._forward_reach(cur, rem)
        for tail in range(min(self.end_run, rem), -1, -1):
            pre = np.nonzero(reach[rem - tail] & (self.run_end - np.arange(self.N) >= tail))[0]
            if len(pre):
                break
        d_pre = self.end_dist[pre + tail]
        best = d_pre.min()
        level = END_LEVELS[self.level]
        slack = np.inf if np.isinf(level) else self.end_tolerance * level
        back = self._backward_reach(pre[d_pre <= best + slack], rem - tail)
        self.info["planned_steps"] = rem
        self.info["best_end_distance"] = float(best)
        self.info["end_tolerance"] = slack
        return _Plan(t, tail, back)

    def _forward_reach(self, cur: int, steps: int) -> list:
        """``reach[m]``: bool mask of the nodes reachable from ``cur`` in exactly ``m`` steps."""
        reach = [np.zeros(self.N, bool)]
        reach[0][cur] = True
        for _ in range(steps):
            if len(reach) > 1 and reach[-1] is reach[-2]:
                reach.append(reach[-1])     # a fixed point: every later step is the same set
                continue
            nxt = np.zeros(self.N, bool)
            nxt[self.targets[reach[-1][self.src]]] = True
            reach.append(reach[-1] if np.array_equal(nxt, reach[-1]) else nxt)
        return reach

    def _backward_reach(self, ends: np.ndarray, steps: int) -> np.ndarray:
        """``back[m]`` ``(steps + 1, N)``: the nodes from which one of ``ends`` is exactly ``m`` steps away."""
        back = np.zeros((steps + 1, self.N), bool)
        back[0, ends] = True
        for m in range(1, steps + 1):
            if m > 1 and np.array_equal(back[m - 1], back[m - 2]):
                back[m:] = back[m - 1]      # a fixed point: the rest are the same set
                break
            back[m, self.src[back[m - 1][self.targets]]] = True
        return back
