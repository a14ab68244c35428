"""One report, two front ends: for every command (info, quantify, synth, query, verify, tune) the
Python dict has the keys and values of the command line's `--json` object (issue #33; both are
to_json of the same library report, synth/report/ and verify/verify_report.hpp).

Three small problems cover the relation's forms: a grid interface (u = û + K (x − x̂) with the
ellipsoid), a box relation (with the optimised interface) and a [reduction] (R_r a box; an
ellipsoid R_r is quantified on its own). Timings (seconds,
seconds_by_stage) and the process's resident peaks are the only values left out; Python's
verify adds the recorded trajectories, which the command line writes to its -o file only.
"""

import json

import pytest

import mlsr
from conftest import experiment, run_cli

# Measurements of the run, not results: they differ between any two runs.
# budget_seconds: a tune variant's share is of the budget left when it starts (wall-clock).
TIMINGS = {"seconds", "seconds_by_stage", "peak_memory_bytes", "peak_memory_bytes_by_process", "budget_seconds"}


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def assert_same_report(py, cli):
    assert isinstance(py, dict)
    assert set(py) == set(cli), f"keys only in Python: {set(py) - set(cli)}, only in the CLI: {set(cli) - set(py)}"
    # The CLI's JSON text round-trips the doubles exactly (nlohmann writes the shortest form).
    assert without_timings(py) == without_timings(cli)


def small_grid_interface(text):
    return text.replace("cells = [400, 400]", "cells = [40, 40]")


def box_reduction(text):
    """R_r as a box (one SDP; the 7-D ellipsoid's vertices take seconds per quantification)."""
    return text.replace("truncation = 1e-4\n", 'truncation = 1e-4\nshape = "box"\n', 1)


# name, source file, edit of its text (smaller grids keep each case to a few seconds), x0 of the query.
CASES = {
    "grid_interface": ("benchmarks/integrator_chain_2_feedback.toml", small_grid_interface, [0.1, -0.2]),
    "box": ("unstable1d.toml", lambda t: t, [-1.0]),
    "reduction": ("benchmarks/bas7d_reduced.toml", box_reduction,
                  [20.0, 17.53255624, 13.11327975, 11.97736518, 16.18965105, 15.65179556, 19.07600949]),
}


def layers_auto_text(text):
    """The problem with its [[layers]] replaced by a one-layer [layers_auto] search whose budget
    is never the limit (so the search, and with it the report, is deterministic)."""
    out, skipping = [], False
    for line in text.splitlines(keepends=True):
        if line.strip() == "[[layers]]":
            if not any(l.startswith("[layers_auto]") for l in out):
                out.append('[layers_auto]\ncount = 1\nobjective = "initial_state"\nbudget_seconds = 600\n\n')
            skipping = True
            continue
        if skipping and line.startswith("["):
            skipping = False
        if not skipping:
            out.append(line)
    return "".join(out)


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    """The problem file of a case, its Problem, and its policy written by both front ends."""
    name = request.param
    source, edit, x0 = CASES[name]
    directory = tmp_path_factory.mktemp(name)
    with open(experiment(source)) as f:
        text = edit(f.read())
    path = str(directory / f"{name}.toml")
    with open(path, "w") as f:
        f.write(text)
    policy_path = str(directory / f"{name}.h5")
    cli_synth = json.loads(run_cli("synth", path, "-o", policy_path, "--threads", "2", "--json")[1])
    problem = mlsr.Problem.from_file(path)
    policy = mlsr.synthesize(problem, threads=2, output=policy_path)
    return {"name": name, "dir": directory, "path": path, "text": text, "x0": x0, "problem": problem,
            "policy": policy, "policy_path": policy_path, "cli_synth": cli_synth}


def cli(*args):
    return json.loads(run_cli(*args, "--json")[1])


def test_info(case):
    assert_same_report(case["problem"].info(), cli("info", case["path"]))


def test_quantify(case):
    assert_same_report(mlsr.quantify(case["problem"]), cli("quantify", case["path"]))


def test_synth(case):
    assert_same_report(case["policy"].report, case["cli_synth"])


def test_query(case):
    x0 = ",".join(repr(v) for v in case["x0"])
    assert_same_report(case["policy"].query(case["x0"]), cli("query", case["policy_path"], f"--x0={x0}"))


def test_verify(case):
    py = mlsr.verify(case["policy"], samples=100, seed=5, threads=2)
    assert py.pop("trajectories") is not None  # the Python-only part: the recorded runs
    assert_same_report(py, cli("verify", case["policy_path"], "--samples", "100", "--seed", "5", "--threads", "2"))


def test_tune(case):
    auto = str(case["dir"] / f"{case['name']}_auto.toml")
    with open(auto, "w") as f:
        f.write(layers_auto_text(case["text"]))
    tuned_path = str(case["dir"] / f"{case['name']}_tuned.toml")
    expected = cli("tune", auto, "-o", tuned_path, "--threads", "2")
    tuned, policy, evaluations = mlsr.tune(mlsr.Problem.from_file(auto), threads=2, output=tuned_path)
    assert_same_report(tuned.report, expected)
    assert policy.bound_at_initial_state == expected.get("bound_at_initial_state", policy.bound_at_initial_state)


def test_quantify_of_an_ellipsoid_reduction():
    # R_r as an ellipsoid (the reduction case above has a box), quantification only.
    path = experiment("benchmarks/bas4d_reduced.toml")
    assert_same_report(mlsr.quantify(mlsr.Problem.from_file(path)), cli("quantify", path))


def test_a_loaded_policy_and_a_plain_problem_have_no_report(case):
    assert mlsr.load_policy(case["policy_path"]).report is None
    assert case["problem"].report is None
