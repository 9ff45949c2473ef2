"""Convergence of the future cost itself, against a slow reference written as the paper does."""
from __future__ import annotations

import numpy as np

from installation.texture.future_cost import solve_future_cost


def reference_gauss_seidel(cost_p, alpha, tol=1e-12, max_sweeps=200_000):
    """The paper's iteration: m updated in place, rows from the last frame to the first."""
    n = cost_p.shape[0]
    m = np.zeros(n)
    for _ in range(max_sweeps):
        change = 0.0
        for i in range(n - 1, -1, -1):
            new = np.min(cost_p[i] + alpha * m)
            change = max(change, abs(new - m[i]) / max(abs(new), 1e-300)
                         if np.isfinite(new) and np.isfinite(m[i])
                         else (0.0 if new == m[i] else 1.0))
            m[i] = new
        if change < tol:
            return m
    raise AssertionError("reference did not converge")


def random_costs(n, seed):
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.5, 5.0, (n, n)) ** 2
    c[rng.random((n, n)) < 0.6] = np.inf
    idx = np.arange(n - 1)
    c[idx, idx + 1] = 0.0
    c[-1] = np.inf  # dead end
    return c


def test_matches_reference_and_satisfies_bellman():
    for seed in range(3):
        c = random_costs(40, seed)
        fut = solve_future_cost(c, alpha=0.995)
        ref = reference_gauss_seidel(c, 0.995)
        finite = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(fut.min_cost), finite)
        np.testing.assert_allclose(fut.min_cost[finite], ref[finite], rtol=1e-9)
        # Every row satisfies m_i = min_j C^p_ij + alpha m_j: no row left un-updated.
        q = np.min(c + 0.995 * fut.min_cost[None, :], axis=1)
        np.testing.assert_allclose(q[finite], fut.min_cost[finite], rtol=1e-9)
        assert fut.residual <= fut.tolerance
        assert fut.sweeps < 30


def test_last_frame_is_a_dead_end_and_doomed_frames_stay_infinite():
    n = 30
    c = np.full((n, n), np.inf)
    idx = np.arange(n - 1)
    c[idx, idx + 1] = 0.0
    c[19, 5] = 1.0  # a loop 5..19; frames 20.. can only run on into the last frame
    fut = solve_future_cost(c, alpha=0.99)
    assert np.all(np.isfinite(fut.min_cost[:20]))
    assert np.all(np.isinf(fut.min_cost[20:]))
    # loop value: cost 1 every 15 frames, discounted: m_19 = 1 + 0.99^15 m_19
    np.testing.assert_allclose(fut.min_cost[19], 1.0 / (1 - 0.99 ** 15), rtol=1e-9)


def test_converges_in_few_sweeps_where_jacobi_needs_thousands():
    c = random_costs(300, 7)
    fut = solve_future_cost(c, alpha=0.995)
    assert fut.sweeps <= 40
    # A Jacobi iteration with the same tolerance would need about log(tol)/log(alpha) sweeps.
    assert np.log(fut.tolerance) / np.log(0.995) > 3000


def test_rows_seeded_from_an_all_infinite_start_are_solved():
    """A start policy that plays every frame into the dead end (all values +inf): the seeding
    sweeps find the loop, and the first improvement must start from their values, not from the
    start's infinities (it stopped at once with everything +inf)."""
    import numpy as np

    from installation.texture.future_cost import policy_iteration

    n = 12
    cost_p = np.full((n, n), np.inf)
    rows = np.arange(n - 1)
    cost_p[rows, rows + 1] = 0.0
    cost_p[8, 2] = 1.0  # the one loop: 2 .. 8
    cost_p[n - 1] = np.inf  # the dead end

    def sweep(discounted):
        q = cost_p + discounted[None, :]
        best = np.argmin(q, axis=1)
        return best, q[np.arange(n), best], cost_p[np.arange(n), best]

    start = np.minimum(np.arange(n) + 1, n - 1)  # plain playback: into the dead end
    fut = policy_iteration(sweep, start, cost_p[np.arange(n), start], 0.9)
    assert np.all(np.isfinite(fut.min_cost[:9])) and np.all(np.isinf(fut.min_cost[9:]))
