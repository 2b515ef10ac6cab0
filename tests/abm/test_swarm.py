"""Swarm cohesion measures: clusters (networkx), nearest-neighbour distance, spread."""

import math

import numpy as np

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
