"""Covers of ``[0, n]`` by closed integer intervals (steps of a path grid), for the reconfiguration plan.

A cover is a chain of intervals ``(a_1, b_1), ..., (a_m, b_m)`` with ``a_1 = 0``, ``b_m = n`` and each
overlapping the next in at least one point (``a_{j+1} <= b_j``), where the arm switches from one to the
next. :func:`greedy_cover` gives the fewest intervals (greedy interval cover is optimal); :func:`best_cover`
picks, among the chains with that count, the one of lowest cost, then of shortest switches.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

Span = tuple[int, int]
#: ``switch(i, j)``: the grid index where interval ``i`` hands over to ``j`` (in both, -1 if none) and the
#: length of that switch (e.g. the joint-space distance between the two postures).
Switch = Callable[[int, int], tuple[int, float]]
#: ``segment_cost(i, k0, k1)``: cost of tracking interval ``i`` from grid index ``k0`` to ``k1``.
SegmentCost = Callable[[int, int, int], float]
#: Costs closer than this (absolute) count as equal, so the switch lengths decide.
COST_TIE = 1e-9


def greedy_cover(spans: Sequence[Span], n: int) -> tuple[list[int], int]:
    """The fewest intervals whose chain covers ``[0, n]``, and how far the chain reaches.

    From the point reached, take the interval that contains it and reaches furthest. Optimal: any chain
    with ``j`` intervals reaches no further than the greedy one with ``j`` (by induction on ``j``).

    Returns:
        Indices into ``spans`` in path order, and the grid index reached (``n`` when covered).
    """
    chain, p = [], 0
    while p < n:
        options = [i for i, (a, b) in enumerate(spans) if a <= p < b]
        if not options:
            break
        chain.append(max(options, key=lambda i: spans[i][1]))
        p = spans[chain[-1]][1]
    return chain, p


def best_cover(spans: Sequence[Span], n: int, switch: Switch,
               segment_cost: SegmentCost) -> tuple[list[int], list[int], float]:
    """Among the chains covering ``[0, n]`` with the fewest intervals, the one of lowest total segment
    cost, then of smallest total switch length: a dynamic programme over consecutive pairs.

    The state is the pair ``(i, j)`` with its switch point fixed by ``switch``; a segment's cost is known
    once both its switches are. Pairs are processed in the order of ``b_i``, so every pair ``(h, i)`` is
    final before ``(i, j)`` extends it. A pair is kept only if ``a_i < a_j <= b_i < b_j`` (otherwise one
    of the two is redundant) and switches must advance along the path.

    Returns:
        The chain (indices into ``spans``), its switch indices (one fewer) and its total cost;
        ``([], [], inf)`` if no chain covers ``[0, n]``.
    """
    order = sorted(range(len(spans)), key=lambda i: spans[i][1])
    edges: dict[tuple[int | None, int], tuple[int, float]] = {(None, j): (0, 0.0) for j in order
                                                             if spans[j][0] == 0}
    for i in order:
        for j in order:
            if spans[i][0] < spans[j][0] <= spans[i][1] < spans[j][1]:
                s, d = switch(i, j)
                if s >= 0:
                    edges[(i, j)] = (s, d)
    into: dict[int, list] = {}
    for i, j in edges:
        into.setdefault(j, []).append(i)
    best: dict = {}
    for i, j in sorted(edges, key=lambda e: -1 if e[0] is None else spans[e[0]][1]):
        s, d = edges[(i, j)]
        if i is None:
            best[(i, j)] = ((1, 0.0, 0.0), None)
            continue
        options = [((v[0] + 1, v[1] + segment_cost(i, edges[(h, i)][0], s), v[2] + d), (h, i))
                   for h in into.get(i, []) if (h, i) in best and s > edges[(h, i)][0]
                   for v in [best[(h, i)][0]]]
        if options:
            best[(i, j)] = min(options, key=_rank)
    finals = [((v[0], v[1] + segment_cost(j, edges[(i, j)][0], n), v[2]), (i, j))
              for (i, j), (v, _) in best.items() if spans[j][1] == n]
    if not finals:
        return [], [], float("inf")
    value, edge = min(finals, key=_rank)
    chain, switches = [], []
    while edge is not None:
        chain.append(edge[1])
        switches.append(edges[edge][0])
        edge = best[edge][1]
    return chain[::-1], switches[::-1][1:], value[1]


def _rank(option: tuple) -> tuple:
    (count, cost, length), _ = option
    return count, round(cost / COST_TIE), length
