"""The stationary hurt loop (paper §8, docs/design.md §5) on real mocap.

Clips: the boxer's seated stretch after the hit (assimp Boxing_Toes, cm, 100 fps), the
standing end of CMU 131_01 (CMU units, 120 fps) and the Bandai right-hand wave (cm,
30 fps, a still joint_Root above the moving Hips).  Every figure is recomputed here
from the output Motion, not read from the report.
"""

import tracemalloc

import numpy as np
import pytest
from clips import MOCAP
from clips import read_clip as _read

from painanim import motiongraph as mg
from painanim import quat, resample, space

BOXING = MOCAP / "assimp" / "boxing_hit_stagger_fall_getup.bvh"
CMU = MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh"
WAVE = MOCAP / "bandai" / "bandai_d2_wave_right_hand.bvh"

# (clip, search window in seconds for the loop range)
CLIPS = {"boxing": (BOXING, (20.0, None)), "cmu_end": (CMU, (6.0, None)), "wave": (WAVE, None)}
LOOP_TIMES = 5  # loops are this many times longer than their source stretch


@pytest.fixture(scope="module")
def motions():
    return {name: _read(path) for name, (path, _) in CLIPS.items()}


@pytest.fixture(scope="module")
def loops(motions):
    """name -> (motion, stretch, output Motion, report) for a loop 5x the stretch."""
    out = {}
    for name, (_, search) in CLIPS.items():
        m = motions[name]
        first, last = mg.longest_stationary_stretch(m, search_seconds=search)
        n = LOOP_TIMES * (last - first + 1)
        loop, report = mg.synthesize_loop(m, n, first, last, seed=7)
        out[name] = (m, (first, last), loop, report)
    return out


def _max_jump(positions):
    """Largest frame-to-frame displacement of any joint, ``positions (F, J, 3)``."""
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).max())


def _snapshot(m):
    return (m.translations.copy(), m.rotations.copy(), m.skeleton.offsets.copy(),
            m.skeleton.parents.copy(), m.fps, m.up, m.unit)


def _same(m, snap):
    t, r, o, p, fps, up, unit = snap
    return (np.array_equal(m.translations, t) and np.array_equal(m.rotations, r)
            and np.array_equal(m.skeleton.offsets, o) and np.array_equal(m.skeleton.parents, p)
            and (m.fps, m.up, m.unit) == (fps, up, unit))


# -- stationary frames and the loop range -------------------------------------------------------

def test_speed_threshold_is_in_the_motions_units(motions):
    box = motions["boxing"]
    blender = space.to_blender(box)  # metres, Z up
    assert mg.default_speed_threshold(box) == pytest.approx(0.15 * box.figure_height())
    assert mg.default_speed_threshold(blender) == pytest.approx(0.01 * mg.default_speed_threshold(box))
    np.testing.assert_array_equal(mg.stationary_frames(box), mg.stationary_frames(blender))
    # A walk is not stationary: the CMU clip walks from ~2.5 s to ~6 s.
    cmu = motions["cmu_end"]
    mask = mg.stationary_frames(cmu)
    walking = slice(int(3.6 * cmu.fps), int(5.8 * cmu.fps))
    assert not mask[walking].any()
    assert mask[int(7.0 * cmu.fps):].all()


def test_boxing_seated_stretch_found_after_the_hit(motions):
    box = motions["boxing"]
    first, last = mg.longest_stationary_stretch(box, search_seconds=(20.0, None))
    assert 24.3 <= first / box.fps <= 24.8
    assert 27.5 <= last / box.fps <= 28.1
    assert (first, last) == mg.longest_stationary_stretch(box, search=(int(20 * box.fps), None))
    # Seated on the floor, not standing: the hips stay low the whole stretch.
    hips_height = box.root_positions()[first:last + 1, box.up_index]
    assert hips_height.max() < 0.15 * box.figure_height()
    # The window is respected: before the fall there is no stretch of 1 s.
    with pytest.raises(ValueError, match="no stationary stretch"):
        mg.longest_stationary_stretch(box, search_seconds=(20.0, 23.0))
    f2, l2 = mg.longest_stationary_stretch(box, min_seconds=0.2, search_seconds=(20.0, 23.0))
    assert 20.0 * box.fps <= f2 <= l2 < 23.0 * box.fps


def test_standing_stretches(motions):
    cmu = motions["cmu_end"]
    first, last = mg.longest_stationary_stretch(cmu, search_seconds=(6.0, None))
    assert 6.5 <= first / cmu.fps <= 7.0 and last == cmu.num_frames - 1
    # The whole clip's longest stretch is the same standing end...
    assert mg.longest_stationary_stretch(cmu) == (first, last)
    # ...and the standing start is found too, shorter (a weight shift at ~0.9 s).
    f0, l0 = mg.longest_stationary_stretch(cmu, min_seconds=0.5, search_seconds=(0.0, 2.0))
    assert f0 / cmu.fps < 0.4 and l0 / cmu.fps < 1.0 and (l0 - f0) / cmu.fps >= 0.5
    wave = motions["wave"]
    assert mg.longest_stationary_stretch(wave) == (0, wave.num_frames - 1)


# -- posture distance ------------------------------------------------------------------------

def test_posture_distance_is_the_papers(motions):
    box = motions["boxing"]
    pos = box.world_positions()
    rel = mg.root_relative_positions(box)
    i, j = 2500, 2700
    expected = sum(np.linalg.norm((pos[i, k] - pos[i, 0]) - (pos[j, k] - pos[j, 0])) for k in range(pos.shape[1]))
    assert mg.posture_distance(rel[i], rel[j]) == pytest.approx(expected, rel=1e-12)
    # Root-relative: moving the whole figure changes nothing.
    moved = box.translations.copy()
    moved[:, 0] += np.array([30.0, 5.0, -40.0])
    shifted = box.replace(translations=moved)
    np.testing.assert_allclose(mg.root_relative_positions(shifted), rel, atol=1e-9)
    # Bandai: the still joint_Root above the Hips is not part of the posture.
    wave = motions["wave"]
    assert wave.hips_index() == 1 and mg.body_joints(wave) == list(range(1, len(wave.skeleton)))


def test_heading_removal_is_optional(motions):
    wave = motions["wave"]
    turned = space.transform(wave, quat.to_matrix(quat.from_axis_angle(wave.up_vector, np.radians(50.0))))
    a = mg.root_relative_positions(wave)
    b = mg.root_relative_positions(turned)
    # The paper's distance sees the turn...
    assert mg.posture_distance(a, b).min() > 0.1 * wave.figure_height()
    # ...the heading-free one does not.
    a_h = mg.root_relative_positions(wave, remove_heading=True)
    b_h = mg.root_relative_positions(turned, remove_heading=True)
    assert mg.posture_distance(a_h, b_h).max() < 1e-6 * wave.figure_height()


# -- distances in blocks -----------------------------------------------------------------------

def test_blockwise_candidates_equal_brute_force(motions):
    box = motions["boxing"]
    P = mg.root_relative_positions(box)[2400:2700]
    D = np.linalg.norm(P[:, None] - P[None], axis=-1).sum(-1)
    thr = np.percentile(D[np.triu_indices(len(P), 1)], 10.0)
    want = np.nonzero(np.triu(D < thr, 1))
    for block in (mg.BLOCK_BYTES, 3000):  # 3000 bytes: one row per block
        a, b, d = mg.transition_candidates(P, thr, block_bytes=block)
        np.testing.assert_array_equal(a, want[0])
        np.testing.assert_array_equal(b, want[1])
        np.testing.assert_allclose(d, D[want], rtol=1e-9, atol=1e-7 * box.figure_height())


def test_5000_frames_graph_without_n_n_j(motions):
    """The 5,000-frame build: connected, and far below n x n memory (its time: make bench)."""
    box = motions["boxing"]
    n = 5000
    big = resample.sample(box, np.linspace(0.0, box.num_frames - 1, n))  # real motion, no duplicates
    J = len(mg.body_joints(big))
    # By design: one block holds rows x n floats within BLOCK_BYTES.
    assert mg.distance._block_rows(n, mg.BLOCK_BYTES) * n * 8 <= mg.BLOCK_BYTES
    world = big.forward_kinematics()
    tracemalloc.start()
    try:
        graph = mg.build_graph(big, np.arange(n), world=world)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert graph.num_nodes > n // 2 and graph.is_strongly_connected()
    assert peak < n * n * J * 8 / 40   # n x n x J floats would be 4 GB
    assert peak < n * n * 8 / 2        # not even an n x n matrix of floats


# -- strongly connected components -------------------------------------------------------------

def _scc_reference(num, src, dst):
    reach = np.eye(num, dtype=bool)
    reach[src, dst] = True
    for k in range(num):  # Warshall
        reach |= reach[:, k:k + 1] & reach[k:k + 1, :]
    return reach & reach.T  # same component


def test_tarjan_matches_reachability():
    rng = np.random.default_rng(3)
    for _ in range(20):
        num = int(rng.integers(1, 40))
        e = int(rng.integers(0, 3 * num))
        src, dst = rng.integers(0, num, e), rng.integers(0, num, e)
        labels = mg.strongly_connected_components(num, src, dst)
        np.testing.assert_array_equal(labels[:, None] == labels[None, :], _scc_reference(num, src, dst))
    # Iterative: a 50,000-node cycle is one component, no recursion limit.
    num = 50_000
    labels = mg.strongly_connected_components(num, np.arange(num), (np.arange(num) + 1) % num)
    assert np.all(labels == labels[0])


def test_lead_in_is_a_shortest_path_into_the_component():
    rng = np.random.default_rng(5)
    seen = {"inside": 0, "path": 0, "none": 0}
    for _ in range(60):
        num = int(rng.integers(2, 30))
        e = int(rng.integers(0, 2 * num))
        src, dst = rng.integers(0, num, e), rng.integers(0, num, e)
        inside = mg.prune.largest_component(num, src, dst)
        labels = mg.strongly_connected_components(num, src, dst)
        assert inside.sum() == np.bincount(labels).max()
        start = int(rng.integers(0, num))
        path, entry = mg.prune.lead_in(num, src, dst, start, inside)
        adj = np.zeros((num, num), bool)
        adj[src, dst] = True
        # Breadth-first distances from start, by boolean matrix steps.
        dist = np.full(num, -1)
        front = np.zeros(num, bool)
        front[start] = True
        for k in range(num):
            dist[front & (dist < 0)] = k
            front = adj[front].any(axis=0) & (dist < 0)
        if inside[start]:
            assert len(path) == 0 and entry == start
            seen["inside"] += 1
        elif not np.any(inside & (dist >= 0)):
            assert len(path) == 0 and entry is None
            seen["none"] += 1
        else:
            assert inside[entry] and not inside[path].any()
            assert len(path) == dist[inside & (dist >= 0)].min() and path[0] == start
            hops = np.append(path, entry)
            assert adj[hops[:-1], hops[1:]].all()
            seen["path"] += 1
    assert min(seen.values()) > 0, seen


# -- selective looping and the graph -------------------------------------------------------------

def test_selective_loop_trims_and_cuts_at_delta(motions):
    box = motions["boxing"]
    first, last = mg.longest_stationary_stretch(box, search_seconds=(20.0, None))
    sel = mg.selective_loop(box, first - 200, last)  # a range that starts while falling
    moving = ~mg.stationary_frames(box)
    assert not moving[sel.frames].any()
    assert sel.reference == first - 200 + np.nonzero(~moving[first - 200:last + 1])[0][0]
    rel = mg.root_relative_positions(box)
    np.testing.assert_allclose(sel.distances, mg.posture_distance(rel[sel.frames], rel[sel.reference]))
    assert sel.distances.max() <= sel.delta
    assert sel.delta == pytest.approx(0.10 * box.figure_height() * len(mg.body_joints(box)))
    # On the seated stretch the default delta drops the end, where he gathers himself to get up.
    seated = mg.selective_loop(box, first, last)
    assert seated.reference == first and seated.frames[-1] < last - 0.3 * box.fps
    assert len(mg.selective_loop(box, first, last, delta=np.inf).frames) == last - first + 1


@pytest.mark.parametrize("name", list(CLIPS))
def test_graph_rules(motions, name):
    m = motions[name]
    first, last = mg.longest_stationary_stretch(m, search_seconds=CLIPS[name][1])
    sel = mg.selective_loop(m, first, last)
    g = mg.build_graph(m, sel.frames, reference=sel.reference)
    assert g.is_strongly_connected()
    assert g.num_nodes >= 0.6 * len(sel.frames)  # the default threshold's coverage
    assert set(g.frames.tolist()) <= set(sel.frames.tolist())
    src = g.frames[g.sources]
    dst = g.frames[g.targets]
    nat = ~g.transition
    np.testing.assert_array_equal(dst[nat], src[nat] + 1)
    assert np.all(g.costs[g.transition] < g.d_threshold)
    assert g.d_threshold <= mg.threshold_cap(m)
    step = dst[g.transition] - src[g.transition]
    assert np.all((step - 1 >= g.min_gap) | (-step >= g.min_back))
    # Each transition i -> j+1 costs distance(i, j), recomputed here.
    rel = mg.root_relative_positions(m)
    tr = np.nonzero(g.transition)[0][:200]
    np.testing.assert_allclose(g.costs[tr], mg.posture_distance(rel[src[tr]], rel[dst[tr] - 1]),
                               rtol=1e-9, atol=1e-7 * m.figure_height())
    # Every node has a way on, so a walk never dead-ends.
    assert np.all(np.diff(g.indptr) > 0)


def test_local_minima_options_thin_the_transitions(motions):
    wave = motions["wave"]
    sel = mg.selective_loop(wave, 0, wave.num_frames - 1)
    thr = 0.01 * wave.figure_height() * len(mg.body_joints(wave))
    counts = {}
    for minima in (None, "row", "matrix"):
        counts[minima] = mg.build_graph(wave, sel.frames, thr, minima=minima).candidates
    assert counts["matrix"] <= counts["row"] < counts[None]
    with pytest.raises(ValueError, match="minima"):
        mg.build_graph(wave, sel.frames, thr, minima="best")


# -- the loop ----------------------------------------------------------------------------------

def test_same_seed_same_frames_other_seed_other_frames(motions, loops):
    m, (first, last), loop, report = loops["boxing"]
    n = len(report.frames)
    again, rep2 = mg.synthesize_loop(m, n, first, last, seed=7)
    np.testing.assert_array_equal(report.frames, rep2.frames)
    np.testing.assert_array_equal(loop.rotations, again.rotations)
    np.testing.assert_array_equal(loop.translations, again.translations)
    other = mg.synthesize_loop(m, n, first, last, seed=8)[1]
    assert not np.array_equal(report.frames, other.frames)
    # The walk alone is reproducible too.
    sel = mg.selective_loop(m, first, last)
    g = mg.build_graph(m, sel.frames, reference=sel.reference)
    np.testing.assert_array_equal(mg.random_walk(g, 500, seed=np.int64(3)), mg.random_walk(g, 500, seed=3))


@pytest.mark.parametrize("name", list(CLIPS))
def test_loop_length_order_and_no_back_to_back_repeat(loops, name):
    m, (first, last), loop, report = loops[name]
    frames = report.frames
    n = LOOP_TIMES * (last - first + 1)
    assert loop.num_frames == n == len(frames)
    assert frames.min() >= first and frames.max() <= last
    # Inside natural runs the source order is kept; every jump is a graph transition.
    jumps = np.nonzero(np.diff(frames) != 1)[0] + 1
    assert report.transitions_used == len(jumps) > 0
    assert [k for k, *_ in report.transitions] == jumps.tolist()
    # No 1-second window repeats back to back: for every t, the source frames played
    # over [t, t+W) differ from those over [t+W, t+2W), W = one second of frames.
    W = int(round(m.fps))
    win = np.lib.stride_tricks.sliding_window_view(frames, W)
    repeats = np.nonzero(np.all(win[:-W] == win[W:], axis=1))[0]
    assert len(repeats) == 0, f"window at output frames {repeats[:5]} repeats"
    assert report.tabu_violations == 0


@pytest.mark.parametrize("name", list(CLIPS))
def test_transitions_do_not_pop(loops, name):
    m, (first, last), loop, report = loops[name]
    source = _max_jump(m.world_positions()[first:last + 1])
    output = _max_jump(loop.world_positions())
    assert output <= 1.5 * source, f"{name}: jump {output:.3f} vs source {source:.3f}"


@pytest.mark.parametrize("name", list(CLIPS))
def test_root_stays_put_and_height_follows_the_clip(loops, name):
    m, (first, last), loop, report = loops[name]
    h = m.figure_height()
    assert mg.stationary_frames(loop).all()
    g_axes = list(m.ground_axes)
    src_root = m.root_positions()[first:last + 1]
    out_root = loop.root_positions()
    lo, hi = src_root[:, g_axes].min(0), src_root[:, g_axes].max(0)
    assert np.all(out_root[:, g_axes] >= lo - 0.02 * h) and np.all(out_root[:, g_axes] <= hi + 0.02 * h)
    # No sliding: the root's ground step per frame stays within the source's.
    src_step = np.linalg.norm(np.diff(src_root[:, g_axes], axis=0), axis=-1).max()
    out_step = np.linalg.norm(np.diff(out_root[:, g_axes], axis=0), axis=-1).max()
    assert out_step <= 1.5 * src_step
    # Height: exactly the played source frame's, wherever no transition blend is running.
    frames = report.frames
    jumps = np.nonzero(np.diff(frames) != 1)[0] + 1
    since = np.arange(len(frames)) - jumps[np.maximum(np.searchsorted(jumps, np.arange(len(frames)), "right") - 1, 0)]
    settled = (np.arange(len(frames)) < jumps[0]) | (since >= report.blend_frames)
    assert settled.mean() > 0.5
    src_h = m.root_positions()[frames, m.up_index]
    np.testing.assert_allclose(out_root[settled, m.up_index], src_h[settled], atol=1e-9 * h)


@pytest.mark.parametrize("name", list(CLIPS))
def test_loop_starts_at_reference_and_ends_near_it(loops, name):
    m, (first, last), loop, report = loops[name]
    # The first frame is the reference posture itself, where it is in the source.
    assert report.frames[0] == report.reference_frame == first
    np.testing.assert_allclose(loop.world_positions()[0], m.world_positions()[first], atol=1e-9 * m.figure_height())
    # The last frames are a natural run, so the last posture is a source posture, unblended.
    tail = report.frames[-report.blend_frames:]
    np.testing.assert_array_equal(np.diff(tail), 1)
    rel_src = mg.root_relative_positions(m)
    out_pos = loop.world_positions()
    hip = m.hips_index()
    last_rel = (out_pos[-1] - out_pos[-1, hip])[mg.body_joints(m)]
    np.testing.assert_allclose(last_rel, rel_src[report.frames[-1]], atol=1e-9 * m.figure_height())
    end = mg.posture_distance(last_rel, rel_src[first])
    assert end == pytest.approx(report.end_distance)
    # As near as the graph allows, within the walk's tolerance, and well inside delta.
    assert end <= report.best_end_distance + 0.5 * report.d_threshold + 1e-9
    assert end < 0.6 * report.delta


def test_end_frame_hands_over_to_the_next_stage(loops):
    m, (first, last), _, report = loops["boxing"]
    n = len(report.frames)
    loop, rep = mg.synthesize_loop(m, n, first, last, seed=7, end_frame=last)
    rel = mg.root_relative_positions(m)
    to_last = mg.posture_distance(rel[rep.frames[-1]], rel[last])
    assert to_last == pytest.approx(rep.end_distance)
    # Ending near the stretch's last posture (where getting up begins) beats the
    # default ending, which aims at the reference.
    assert to_last < mg.posture_distance(rel[report.frames[-1]], rel[last])


def test_report_figures(loops):
    m, (first, last), loop, report = loops["boxing"]
    assert (report.first, report.last) == (first, last)
    assert report.nodes >= 0.6 * report.kept_frames and report.edges > report.nodes
    assert report.worst_transition_cost == max(c for *_, c in report.transitions)
    assert report.worst_transition_cost < report.d_threshold
    rel = mg.root_relative_positions(m)
    for _, i, j, cost in report.transitions:
        assert cost == pytest.approx(mg.posture_distance(rel[i], rel[j - 1]))
    for key in ("stretch", "select", "graph_distances", "graph_graph", "walk", "blend", "total"):
        assert report.seconds[key] >= 0.0
    # The steps are timed one after the other inside the total (how long they take: make bench).
    assert sum(v for k, v in report.seconds.items() if k != "total") <= report.seconds["total"] + 1e-9


def test_inputs_not_mutated(motions):
    m = motions["boxing"]
    snap = _snapshot(m)
    first, last = mg.longest_stationary_stretch(m, search_seconds=(20.0, None))
    mg.stationary_frames(m)
    sel = mg.selective_loop(m, first, last)
    frames_before = sel.frames.copy()
    g = mg.build_graph(m, sel.frames, reference=sel.reference)
    graph_before = (g.indptr.copy(), g.targets.copy(), g.costs.copy(), g.frames.copy())
    mg.random_walk(g, 300, seed=1)
    loop, _ = mg.synthesize_loop(m, 300, first, last)
    assert _same(m, snap)
    np.testing.assert_array_equal(sel.frames, frames_before)
    for a, b in zip(graph_before, (g.indptr, g.targets, g.costs, g.frames)):
        np.testing.assert_array_equal(a, b)
    # The result owns its arrays and skeleton.
    loop.translations[:] = 0.0
    loop.skeleton.offsets[:] = 0.0
    assert _same(m, snap)


def test_blender_space_gives_the_same_loop(loops):
    m, (first, last), loop, report = loops["boxing"]
    blender = space.to_blender(m)
    assert mg.longest_stationary_stretch(blender, search_seconds=(20.0, None)) == (first, last)
    loop_b, rep_b = mg.synthesize_loop(blender, len(report.frames), seed=7, search_seconds=(20.0, None))
    np.testing.assert_array_equal(rep_b.frames, report.frames)
    assert rep_b.d_threshold == pytest.approx(0.01 * report.d_threshold)
    R = space.axis_conversion("-Z", "Y", "Y", "Z")
    np.testing.assert_allclose(loop_b.world_positions(), 0.01 * loop.world_positions() @ R.T, atol=1e-9)
    assert (loop_b.up, loop_b.unit) == ("Z", "m")


def test_short_and_invalid_requests(loops):
    m, (first, last), _, _ = loops["wave"]
    one, rep = mg.synthesize_loop(m, 1, first, last)
    assert one.num_frames == 1 and rep.frames.tolist() == [first]
    with pytest.raises(ValueError):
        mg.synthesize_loop(m, 0, first, last)
    with pytest.raises(ValueError, match="outside"):
        mg.selective_loop(m, 10, m.num_frames)
