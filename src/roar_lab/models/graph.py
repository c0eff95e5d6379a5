"""GCN and GATv2 layers on small dense graphs, in plain torch.

Node features are (B, N, F); ``adjacency[b, i, j]`` is the weight of the edge from node j to node i
(0 = no edge). Self-loops are the caller's: every node needs at least one incoming edge.
"""

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def normalise_adjacency(adjacency: Tensor) -> Tensor:
    """Symmetric GCN normalisation D^-1/2 A D^-1/2 with D the weighted in-degree (Kipf and Welling)."""
    inverse_root_degree = adjacency.sum(-1).clamp_min(1e-12).rsqrt()
    return inverse_root_degree.unsqueeze(-1) * adjacency * inverse_root_degree.unsqueeze(-2)


class GCNLayer(nn.Module):
    """Graph convolution: normalised weighted adjacency times linearly transformed node features."""

    def __init__(self, in_size: int, out_size: int):
        super().__init__()
        self.linear = nn.Linear(in_size, out_size, bias=False)
        self.bias = nn.Parameter(torch.zeros(out_size))

    def forward(self, nodes: Tensor, adjacency: Tensor) -> Tensor:
        return normalise_adjacency(adjacency) @ self.linear(nodes) + self.bias


class GATv2Layer(nn.Module):
    """GATv2 (Brody et al.): e_ij = a . LeakyReLU(W_t x_i + W_s x_j), softmax over the edges into i.

    Heads are averaged (as GATv2Conv with concat=False). Returns node outputs (B, N, out) and the
    attention weights (B, heads, N, N), zero where there is no edge.
    """

    def __init__(self, in_size: int, out_size: int, heads: int, negative_slope: float = 0.2):
        super().__init__()
        self.heads, self.out_size, self.negative_slope = heads, out_size, negative_slope
        self.source = nn.Linear(in_size, heads * out_size)
        self.target = nn.Linear(in_size, heads * out_size)
        self.att = nn.Parameter(torch.empty(heads, out_size))
        self.bias = nn.Parameter(torch.zeros(out_size))
        nn.init.xavier_uniform_(self.att)

    def forward(self, nodes: Tensor, adjacency: Tensor) -> tuple[Tensor, Tensor]:
        batch, count, _ = nodes.shape
        sources = self.source(nodes).view(batch, count, self.heads, self.out_size)
        targets = self.target(nodes).view(batch, count, self.heads, self.out_size)
        pairs = F.leaky_relu(targets.unsqueeze(2) + sources.unsqueeze(1), self.negative_slope)
        scores = (pairs * self.att).sum(-1)  # (B, N_target, N_source, heads)
        scores = scores.masked_fill(adjacency.unsqueeze(-1) <= 0, float("-inf"))
        weights = scores.softmax(dim=2)
        out = torch.einsum("bijh,bjhc->bihc", weights, sources).mean(2) + self.bias
        return out, weights.permute(0, 3, 1, 2)
