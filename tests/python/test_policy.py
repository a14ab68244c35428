"""mlsr.synthesize, Policy, load_policy and query: the command line's results bit for bit."""

import os

import numpy as np
import pytest

import mlsr
from conftest import cli_json, experiment, run_cli


@pytest.mark.parametrize("name", ["carpark1d.toml", "carpark2d.toml"])
def test_synthesis_equals_the_command_line_bit_for_bit(tmp_path, name):
    out = str(tmp_path / "cli.h5")
    run_cli("synth", experiment(name), "-o", out, "--threads", "2")
    cli = mlsr.load_policy(out)
    py = mlsr.synthesize(mlsr.Problem.from_file(experiment(name)), threads=2)
    for array in ("value", "input", "next_layer", "initial_lower_bound", "centers", "inputs"):
        assert np.array_equal(getattr(py, array), getattr(cli, array)), array
    assert np.array_equal(py.delta, cli.delta)
    assert py.iterations == cli.iterations and py.converged == cli.converged
    if py.initial_state is not None:
        assert py.bound_at_initial_state == cli.bound_at_initial_state


def test_arrays_are_read_only_views_without_copies(carpark1d_policy):
    p = carpark1d_policy
    v = p.value
    assert v.shape == (p.num_layers, p.num_dfa_states, p.num_cells)
    assert not v.flags.writeable
    assert np.shares_memory(v, p.value)  # two reads view the same storage
    with pytest.raises(ValueError):
        v[0, 0, 0] = 1.0
    del p  # the view keeps the policy alive
    assert np.isfinite(v).all()


def test_save_and_load_round_trip(tmp_path, carpark1d_policy):
    path = str(tmp_path / "p.h5")
    carpark1d_policy.save(path)
    q = mlsr.load_policy(path)
    assert np.array_equal(q.value, carpark1d_policy.value)
    assert not [f for f in os.listdir(tmp_path) if f != "p.h5"]  # no temporary file left


def test_query_equals_mlsr_query(tmp_path, carpark1d_policy):
    path = str(tmp_path / "p.h5")
    carpark1d_policy.save(path)
    for x0 in (-8.0, 0.3, 5.5, 12.0):
        cli = cli_json("query", path, "--x0", str(x0))
        py = carpark1d_policy.query([x0])
        assert py["lower_bound"] == cli["lower_bound"]
        assert py["horizon"] == cli["horizon"] == 1000 and py["horizon_bound"] == cli["horizon_bound"]
        assert py["horizon_bound"] <= py["lower_bound"]
        assert py["cell"] == cli["cell"] and py["layer"] == cli["layer"] and py["dfa_state"] == cli["dfa_state"]


def test_query_of_a_wrong_dimension_is_an_input_error(carpark1d_policy):
    with pytest.raises(mlsr.InputError, match="expected 1"):
        carpark1d_policy.query([1.0, 2.0])


def test_bound_at_x0_equals_mlsr_synth_json(tmp_path, carpark1d_policy):
    cli = cli_json("synth", experiment("carpark1d.toml"), "-o", str(tmp_path / "p.h5"))
    assert carpark1d_policy.bound_at_initial_state == cli["bound_at_initial_state"]
    assert carpark1d_policy.horizon_bound_at_initial_state == cli["horizon_bound_at_initial_state"]
    assert carpark1d_policy.horizon == cli["horizon"] == 1000
    assert np.array_equal(carpark1d_policy.initial_horizon_bound, mlsr.load_policy(str(tmp_path / "p.h5")).initial_horizon_bound)
    # The paper's claim (Fig. 4): bi-layered with optimised switching is at least layer 2 alone.
    layer2 = mlsr.synthesize(mlsr.Problem.from_file(experiment("carpark1d_layer2.toml")), threads=2)
    assert 0.0 < layer2.bound_at_initial_state <= carpark1d_policy.bound_at_initial_state


def test_quantify_equals_mlsr_quantify(carpark1d):
    cli = cli_json("quantify", experiment("carpark1d.toml"))
    py = mlsr.quantify(carpark1d)
    assert np.array_equal(np.array(cli["delta"]), py["delta"])
    assert np.array_equal(np.array(cli["D"]), py["D"])


def test_verify_passes_and_is_the_command_lines(tmp_path, carpark1d_policy):
    path = str(tmp_path / "p.h5")
    carpark1d_policy.save(path)
    cli = cli_json("verify", path, "--samples", "200", "--seed", "3")
    py = mlsr.verify(carpark1d_policy, samples=200, seed=3)
    assert py["pass"] == cli["pass"] and py["pass"]
    assert py["empirical"] == cli["empirical"]
    assert py["checked_horizon"] == cli["checked_horizon"] == 1000
    assert py["checked_bound"] == cli["checked_bound"]
    assert py["horizon_bound"] == cli["horizon_bound"]


def test_a_damaged_or_foreign_policy_file_is_an_input_error(tmp_path, carpark1d_policy):
    good = tmp_path / "good.h5"
    carpark1d_policy.save(str(good))
    data = good.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(data[: len(data) // 2])
    text = tmp_path / "text.h5"
    text.write_text("not an HDF5 file\n")
    for path in (truncated, text, tmp_path / "missing.h5"):
        with pytest.raises(mlsr.InputError):
            mlsr.load_policy(str(path))


def test_a_non_mlsr_hdf5_file_is_an_input_error(tmp_path):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(mlsr.InputError):
        mlsr.load_policy(str(path))
