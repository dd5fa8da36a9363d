"""The numba matrix exponential and expmv against scipy and closed forms."""
import numpy as np
import pytest
import scipy.linalg as sl

from solvers import expm
from solvers.exact.kmath import expmv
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


@pytest.mark.parametrize("lam_h", [1e2, 1e6, 1e10, 1e13])
def test_fast_mode_driving_a_slow_one_closed_form(lam_h):
    """[[lf, 0], [c, mu]]: exp = [[e^lf, 0], [c (e^lf - e^mu)/(lf - mu), e^mu]] (times t).

    Plain squaring turns the rounding of the slow factor 1 + mu t/2^s into an
    error 2^s eps ~ |lf| t eps (1e-6 at |lf| t = 1e10); the deviation-form
    squarings keep it at a few eps.
    """
    t, mu, c = 1e-2, -1e-8, 3.0e3
    lf = -lam_h / t
    A = np.array([[lf, 0.0], [c, mu]])
    e_f, e_s = np.exp(lf * t), np.exp(mu * t)
    closed = np.array([[e_f, 0.0], [c * (e_f - e_s) / (lf - mu), e_s]])
    E = expm(A * t)
    assert E[1, 1] == pytest.approx(e_s, rel=4e-16)
    assert np.expm1(mu * t) == pytest.approx(E[1, 1] - 1.0, rel=1e-5)   # 1 - 1e-10 resolved
    assert E[1, 0] == pytest.approx(closed[1, 0], rel=1e-14)
    assert abs(E[0, 0] - e_f) <= 1e-14 * e_f + 1e-30    # decayed: absolutely negligible


def test_zero_rows_and_columns_are_exact():
    """A zero row of A: an exact identity row of exp(A) (a state with zero rate);
    a zero column: an exact identity column (a state nothing depends on)."""
    rng = np.random.default_rng(3)
    B = rng.standard_normal((5, 5))
    A = -(B @ B.T + np.eye(5)) * 1e6 + 3e5 * (B - B.T)     # stable, non-normal
    A[1, :] = 0.0                    # zero rate
    A[:, 3] = 0.0                    # an output
    A[4, :] = 0.0
    A[:, 4] = 0.0                    # decoupled constant
    E = expm(A * 1e-2)               # norm 1e4: many squarings
    I5 = np.eye(5)
    assert np.array_equal(E[1], I5[1]) and np.array_equal(E[4], I5[4])
    assert np.array_equal(E[:, 3], I5[:, 3]) and np.array_equal(E[:, 4], I5[:, 4])


@pytest.mark.parametrize("k", [1.0, 1e4, 1e9])
def test_integrand_rows_do_not_set_the_scaling(k):
    """G = [[-k, 0], [H, 0]] with H = 1e12: exp(G t) = [[e^-kt, 0], [H (1 - e^-kt)/k, 1]].
    The huge integrand row is scaled out (exactly, by a power of two)."""
    H, t = 1e12, 1e-3
    G = np.array([[-k, 0.0], [H, 0.0]])
    E = expm(G * t)
    assert E[0, 0] == pytest.approx(np.exp(-k * t), rel=1e-15)
    assert E[1, 0] == pytest.approx(-H * np.expm1(-k * t) / k, rel=2e-15)
    assert E[1, 1] == 1.0 and E[0, 1] == 0.0


@pytest.mark.parametrize("q", [0, 1, 3, 10])
def test_expm2_both_results(q):
    from solvers._linalg import expm2_nb
    rng = np.random.default_rng(11)
    A = rng.standard_normal((4, 4))
    P, Q = expm2_nb(np.ascontiguousarray(A), 0.01, q)
    assert np.allclose(P, sl.expm(0.01 * A), rtol=1e-14, atol=1e-15)
    ref = sl.expm(0.01 * 2 ** q * A)
    assert np.allclose(Q, ref, rtol=1e-13, atol=1e-14 * np.abs(ref).max())


@pytest.mark.parametrize("scale", [1e-3, 1.0, 40.0])
def test_increment_form_propagators(scale):
    """expm2_inc_nb: exp(.) y = f * y + S y, with f = 1 on rows that do not decay
    much (S their deviation exp - I) and 0 on strongly decaying rows."""
    from solvers._linalg import expm2_inc_nb
    rng = np.random.default_rng(5)
    B = rng.standard_normal((5, 5))
    A = -(B @ B.T + np.eye(5)) + 0.5 * (B - B.T)
    A[2, :] = 0.0                                    # a constant: always an increment row
    for q in (0, 2):
        Sa, fa, Sb, fb = expm2_inc_nb(np.ascontiguousarray(A), scale, q)
        for S, f, t in ((Sa, fa, scale), (Sb, fb, scale * 2 ** q)):
            E = sl.expm(A * t)
            assert np.allclose(S + np.diag(f), E, rtol=1e-13, atol=1e-14)
            assert np.array_equal(f, (np.diag(E) >= 0.5).astype(float))
            assert f[2] == 1.0 and not S[2].any()
