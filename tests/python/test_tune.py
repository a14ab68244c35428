"""mlsr.tune: the layer search; its tuned problem reproduces its policy's bound without the search."""

import numpy as np
import pytest

import mlsr
from conftest import experiment


def test_the_tuned_problem_reproduces_the_bound():
    problem = mlsr.Problem.from_file(experiment("carpark1d_auto.toml"))
    tuned, policy, evaluations = mlsr.tune(problem, budget_seconds=20, threads=2)
    assert tuned.num_layers == 2 and tuned.epsilon[0] > tuned.epsilon[1]
    assert evaluations and evaluations[-1]["stage"] == "final"
    # Every reported bound is that of a real configuration: the best one is the policy's.
    assert max(e["bound_at_initial_state"] for e in evaluations if e["evaluated"]) <= policy.bound_at_initial_state + 1e-12
    again = mlsr.synthesize(tuned, threads=2)
    assert again.bound_at_initial_state == policy.bound_at_initial_state
    assert np.array_equal(again.value, policy.value)
    # The hand-picked layers of carpark1d.toml are not better than the search's.
    hand = mlsr.synthesize(mlsr.Problem.from_file(experiment("carpark1d.toml")), threads=2)
    assert hand.bound_at_initial_state <= policy.bound_at_initial_state


def test_tune_needs_layers_auto_and_a_positive_budget(carpark1d):
    with pytest.raises(mlsr.InputError, match="layers_auto"):
        mlsr.tune(carpark1d)
    with pytest.raises(mlsr.InputError, match="budget_seconds"):
        mlsr.tune(mlsr.Problem.from_file(experiment("carpark1d_auto.toml")), budget_seconds=-1)


def test_a_box_with_the_optimised_interface_is_tuned_and_reproduced():
    # experiments/unstable1d.toml (box relation, u = û + K_ij (x − x̂)) with [layers_auto]:
    # the search quantifies each candidate as the synthesis does, and the tuned problem states
    # the relation (shape, feedback, margin, the computed box), so it reproduces the policy.
    with open(experiment("unstable1d.toml")) as f:
        text = f.read().replace("[[layers]]\nepsilon = 0.05\n", "[layers_auto]\ncount = 2\nbudget_seconds = 20\n")
    problem = mlsr.Problem.from_toml(text, "unstable1d_auto.toml")
    tuned, policy, evaluations = mlsr.tune(problem, threads=2)
    assert tuned.num_layers == 2
    assert 'shape = "box"' in tuned.source_text and 'feedback = "optimised"' in tuned.source_text
    again = mlsr.synthesize(tuned, threads=2)
    assert again.bound_at_initial_state == policy.bound_at_initial_state
    assert np.array_equal(again.value, policy.value)
    hand = mlsr.synthesize(mlsr.Problem.from_file(experiment("unstable1d.toml")), threads=2)
    assert hand.bound_at_initial_state <= policy.bound_at_initial_state
