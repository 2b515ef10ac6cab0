"""Swarm cohesion measures: clusters, nearest-neighbour distance, spread (compiled, and
equal to the networkx / scipy definitions)."""

import math

import numpy as np
import pytest

from abm.swarm import (
    clusters,
    cohesion,
    largest_cluster_fraction,
    mean_nearest_neighbour_distance,
    proximity_graph,
    spread,
)


def test_two_groups_make_two_clusters():
    pos = np.array([[0, 0], [1, 0], [2, 0], [50, 50], [51, 50]], float)
    assert clusters(pos, 8.0) == [{0, 1, 2}, {3, 4}]
    assert largest_cluster_fraction(pos, 8.0) == 3 / 5
    assert proximity_graph(pos, 8.0).number_of_edges() == 4


def test_radius_is_strict():
    pos = np.array([[0, 0], [8, 0]], float)
    assert len(clusters(pos, 8.0)) == 2
    assert len(clusters(pos, 8.0001)) == 1


def test_nearest_neighbour_and_spread():
    pos = np.array([[0, 0], [0.5, 0], [10, 0]], float)
    assert math.isclose(mean_nearest_neighbour_distance(pos), (0.5 + 0.5 + 9.5) / 3)
    sq = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    assert math.isclose(spread(sq), math.sqrt(2))


def test_degenerate_sets_give_nan_not_errors():
    assert math.isnan(mean_nearest_neighbour_distance(np.zeros((1, 2))))
    c = cohesion(np.zeros((0, 2)), 8.0)
    assert c["n_clusters"] == 0 and math.isnan(c["spread"])
    c1 = cohesion(np.zeros((3, 2)), 8.0)
    assert c1 == {
        "n_clusters": 1.0,
        "largest_cluster_fraction": 1.0,
        "nn_distance": 0.0,
        "spread": 0.0,
    }


# ---- the compiled measures are the networkx / scipy definitions --------------------------
def _reference_cohesion(pos, radius):
    """Round 1's implementation: networkx components of a pdist graph, pdist minima."""
    import networkx as nx
    from scipy.spatial.distance import pdist, squareform

    n = len(pos)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    if n > 1:
        i, j = np.nonzero(np.triu(squareform(pdist(pos)) < radius, k=1))
        g.add_edges_from(zip(i.tolist(), j.tolist(), strict=True))
    comps = sorted(nx.connected_components(g), key=lambda c: (-len(c), min(c)))
    if n >= 2:
        d = squareform(pdist(pos))
        np.fill_diagonal(d, np.inf)
        nn = float(d.min(axis=1).mean())
    else:
        nn = math.nan
    spread_ = float(np.linalg.norm(pos - pos.mean(axis=0), axis=1).mean()) if n else math.nan
    return comps, {
        "n_clusters": float(len(comps)),
        "largest_cluster_fraction": len(comps[0]) / n if comps else math.nan,
        "nn_distance": nn,
        "spread": spread_,
    }


@pytest.mark.parametrize("n", [0, 1, 2, 3, 7, 20, 150])
@pytest.mark.parametrize("scale", [0.5, 4.0, 30.0])
def test_compiled_cohesion_equals_the_networkx_reference(n, scale):
    rng = np.random.default_rng(n * 100 + int(scale))
    pos = rng.normal(scale=scale, size=(n, 2))
    if n >= 4:
        pos[1] = pos[0]  # coincident robots
        pos[3] = pos[2] + (8.0, 0.0)  # a pair exactly at the radius: not linked
    comps, ref = _reference_cohesion(pos, 8.0)
    ours = cohesion(pos, 8.0)
    assert ours.keys() == ref.keys()
    for key, value in ref.items():
        if math.isnan(value):
            assert math.isnan(ours[key]), key
        else:
            assert math.isclose(ours[key], value, rel_tol=1e-12, abs_tol=1e-12), key
    assert clusters(pos, 8.0) == comps
