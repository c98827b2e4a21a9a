"""The communication graph: who is in range of whom, by each metric."""

import itertools

import numpy as np
import pytest

from autonomy.comm import CommGraph
from autonomy.lattice import Lattice, Pose


def test_euclidean_range_is_inclusive_at_the_boundary_and_symmetric():
    g = CommGraph(Lattice(), "euclidean", range_m=5.0)
    a = (0.0, 0.0, 10.0)
    assert g.in_range(a, (3.0, 4.0, 10.0))  # exactly 5 m
    assert not g.in_range(a, (3.0, 4.0 + 1e-6, 10.0))
    assert g.in_range(a, (0.0, 0.0, 15.0)) and not g.in_range(a, (0.0, 0.0, 15.001))
    pts = [(0.0, 0.0, 5.4), (3.0, 4.0, 5.4), (40.0, 40.0, 30.0), (0.0, 3.0, 9.0)]
    adj = g.adjacency(pts)
    assert np.array_equal(adj, adj.T) and not adj.diagonal().any()
    for i, j in itertools.combinations(range(4), 2):
        assert adj[i, j] == g.in_range(pts[i], pts[j]) == g.in_range(pts[j], pts[i])


def test_lattice_box_counts_lattice_steps_per_axis():
    lat = Lattice()
    g = CommGraph(lat, "lattice-box", range_steps=2)
    home = lat.to_metres(Pose(5, 5, 2))
    assert g.in_range(home, lat.to_metres(Pose(7, 3, 4)))  # 2 steps on every axis
    assert not g.in_range(home, lat.to_metres(Pose(8, 5, 2)))  # 3 steps north
    assert not g.in_range(home, lat.to_metres(Pose(5, 5, 5)))  # 3 levels up
    # A box, not a ball: the corner at 2 steps on each axis is in range.
    corner = lat.to_metres(Pose(7, 7, 2))
    assert g.in_range(home, corner)
    assert not CommGraph(lat, "euclidean", range_m=2 * lat.spacing_m).in_range(home, corner)
    with pytest.raises(ValueError):
        CommGraph(lat, "manhattan")
