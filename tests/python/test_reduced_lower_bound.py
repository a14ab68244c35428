"""R_r's output radius against an independent lower bound (docs/reduction.md, "Any shape").

Every reduced relation of SPEC §12/§15 that holds at e0 = 0 and is invariant under the
truncated disturbances contains the minimal robust invariant set of e+ = (A + B K_r) e + d, so
its output radius is at least that set's support in the output directions. The support is
computed here by experiments/analysis/reduced_relation_lower_bound.py from the problem file
alone (numpy, its own zonotope and truncation radius, no solver), for the gain K_r mlsr
reports. A radius below it would be an unsound relation. The box LP is also checked to be
within 5 % of it (the LP covers the grid box enlarged by the grid layer's ε, the bound only the
grid box), and a budget ten times larger is shown to fall below the bound for 10⁻², so the
comparison can tell the budgets apart.
"""

import os
import sys
import tomllib

import numpy as np
import pytest

from conftest import SOURCE, cli_json

sys.path.insert(0, os.path.join(SOURCE, "experiments", "analysis"))
import reduced_relation_lower_bound as lower_bound  # noqa: E402


def benchmark(name):
    return os.path.join(SOURCE, "experiments", "benchmarks", name + ".toml")


def support_for(path, delta, gain):
    with open(path, "rb") as f:
        problem = tomllib.load(f)
    A, B, C, centre, G = lower_bound.disturbance_zonotope(problem, delta)
    return lower_bound.output_radius(A, B, C, centre, G, np.array(gain))


@pytest.mark.parametrize("name,shape", [("bas4d_reduced_box_band", "box"),
                                        ("bas4d_reduced_box", "box"),
                                        ("bas4d_reduced", "ellipsoid")])
def test_output_radius_is_at_least_the_minimal_invariant_support(name, shape):
    path = benchmark(name)
    r = cli_json("quantify", path)["reduction"]
    assert r["shape"] == shape
    bound = support_for(path, r["delta"], r["K"])
    assert bound > 0.1
    assert r["epsilon"] >= bound * (1.0 - 1e-9), (r["epsilon"], bound)
    if shape == "box":
        assert r["epsilon"] <= 1.05 * bound, (r["epsilon"], bound)


def test_a_larger_budget_falls_below_the_bound_of_the_smaller():
    path = benchmark("bas4d_reduced_box_band")
    tight = cli_json("quantify", path)["reduction"]
    loose = cli_json("quantify", path, "--reduction-budget", "0.1")["reduction"]
    assert loose["delta"] > 0.05
    assert loose["epsilon"] < support_for(path, tight["delta"], loose["K"])
