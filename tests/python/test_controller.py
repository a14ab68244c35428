"""mlsr.Controller in a plain numpy loop: the verifier's trajectories on the same streams, and
a closed-loop satisfaction that is not below the guarantee."""

import math

import numpy as np
import pytest

import mlsr
from conftest import experiment

try:
    from scipy.stats import beta as _beta  # noqa: F401
except ImportError:  # Clopper–Pearson without scipy: bisection on the binomial tail
    _beta = None


def binomial_upper(successes, trials, alpha):
    """The Clopper–Pearson upper limit at level alpha (two-sided), by bisection on the exact tail."""
    if successes >= trials:
        return 1.0

    def cdf(p):  # P(X ≤ successes) for X ~ Bin(trials, p), in logs
        total, log_term = 0.0, trials * math.log1p(-p)
        for k in range(successes + 1):
            if k > 0:
                log_term += math.log(trials - k + 1) - math.log(k) + math.log(p) - math.log1p(-p)
            total += math.exp(log_term)
        return total

    lo, hi = successes / trials, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        if cdf(mid) > alpha / 2:
            lo = mid
        else:
            hi = mid
    return hi


def run_loop(policy, x0, seed, stream, horizon, use_w):
    """One run in numpy: the user's simulator, the Controller in the loop."""
    m = policy.model
    c = mlsr.Controller(policy, x0, seed=seed, stream=stream)
    x = np.array(x0, dtype=float)
    xs, x_hats, qs = [x.copy()], [c.abstract_state.copy()], [c.dfa_state]
    steps = 0
    while c.status == "running" and steps < horizon:
        u = c.input()
        w = c.sample_noise()
        x = m["A"] @ x + m["B"] @ u + m["offset"] + m["Bw"] @ w
        c.observe(x, w if use_w else None)
        steps += 1
        xs.append(x.copy())
        x_hats.append(c.abstract_state.copy())
        qs.append(c.dfa_state)
    return c.status, np.array(xs), np.array(x_hats), qs


def test_the_same_streams_give_the_verifiers_trajectories(carpark1d_policy):
    seed = 7
    result = mlsr.verify(carpark1d_policy, samples=5, seed=seed, initial_states=[[-8.0]])
    records = [t for t in result["trajectories"] if t["initial_state"] == 0]
    assert len(records) == 3
    for t, record in enumerate(records):
        status, xs, x_hats, _ = run_loop(carpark1d_policy, [-8.0], seed, (0, t), 1000, use_w=True)
        n = record["x"].shape[0]
        assert xs.shape[0] == n, f"trajectory {t}: {xs.shape[0]} points, the verifier's has {n}"
        np.testing.assert_allclose(xs, record["x"], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(x_hats, record["x_hat"])
        assert status == record["outcome"]


def test_closed_loop_satisfaction_is_not_below_the_bound():
    """2-D car park, 2,000 runs of a real loop (the controller recovers w from x⁺)."""
    problem = mlsr.Problem.from_file(experiment("carpark2d.toml"))
    policy = mlsr.synthesize(problem, threads=2)
    # The cell centre whose bound is nearest 1/2 (the test's power is largest there; the grid
    # frame is the state frame here: the noise is diagonal).
    bounds = policy.initial_lower_bound
    x0 = list(policy.centers[int(np.argmin(np.abs(bounds - 0.5)))])
    bound = policy.query(x0)["lower_bound"]
    assert 0.3 < bound < 0.9
    runs, successes = 2000, 0
    for t in range(runs):
        status, _, _, _ = run_loop(policy, x0, 11, (0, t), 1000, use_w=False)
        successes += status == "accepted"
    upper = binomial_upper(successes, runs, 0.01)
    assert bound <= upper, f"bound {bound} above the 99 % upper limit {upper} ({successes}/{runs})"


def test_a_finished_run_refuses_input_and_reset_starts_again(carpark1d_policy):
    c = mlsr.Controller(carpark1d_policy, [5.5])  # inside P1: accepted at once
    assert c.status == "accepted"
    with pytest.raises(mlsr.InputError, match="ended"):
        c.input()
    assert c.reset([-8.0]) == "running"
    assert c.input().shape == (1,)


def test_wrong_sizes_are_input_errors(carpark1d_policy):
    with pytest.raises(mlsr.InputError, match="expected 1"):
        mlsr.Controller(carpark1d_policy, [1.0, 2.0])
    c = mlsr.Controller(carpark1d_policy, [-8.0])
    with pytest.raises(mlsr.InputError, match="expected 1"):
        c.observe([1.0, 2.0])
    with pytest.raises(TypeError):
        c.observe("not a vector")
