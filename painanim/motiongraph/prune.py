"""Pruning a motion graph (paper §8.2) to the part a walk can never dead-end in.

The graph keeps its largest strongly connected component (iterative Tarjan); a walk
that starts at a frame outside it enters it along the shortest path of the unpruned
graph, its lead-in.  Edges are given as parallel arrays ``src[e] -> dst[e]`` over nodes
``0 .. num_nodes-1``.
"""

from __future__ import annotations

import numpy as np

# -- strongly connected components ----------------------------------------------------------

def strongly_connected_components(num_nodes: int, src, dst) -> np.ndarray:
    """Component label per node of the directed graph ``src[e] -> dst[e]`` (Tarjan).

    Iterative (no recursion limit), O(nodes + edges).  Labels are 0.. in the order
    Tarjan completes the components.  Does not mutate its inputs.
    """
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    order = np.argsort(src, kind="stable")
    targets = dst[order].tolist()
    indptr = np.searchsorted(src[order], np.arange(num_nodes + 1)).tolist()
    index = [-1] * num_nodes
    low = [0] * num_nodes
    on_stack = [False] * num_nodes
    label = [-1] * num_nodes
    stack = []
    counter = 0
    ncomp = 0
    for root in range(num_nodes):
        if index[root] >= 0:
            continue
        work = [(root, indptr[root])]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        while work:
            v, e = work[-1]
            end = indptr[v + 1]
            descended = False
            while e < end:
                w = targets[e]
                e += 1
                if index[w] < 0:
                    work[-1] = (v, e)
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, indptr[w]))
                    descended = True
                    break
                if on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
            if descended:
                continue
            work.pop()
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    label[w] = ncomp
                    if w == v:
                        break
                ncomp += 1
    return np.asarray(label, dtype=np.int64)


def csr(num_nodes: int, src, dst, *edge_data) -> tuple:
    """Edges sorted by ``(src, dst)`` as CSR: ``(indptr, dst, *edge_data)``, each sorted alike.

    Node ``v``'s out-edges are ``indptr[v] .. indptr[v+1]-1``.  Does not mutate its inputs.
    """
    order = np.lexsort((dst, src))
    indptr = np.searchsorted(src[order], np.arange(num_nodes + 1)).astype(np.int64)
    return (indptr, dst[order]) + tuple(x[order] for x in edge_data)


def largest_component(num_nodes: int, src, dst) -> np.ndarray:
    """Bool mask ``(num_nodes,)`` of the largest strongly connected component.

    A tie goes to the component holding the lowest node.  Does not mutate its inputs.
    """
    labels = strongly_connected_components(num_nodes, src, dst)
    sizes = np.bincount(labels)
    big = int(labels[np.nonzero(sizes[labels] == sizes.max())[0][0]])
    return labels == big


def _breadth_first_into(indptr, targets, start: int, inside) -> tuple:
    """Breadth-first search from ``start`` that stops at the first node ``inside``.

    Returns ``(parent, entry)``: each reached node's parent (``start`` is its own, -1
    for nodes not reached) and the node inside that was reached, or None.
    """
    parent = np.full(len(inside), -1)
    parent[start] = start
    queue = [start]
    while queue:
        later = []
        for v in queue:
            for w in targets[indptr[v]:indptr[v + 1]].tolist():
                if parent[w] < 0:
                    parent[w] = v
                    if inside[w]:
                        return parent, w
                    later.append(w)
        queue = later
    return parent, None


def lead_in(num_nodes: int, src, dst, start: int, inside) -> tuple:
    """The shortest path from node ``start`` into the nodes ``inside`` (a bool mask).

    Returns ``(path, entry)``: the nodes from ``start`` up to the entry (excluded), as an
    int64 array (empty when ``start`` is inside), and the entry node, or None when no
    path leads in.  Does not mutate its inputs.
    """
    if inside[start]:
        return np.zeros(0, np.int64), start
    indptr, targets = csr(num_nodes, src, dst)
    parent, entry = _breadth_first_into(indptr, targets, start, inside)
    if entry is None:
        return np.zeros(0, np.int64), None
    path = []
    v = parent[entry]
    while True:
        path.append(int(v))
        if v == start:
            break
        v = parent[v]
    return np.asarray(path[::-1], dtype=np.int64), entry
