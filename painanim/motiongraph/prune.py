"""Pruning a motion graph (paper §8.2): strongly connected components (iterative Tarjan)."""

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
