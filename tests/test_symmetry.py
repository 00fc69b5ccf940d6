"""Tests of the symmetry-adapted decomposition (plant.symmetry) on synthetic matrices."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ModelError
from plant.lever4 import four_magnet_patterns
from plant.symmetry import (
    block_eigvals,
    decompose,
    label_modes,
    pattern_matrix,
    symmetry_transform,
)

GROUPS = tuple(tuple(3 * j + k for k in range(3)) for j in range(4))
PATS = four_magnet_patterns()


def _symmetric_matrix(rng):
    """A 12 x 12 matrix that is block diagonal in the pattern coordinates."""
    T = symmetry_transform(GROUPS, PATS)
    blocks = [rng.normal(size=(3, 3)) for _ in PATS]
    Aq = np.zeros((12, 12))
    for k, b in enumerate(blocks):
        Aq[3 * k:3 * k + 3, 3 * k:3 * k + 3] = b
    return T.T @ Aq @ T, blocks


def test_transform_is_orthogonal_and_patterns_are_hadamard():
    T = symmetry_transform(GROUPS, PATS)
    np.testing.assert_allclose(T @ T.T, np.eye(12), atol=1e-15)
    H = pattern_matrix(PATS)
    np.testing.assert_allclose(H * 2, np.array(list(PATS.values())), atol=0)


def test_decompose_recovers_the_blocks_and_eigenvalues():
    rng = np.random.default_rng(3)
    A, blocks = _symmetric_matrix(rng)
    dec = decompose(A, GROUPS, PATS)
    assert dec.coupling < 1e-14
    for b, name in zip(blocks, PATS, strict=True):
        np.testing.assert_allclose(dec.blocks[name], b, atol=1e-13)
    full = np.sort_complex(np.linalg.eigvals(A))
    joined = np.sort_complex(np.concatenate(list(dec.eigenvalues.values())))
    np.testing.assert_allclose(joined, full, rtol=1e-10, atol=1e-12)
    stacked = block_eigvals(np.stack([A, 2 * A]), GROUPS, PATS)
    assert stacked.shape == (2, 4, 3)
    np.testing.assert_allclose(np.sort_complex(stacked[1].ravel()), 2 * full, atol=1e-11)


def test_coupling_detects_a_broken_symmetry():
    rng = np.random.default_rng(4)
    A, _ = _symmetric_matrix(rng)
    A[0, 3] += 0.1  # magnet A's alpha couples to magnet B's alpha only
    assert decompose(A, GROUPS, PATS).coupling > 1e-3


def test_label_modes_on_pattern_vectors():
    T = symmetry_transform(GROUPS, PATS)
    V = T.T[:, [7, 0, 10]]  # coordinates of asym2 (omega), asym1 (alpha), sym2 (alpha)
    labels, w = label_modes(V, GROUPS, PATS)
    assert labels == ["asym2", "asym1", "sym2"]
    np.testing.assert_allclose(w.sum(axis=1), 1.0)


def test_bad_patterns_and_groups():
    with pytest.raises(ModelError, match="n vectors over n magnets"):
        pattern_matrix({"a": (1, 1), "b": (1, -1), "c": (1, 1)})
    with pytest.raises(ModelError, match="do not fit"):
        symmetry_transform(GROUPS, {"sym": (1, 1), "asym": (1, -1)})
    with pytest.raises(ModelError, match="exactly once"):
        symmetry_transform(((0, 1, 2), (2, 3, 4)), {"sym": (1, 1), "asym": (1, -1)})
