"""GCN and GATv2 layers against direct per-node computations."""

import torch
import torch.nn.functional as F

from roar_lab.models.graph import GATv2Layer, GCNLayer, normalise_adjacency


def test_gcn_normalisation():
    adjacency = torch.tensor([[[1.0, 1.0, 0.0], [0.5, 1.0, 0.0], [1.0, 1.0, 1.0]]])
    degree = adjacency.sum(-1)[0]
    expected = torch.tensor([[adjacency[0, i, j] / (degree[i] * degree[j]).sqrt() for j in range(3)] for i in range(3)])
    torch.testing.assert_close(normalise_adjacency(adjacency)[0], expected)


def test_gcn_layer_is_normalised_propagation():
    torch.manual_seed(0)
    layer = GCNLayer(5, 4)
    nodes, adjacency = torch.randn(2, 3, 5), torch.ones(2, 3, 3)
    expected = (adjacency / 3) @ (nodes @ layer.linear.weight.T) + layer.bias
    torch.testing.assert_close(layer(nodes, adjacency), expected)


def test_gatv2_matches_per_edge_formula():
    torch.manual_seed(0)
    layer = GATv2Layer(5, 4, heads=2)
    nodes = torch.randn(1, 3, 5)
    adjacency = torch.tensor([[[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]])
    out, attention = layer(nodes, adjacency)
    sources = layer.source(nodes[0]).view(3, 2, 4)
    targets = layer.target(nodes[0]).view(3, 2, 4)
    for i in range(3):
        neighbours = [j for j in range(3) if adjacency[0, i, j] > 0]
        head_outputs = []
        for h in range(2):
            scores = torch.stack([layer.att[h] @ F.leaky_relu(targets[i, h] + sources[j, h], 0.2) for j in neighbours])
            weights = scores.softmax(0)
            torch.testing.assert_close(attention[0, h, i, neighbours], weights)
            head_outputs.append(sum(w * sources[j, h] for w, j in zip(weights, neighbours)))
        torch.testing.assert_close(out[0, i], torch.stack(head_outputs).mean(0) + layer.bias)
    assert attention[0, :, 0, 2].eq(0).all() and attention[0, :, 2, 0].eq(0).all()
