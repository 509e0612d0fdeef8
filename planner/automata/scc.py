"""Graph algorithms on automata: strongly connected components and reachability.

Graphs are adjacency lists: ``succ[v]`` lists the successors of node ``v``
(nodes ``0 .. n-1``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def strongly_connected_components(n: int, succ: Sequence[Sequence[int]]) -> list[int]:
    """Tarjan's algorithm, iterative.

    Args:
        n: number of nodes ``0 .. n-1``.
        succ: ``succ[v]`` lists the successors of ``v``.

    Returns:
        ``comp[v]``, the index of the component of ``v``; components are
        numbered in reverse topological order (a component's successors have
        smaller indices).
    """
    index = [-1] * n
    low = [0] * n
    comp = [-1] * n
    on_stack = [False] * n
    stack: list[int] = []
    counter = n_comp = 0
    for root in range(n):
        if index[root] >= 0:
            continue
        work = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        while work:
            v, i = work[-1]
            if i < len(succ[v]):
                work[-1] = (v, i + 1)
                w = succ[v][i]
                if index[w] < 0:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, 0))
                elif on_stack[w]:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                u = work[-1][0]
                low[u] = min(low[u], low[v])
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    comp[w] = n_comp
                    if w == v:
                        break
                n_comp += 1
    return comp


def reachable(succ: Sequence[Sequence[int]], sources: Iterable[int]) -> list[int]:
    """Nodes reachable from ``sources`` (themselves included), in breadth-first order."""
    order = list(dict.fromkeys(sources))
    seen = set(order)
    for v in order:
        for w in succ[v]:
            if w not in seen:
                seen.add(w)
                order.append(w)
    return order


def predecessors(succ: Sequence[Sequence[int]]) -> list[list[int]]:
    """The reversed graph: ``pred[w]`` lists the nodes ``v`` with ``w`` in ``succ[v]``."""
    pred: list[list[int]] = [[] for _ in succ]
    for v, ws in enumerate(succ):
        for w in ws:
            pred[w].append(v)
    return pred
