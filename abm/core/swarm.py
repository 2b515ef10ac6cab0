"""Swarm cohesion ("huddling") measures of a set of robot positions, scenario-agnostic.

Clusters are the connected components of the proximity graph (robots closer than a
distance are joined). The measures are one compiled pass over the robot pairs
(:func:`cohesion_measures`, union-find for the components); :func:`proximity_graph` builds
the same graph in networkx for whoever wants the graph itself. All functions take an
``(n, 2)`` array.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
from numba import njit
from scipy.spatial.distance import pdist, squareform


def proximity_graph(positions: np.ndarray, radius: float) -> nx.Graph:
    """Graph with one node per robot and an edge between robots closer than ``radius``."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    g = nx.Graph()
    g.add_nodes_from(range(len(pos)))
    if len(pos) > 1:
        i, j = np.nonzero(np.triu(squareform(pdist(pos)) < radius, k=1))
        g.add_edges_from(zip(i.tolist(), j.tolist(), strict=True))
    return g


@njit(cache=True, error_model="numpy")
def _find(parent: np.ndarray, i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(cache=True, error_model="numpy")
def cluster_labels(positions: np.ndarray, radius: float) -> np.ndarray:
    """Component root of each robot in the proximity graph (pairs closer than ``radius``)."""
    n = positions.shape[0]
    parent = np.arange(n)
    for i in range(n):
        xi, yi = positions[i, 0], positions[i, 1]
        for j in range(i + 1, n):
            dx = positions[j, 0] - xi
            dy = positions[j, 1] - yi
            if math.sqrt(dx * dx + dy * dy) < radius:  # as scipy's pdist computes it
                a, b = _find(parent, i), _find(parent, j)
                if a != b:
                    parent[max(a, b)] = min(a, b)
    for i in range(n):
        parent[i] = _find(parent, i)
    return parent


@njit(cache=True, error_model="numpy")
def cohesion_measures(positions: np.ndarray, radius: float) -> tuple[float, float, float, float]:
    """(n_clusters, largest_cluster_fraction, nn_distance, spread) in one O(n^2) pass.

    Same definitions as :func:`cohesion` (NaN where a measure needs more robots).
    """
    n = positions.shape[0]
    if n == 0:
        return 0.0, math.nan, math.nan, math.nan
    labels = cluster_labels(positions, radius)
    size = np.zeros(n, dtype=np.int64)
    for i in range(n):
        size[labels[i]] += 1
    n_clusters = 0
    largest = 0
    for i in range(n):
        if size[i] > 0:
            n_clusters += 1
            largest = max(largest, size[i])
    nn = math.nan
    if n >= 2:
        total = 0.0
        for i in range(n):
            best = math.inf
            for j in range(n):
                if j != i:
                    dx = positions[j, 0] - positions[i, 0]
                    dy = positions[j, 1] - positions[i, 1]
                    best = min(best, math.sqrt(dx * dx + dy * dy))
            total += best
        nn = total / n
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += positions[i, 0]
        cy += positions[i, 1]
    cx /= n
    cy /= n
    spread_sum = 0.0
    for i in range(n):
        dx = positions[i, 0] - cx
        dy = positions[i, 1] - cy
        spread_sum += math.sqrt(dx * dx + dy * dy)
    return float(n_clusters), largest / n, nn, spread_sum / n


def clusters(positions: np.ndarray, radius: float) -> list[set[int]]:
    """Connected components of the proximity graph, largest first (row indices)."""
    pos = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
    labels = cluster_labels(pos, float(radius)) if len(pos) else np.zeros(0, dtype=int)
    comps: dict[int, set[int]] = {}
    for i, root in enumerate(labels.tolist()):
        comps.setdefault(root, set()).add(i)
    return sorted(comps.values(), key=lambda c: (-len(c), min(c)))


def largest_cluster_fraction(positions: np.ndarray, radius: float) -> float:
    """Share of the robots in the largest cluster (NaN for no robots)."""
    return cohesion(positions, radius)["largest_cluster_fraction"]


def mean_nearest_neighbour_distance(positions: np.ndarray) -> float:
    """Mean over robots of the distance to the nearest other robot (NaN below 2 robots)."""
    return cohesion(positions, 0.0)["nn_distance"]


def spread(positions: np.ndarray) -> float:
    """Mean distance of the robots to their centroid (NaN for no robots)."""
    return cohesion(positions, 0.0)["spread"]


def cohesion(positions: np.ndarray, radius: float) -> dict[str, float]:
    """All four measures at once: n_clusters, largest_cluster_fraction, nn_distance, spread."""
    pos = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
    values = cohesion_measures(pos, float(radius))
    return dict(zip(COHESION_MEASURES, values, strict=True))


COHESION_MEASURES = ("n_clusters", "largest_cluster_fraction", "nn_distance", "spread")
