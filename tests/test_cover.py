"""Interval covers: greedy count and the programme's tie-break against exhaustive enumeration."""

import itertools

from hypothesis import given, settings
from hypothesis import strategies as st

from kinsmooth.cover import best_cover, greedy_cover

N = 30
spans_strategy = st.lists(st.tuples(st.integers(0, N), st.integers(0, N)).map(sorted).map(tuple)
                          .filter(lambda s: s[1] > s[0]), min_size=1, max_size=9)


def _chains(spans, size):
    """Every chain of ``size`` intervals covering [0, N], each overlapping the next (exhaustive)."""
    for subset in itertools.combinations(range(len(spans)), size):
        chain = sorted(subset, key=lambda i: spans[i])
        if spans[chain[0]][0] != 0 or max(spans[i][1] for i in chain) != N:
            continue
        if all(spans[j][0] <= spans[i][1] and spans[j][1] > spans[i][1]
               for i, j in zip(chain[:-1], chain[1:], strict=True)):
            yield chain


def _minimum(spans):
    return next((k for k in range(1, len(spans) + 1) if any(True for _ in _chains(spans, k))), None)


@settings(max_examples=200, deadline=None)
@given(spans_strategy)
def test_greedy_gives_the_exhaustive_minimum(spans):
    chain, reach = greedy_cover(spans, N)
    fewest = _minimum(spans)
    assert (len(chain) if reach == N else None) == fewest


@settings(max_examples=150, deadline=None)
@given(spans_strategy, st.lists(st.integers(0, 3), min_size=9, max_size=9),
       st.lists(st.integers(0, 5), min_size=81, max_size=81))
def test_programme_picks_the_cheapest_then_shortest_of_the_fewest(spans, weights, lengths):
    def switch(i, j):
        return (spans[j][0] + spans[i][1]) // 2, float(lengths[9 * i + j])

    def segment_cost(i, k0, k1):
        return weights[i] * (k1 - k0) / N

    chain, switches, cost = best_cover(spans, N, switch, segment_cost)
    fewest = _minimum(spans)
    if fewest is None:
        assert chain == [] and switches == []
        return
    scores = []
    for c in _chains(spans, fewest):
        s = [0] + [switch(i, j)[0] for i, j in zip(c[:-1], c[1:], strict=True)] + [N]
        total = sum(segment_cost(i, a, b) for i, a, b in zip(c, s[:-1], s[1:], strict=True))
        length = sum(switch(i, j)[1] for i, j in zip(c[:-1], c[1:], strict=True))
        scores.append((round(total, 9), length))
    assert len(chain) == fewest and len(switches) == fewest - 1
    length = sum(switch(i, j)[1] for i, j in zip(chain[:-1], chain[1:], strict=True))
    assert (round(cost, 9), length) == min(scores)
