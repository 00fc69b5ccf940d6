"""plant.frame.linear_modes.eig is scipy.linalg.eig bit for bit (the labelled
eigenvalues of the frame use it; its speed is measured in
experiments/benchmarks/frame_linear.py)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from plant.frame.linear_modes import eig


@pytest.mark.parametrize("n", [1, 2, 7, 72])
def test_eig_equals_scipy_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 3, size=(n, 1))
        lam, V = eig(A)
        lam_s, V_s = sla.eig(A)
        assert np.array_equal(lam, lam_s) and np.array_equal(V, V_s)
        assert np.allclose(A @ V, V * lam, atol=1e-8 * np.abs(A).max())


def test_eig_of_a_symmetric_and_a_defective_matrix():
    S = np.diag([3.0, 1.0, 2.0])
    for A in (S, np.array([[1.0, 1.0], [0.0, 1.0]])):
        lam, V = eig(A)
        lam_s, V_s = sla.eig(A)
        assert np.array_equal(lam, lam_s) and np.array_equal(V, V_s)


def test_eig_rejects_non_finite_and_non_square():
    with pytest.raises(ValueError, match="infs or NaNs"):
        eig(np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="square"):
        eig(np.zeros((2, 3)))
