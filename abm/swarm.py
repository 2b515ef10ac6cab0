"""Swarm cohesion ("huddling") measures of a set of robot positions, scenario-agnostic.

Clusters are the connected components of the proximity graph (robots closer than a
distance are joined), built with networkx. All functions take an ``(n, 2)`` array.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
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


def clusters(positions: np.ndarray, radius: float) -> list[set[int]]:
    """Connected components of the proximity graph, largest first (row indices)."""
    comps = nx.connected_components(proximity_graph(positions, radius))
    return sorted(comps, key=lambda c: (-len(c), min(c)))


def largest_cluster_fraction(positions: np.ndarray, radius: float) -> float:
    """Share of the robots in the largest cluster (NaN for no robots)."""
    n = len(np.asarray(positions).reshape(-1, 2))
    return len(clusters(positions, radius)[0]) / n if n else math.nan


def mean_nearest_neighbour_distance(positions: np.ndarray) -> float:
    """Mean over robots of the distance to the nearest other robot (NaN below 2 robots)."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(pos) < 2:
        return math.nan
    d = squareform(pdist(pos))
    np.fill_diagonal(d, np.inf)
    return float(d.min(axis=1).mean())


def spread(positions: np.ndarray) -> float:
    """Mean distance of the robots to their centroid (NaN for no robots)."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(pos) == 0:
        return math.nan
    return float(np.linalg.norm(pos - pos.mean(axis=0), axis=1).mean())


def cohesion(positions: np.ndarray, radius: float) -> dict[str, float]:
    """All four measures at once: n_clusters, largest_cluster_fraction, nn_distance, spread."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    comps = clusters(pos, radius) if len(pos) else []
    return {
        "n_clusters": float(len(comps)),
        "largest_cluster_fraction": len(comps[0]) / len(pos) if comps else math.nan,
        "nn_distance": mean_nearest_neighbour_distance(pos),
        "spread": spread(pos),
    }
