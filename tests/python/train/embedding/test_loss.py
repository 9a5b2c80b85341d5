import itertools
import math

import pytest
import torch

from train.embedding.loss import embedding_loss, own_turn_terms, pairwise_distances, triplet_terms


def softplus(v):
    return math.log1p(math.exp(v))


def brute_force_eq1(x, y, n, k, alpha, intra_weight):
    """Eq. (1) written as its sums (x = map, y = image, row i·K + k), each group averaged."""
    def d(a, b):
        return (a - b).norm().item()

    def J(a, p, q):
        return softplus(alpha * (d(a, p) - d(a, q)))

    cross, intra = [], []
    for i, j in itertools.permutations(range(n), 2):
        for kk, ll, mm in itertools.product(range(k), repeat=3):
            a, p, q = i * k + kk, i * k + ll, j * k + mm
            cross += [J(x[a], y[p], y[q]), J(y[a], x[p], x[q])]
            if kk != ll:
                intra += [J(x[a], x[p], x[q]), J(y[a], y[p], y[q])]
    return sum(cross) / len(cross) + (intra_weight * sum(intra) / len(intra) if intra else 0.0)


def test_hand_computed_two_locations_one_view():
    x = torch.tensor([[0.0, 0.0], [3.0, 0.0]])   # map descriptors
    y = torch.tensor([[1.0, 0.0], [3.0, 4.0]])   # image descriptors
    alpha = 0.15
    # map anchors: (d=1 vs 5), (d=4 vs 2); image anchors: (d=1 vs 2), (d=4 vs 5)
    expected = (softplus(alpha * -4) + softplus(alpha * 2) + 2 * softplus(alpha * -1)) / 4
    loss = embedding_loss(x, y, torch.tensor([0, 1]), alpha, intra_weight=0.5)
    assert loss.item() == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("n,k", [(3, 2), (2, 3), (4, 1)])
def test_matches_brute_force_eq1(n, k):
    generator = torch.Generator().manual_seed(n * 10 + k)
    x, y = torch.randn(n * k, 4, generator=generator), torch.randn(n * k, 4, generator=generator)
    location = torch.arange(n).repeat_interleave(k)
    loss = embedding_loss(x, y, location, alpha=0.7, intra_weight=0.5)
    assert loss.item() == pytest.approx(brute_force_eq1(x, y, n, k, 0.7, 0.5), rel=1e-5)


def test_triplet_masks_exclude_same_location_negatives_and_self_positives():
    n, k = 3, 2
    location = torch.arange(n).repeat_interleave(k)
    same = location[:, None] == location[None, :]
    not_self = ~torch.eye(n * k, dtype=torch.bool)
    x = torch.randn(n * k, 4)
    cross = triplet_terms(x, x, same, ~same, 0.15)
    intra = triplet_terms(x, x, same & not_self, ~same, 0.15)
    assert cross.numel() == n * k * k * (n - 1) * k      # anchors × all l × (j ≠ i, all m)
    assert intra.numel() == n * k * (k - 1) * (n - 1) * k  # l ≠ k


def test_intra_weight_scales_only_the_intra_domain_part():
    location = torch.arange(3).repeat_interleave(2)
    x, y = torch.randn(6, 4), torch.randn(6, 4)
    cross_only = embedding_loss(x, y, location, 0.15, intra_weight=0.0)
    half = embedding_loss(x, y, location, 0.15, intra_weight=0.5)
    full = embedding_loss(x, y, location, 0.15, intra_weight=1.0)
    assert (full - cross_only).item() == pytest.approx(2 * (half - cross_only).item(), rel=1e-5)
    assert (full - cross_only).item() > 0


def test_loss_decreases_when_positives_get_closer():
    generator = torch.Generator().manual_seed(0)
    location = torch.arange(8).repeat_interleave(2)
    x = torch.nn.functional.normalize(torch.randn(16, 16, generator=generator)) * 32
    y = torch.nn.functional.normalize(torch.randn(16, 16, generator=generator)) * 32
    centres = torch.stack([torch.cat([x, y])[torch.cat([location, location]) == i].mean(0)
                           for i in range(8)])[location]
    losses = [embedding_loss(x + t * (centres - x), y + t * (centres - y), location, 0.15, 0.5)
              for t in (0.0, 0.5, 0.9)]
    assert losses[0] > losses[1] > losses[2]


def test_gradient_is_finite_for_coincident_descriptors():
    x = torch.ones(4, 16, requires_grad=True)
    y = torch.ones(4, 16, requires_grad=True)
    embedding_loss(x, y, torch.tensor([0, 0, 1, 1]), 0.15, 0.5).backward()
    assert torch.isfinite(x.grad).all() and torch.isfinite(y.grad).all()


def test_pairwise_distances_are_euclidean():
    a, b = torch.randn(5, 16), torch.randn(7, 16)
    torch.testing.assert_close(pairwise_distances(a, b), torch.cdist(a, b), atol=1e-5, rtol=1e-5)


def brute_force_eq1_sum(x, y, n, k, alpha, rotated=()):
    """Eq. (1) as written: the plain sum of J over every triplet, with rotated map crops as
    extra negatives of every map-negative triplet; returns (sum, number of triplets)."""
    def J(a, p, q):
        return softplus(alpha * ((a - p).norm() - (a - q).norm()).item())

    total, count = 0.0, 0
    for i in range(n):
        for kk, ll in itertools.product(range(k), repeat=2):
            a, p = i * k + kk, i * k + ll
            map_negatives = [x[j * k + m] for j in range(n) if j != i for m in range(k)]
            image_negatives = [y[j * k + m] for j in range(n) if j != i for m in range(k)]
            terms = [J(x[a], y[p], q) for q in image_negatives]
            terms += [J(y[a], x[p], q) for q in map_negatives + list(rotated)]
            if kk != ll:
                terms += [J(x[a], x[p], q) for q in map_negatives + list(rotated)]
                terms += [J(y[a], y[p], q) for q in image_negatives]
            total, count = total + sum(terms), count + len(terms)
    return total, count


@pytest.mark.parametrize("n,k,r", [(3, 2, 0), (2, 3, 2), (3, 1, 1)])
def test_triplet_mean_is_eq1_divided_by_the_triplet_count(n, k, r):
    generator = torch.Generator().manual_seed(7 * n + k + r)
    x, y = torch.randn(n * k, 4, generator=generator), torch.randn(n * k, 4, generator=generator)
    rotated = torch.randn(n * r, 4, generator=generator)
    location = torch.arange(n).repeat_interleave(k)
    loss = embedding_loss(x, y, location, 0.4, 1.0, "triplet_mean", negative_map_desc=rotated)
    total, count = brute_force_eq1_sum(x, y, n, k, 0.4, rotated)
    assert loss.item() == pytest.approx(total / count, rel=1e-5)


def test_rotated_map_near_the_image_costs_more_than_far_from_it():
    generator = torch.Generator().manual_seed(3)
    location = torch.arange(3).repeat_interleave(2)
    x, y = torch.randn(6, 8, generator=generator), torch.randn(6, 8, generator=generator)
    near = embedding_loss(x, y, location, 0.5, 1.0, "triplet_mean", negative_map_desc=y[:1] + 0.01)
    far = embedding_loss(x, y, location, 0.5, 1.0, "triplet_mean", negative_map_desc=y[:1] + 50)
    assert near > far


def test_unknown_reduction_is_refused():
    with pytest.raises(ValueError, match="reduction"):
        embedding_loss(torch.zeros(2, 4), torch.zeros(2, 4), torch.tensor([0, 1]), 0.15, 0.5, "sum")


def test_own_turn_terms_are_every_image_against_its_own_maps_and_their_turns():
    n, k, turns = 3, 2, 3
    generator = torch.Generator().manual_seed(7)
    x, y = torch.randn(n * k, 4, generator=generator), torch.randn(n * k, 4, generator=generator)
    turned = torch.randn(turns, n * k, 4, generator=generator)
    location = torch.arange(n).repeat_interleave(k)
    expected = []
    for a in range(n * k):
        own = [r for r in range(n * k) if location[r] == location[a]]
        for p, q, t in itertools.product(own, own, range(turns)):
            expected.append(softplus(0.15 * ((y[a] - x[p]).norm() - (y[a] - turned[t, q]).norm())))
    terms = own_turn_terms(x, y, turned, location, 0.15)
    assert terms.numel() == n * k * k * k * turns
    assert sorted(terms.tolist()) == pytest.approx(sorted(expected), rel=1e-5)
