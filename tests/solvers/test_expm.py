"""The numba matrix exponential and expmv against scipy and closed forms."""
import numpy as np
import pytest
import scipy.linalg as sl

from solvers import expm
from solvers._kern_math import expmv
from solvers.affine import augment


@pytest.mark.parametrize("n", [1, 2, 3, 5, 9, 16])
@pytest.mark.parametrize("scale", [1e-6, 1e-2, 0.3, 1.0, 4.0, 30.0])
def test_random_vs_scipy(n, scale):
    rng = np.random.default_rng(n * 1000 + int(scale * 100))
    A = rng.standard_normal((n, n)) * scale / np.sqrt(n)
    ref = sl.expm(A)
    err = np.abs(expm(A) - ref).max() / max(np.abs(ref).max(), 1.0)
    assert err < 1e-13 * max(1.0, scale)


def test_stiff_eigenvalues_long_interval():
    """Eigenvalues -1e6 and -1 over 10 ms (norm 1e4: many squarings)."""
    A = np.array([[-1e6, 0.0], [0.0, -1.0]])
    R = np.array([[1.0, 2.0], [0.0, 1.0]])
    B = R @ A @ np.linalg.inv(R)
    h = 1e-2
    closed = R @ np.diag([np.exp(-1e6 * h), np.exp(-h)]) @ np.linalg.inv(R)
    assert np.allclose(expm(B * h), closed, rtol=1e-12, atol=1e-14)
    assert np.allclose(expm(B * h), sl.expm(B * h), rtol=1e-12, atol=1e-14)


def test_stiff_augmented_affine_step():
    """[[A, b], [0, 0]] with A = -1e6 over 10 ms: x(h) = -b/a (1 - e^{ah}) + e^{ah} x0."""
    a, b, x0, h = -1e6, 3.0e6, 2.0, 1e-2
    E = expm(augment([[a]], [b]) * h)
    x = E[0] @ np.array([x0, 1.0])
    assert x == pytest.approx(-b / a * (1 - np.exp(a * h)) + np.exp(a * h) * x0, rel=1e-14)


def test_singular_and_nilpotent():
    assert np.array_equal(expm(np.zeros((3, 3))), np.eye(3))
    N = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    t = 2.5
    closed = np.array([[1, t, t * t / 2], [0, 1, t], [0, 0, 1]])
    assert np.allclose(expm(N * t), closed, rtol=1e-14, atol=1e-14)
    # singular A with a source: the augmented matrix has a zero eigenvalue twice
    A = np.array([[0.0, 1.0], [0.0, -3.0]])
    M = augment(A, [0.0, 6.0])
    assert np.allclose(expm(M * 0.7), sl.expm(M * 0.7), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("t", [1e-9, 1e-3, 0.5, 3.0, 40.0])
def test_expmv_vs_scipy(t):
    rng = np.random.default_rng(7)
    A = rng.standard_normal((4, 4))
    v = rng.standard_normal(4)
    F = np.zeros(64)
    F[:16] = A.ravel()
    F[16:20] = v
    expmv(F, 0, 4, np.abs(A).sum(axis=0).max(), t, 16, 20, 24, 28)
    ref = sl.expm(A * t) @ v
    assert np.allclose(F[20:24], ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
