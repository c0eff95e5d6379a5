"""Seeding: derived seeds, RNG state capture and restore (weights_only-safe), seeded blocks."""

import io
import random

import numpy as np
import torch

from roar_lab.engine.seeding import (capture_rng_states, derive_seed, preserved_rng_states,
                                     restore_rng_states, seed_everything, seeded_rng)


def draws():
    return random.random(), float(np.random.rand()), float(torch.rand(()))


def test_derived_seeds_are_stable_and_distinct():
    assert derive_seed(1, 2, "sampler") == derive_seed(1, 2, "sampler")
    seeds = {derive_seed(seed, epoch, purpose) for seed in range(3) for epoch in range(3)
             for purpose in ("sampler", "workers")}
    assert len(seeds) == 18 and all(0 <= s < 2**63 for s in seeds)


def test_rng_states_round_trip_through_a_weights_only_file():
    seed_everything(3)
    random.gauss(0, 1)  # leaves a cached gaussian in Python's state
    np.random.randn()
    buffer = io.BytesIO()
    torch.save(capture_rng_states(), buffer)
    expected = draws()
    buffer.seek(0)
    restore_rng_states(torch.load(buffer, weights_only=True))
    assert draws() == expected


def test_seeded_and_preserved_blocks_leave_outside_states_alone():
    seed_everything(0)
    expected = draws()
    seed_everything(0)
    with seeded_rng(5):
        inside = draws()
    with preserved_rng_states():
        draws()
    assert draws() == expected
    with seeded_rng(5):
        assert draws() == inside
