"""The slot layout of neighbourhoods (self first, neighbours after, reverse slots point back) and the graphs."""

import numpy as np
import torch

from controllers.neighbourhood import adjacency_from_positions, neighbourhoods, thinned_adjacency
from controllers.numpy_runtime import linked_neighbours
from controllers.rollout import adjacency_within
from tests.conftest import random_graph


def test_slot_zero_is_the_robot_itself_and_valid_slots_are_its_neighbours():
    adjacency = random_graph(10, batch=3, seed=2, isolated=(4,))
    hoods = neighbourhoods(adjacency)
    assert torch.equal(hoods.index[..., 0], torch.arange(10).expand(3, 10))
    assert hoods.index.shape[-1] == int(adjacency.sum(-1).max())
    for b in range(3):
        for i in range(10):
            listed = set(hoods.index[b, i][hoods.valid[b, i]].tolist())
            assert listed == set(torch.nonzero(adjacency[b, i]).flatten().tolist())


def test_reverse_slot_holds_the_robot_in_its_neighbours_sequence():
    adjacency = random_graph(12, batch=2, seed=5, edge_probability=0.5)
    hoods = neighbourhoods(adjacency)
    j = hoods.index
    back = torch.gather(hoods.index.flatten(1), 1, (j * j.shape[-1] + hoods.reverse).flatten(1)).reshape(j.shape)
    expected = torch.arange(12).view(1, 12, 1).expand_as(back)
    assert torch.equal(back[hoods.valid], expected[hoods.valid])


def test_adjacency_from_positions_uses_a_strict_radius_and_self_loops():
    positions = torch.tensor([[[0.0, 0.0], [0.45, 0.0], [0.44, 0.0]]])
    adjacency = adjacency_from_positions(positions, 0.45)
    assert adjacency[0].tolist() == [[True, False, True], [False, True, True], [True, True, True]]


def test_torch_and_numpy_graphs_agree_on_a_grid_with_pairs_exactly_at_the_radius():
    """The batched policy's graph and the robots' graph: strictly inside r_comm, symmetric, for > 25 robots."""
    grid = torch.stack(torch.meshgrid(torch.arange(8.0), torch.arange(8.0), indexing="ij"), dim=-1).reshape(1, 64, 2) * 0.25
    adjacency = adjacency_from_positions(grid.to(torch.float64), 0.5)
    assert torch.equal(adjacency, adjacency.transpose(-1, -2))
    np.testing.assert_array_equal(adjacency[0].numpy(), adjacency_within(grid[0].double().numpy(), 0.5))
    assert adjacency[0].sum(dim=-1).max() == 9, "grid neighbours at 0.25 and 0.354 m count; those at 0.5 m do not"


def test_a_witness_near_either_end_screens_a_link_of_the_thinned_graph():
    """a, b, c on a line at 0, 0.1, 0.15 m: c is nearer to b than a is (a-b goes), b nearer to a than c is (a-c goes)."""
    positions = torch.tensor([[[0.0, 0.0], [0.1, 0.0], [0.15, 0.0], [2.0, 0.0], [2.5, 0.0]]], dtype=torch.float64)
    thinned = thinned_adjacency(adjacency_from_positions(positions, 0.75), positions)[0]
    links = {(i, j) for i in range(5) for j in range(i + 1, 5) if thinned[i, j]}
    assert links == {(1, 2), (3, 4)}, "a pair with no robot near both keeps its link"
    assert thinned.diagonal().all()


def test_the_thinned_graph_is_an_undirected_subgraph_of_the_disk_graph():
    positions = torch.rand(4, 16, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64) * 2 - 1
    disk = adjacency_from_positions(positions, 0.75)
    thinned = thinned_adjacency(disk, positions)
    assert torch.equal(thinned, thinned.transpose(-1, -2))
    assert not (thinned & ~disk).any()
    assert thinned.sum() < disk.sum()


def test_each_robot_decides_its_thinned_links_alone_as_the_batched_graph_does():
    """numpy_runtime.linked_neighbours sees only what robot i heard (its disk neighbours) and the radius."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        n = int(rng.integers(2, 14))
        positions = rng.uniform(-0.8, 0.8, (n, 2))
        disk = adjacency_within(positions, 0.75)
        thinned = thinned_adjacency(torch.as_tensor(disk), torch.as_tensor(positions)).numpy()
        for i in range(n):
            heard = [j for j in range(n) if j != i and disk[i, j]]
            kept = sorted(heard[row - 1] for row in linked_neighbours(positions[[i, *heard]], 0.75))
            assert kept == [j for j in range(n) if j != i and thinned[i, j]]
