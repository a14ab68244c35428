"""mlsr.Problem: the same validation as the command line, from a file, TOML text or a dict."""

import tomllib

import numpy as np
import pytest

import mlsr
from conftest import experiment, run_cli


def test_from_file_toml_and_dict_give_the_same_problem(carpark1d):
    text = open(experiment("carpark1d.toml")).read()
    from_text = mlsr.Problem.from_toml(text)
    from_dict = mlsr.Problem.from_dict(tomllib.loads(text))
    for p in (from_text, from_dict):
        assert p.formula == carpark1d.formula
        assert p.epsilon == carpark1d.epsilon
        assert p.state_dimension == 1 and p.input_dimension == 1
    # The dict's TOML round trip changes nothing the synthesis sees: same policy bit for bit.
    a = mlsr.synthesize(from_dict, threads=1)
    b = mlsr.synthesize(carpark1d, threads=1)
    assert np.array_equal(a.value, b.value) and np.array_equal(a.input, b.input)


def test_from_dict_accepts_numpy_arrays():
    d = tomllib.loads(open(experiment("carpark1d.toml")).read())
    d["model"]["A"] = np.array([[0.9]])
    d["state_space"]["cells"] = np.array([200], dtype=np.int64)
    p = mlsr.Problem.from_dict(d)
    assert p.name == "carpark1d"


def test_info_reports_the_sizes(carpark1d):
    info = carpark1d.info()
    assert info["num_cells"] == 200 and info["num_inputs"] == 7 and info["num_layers"] == 2
    assert info["abstraction_method"] in ("exact", "separable", "snapped")


def bad_copy(tmp_path, change):
    d = tomllib.loads(open(experiment("carpark1d.toml")).read())
    change(d)
    return d


def test_an_unknown_key_is_the_command_lines_message(tmp_path):
    text = open(experiment("carpark1d.toml")).read().replace("[model]", "[model]\nAA = [[1.0]]", 1)
    path = tmp_path / "typo.toml"
    path.write_text(text)
    with pytest.raises(mlsr.InputError) as e:
        mlsr.Problem.from_file(str(path))
    code, _, stderr = run_cli("info", str(path), check=False)
    assert code == 1
    assert str(e.value) in stderr  # the CLI prints "mlsr: <the same message>"
    assert "AA" in str(e.value)


def test_a_wrong_numpy_shape_names_the_key():
    d = tomllib.loads(open(experiment("carpark1d.toml")).read())
    d["model"]["A"] = np.eye(2)
    with pytest.raises(mlsr.InputError, match="A"):
        mlsr.Problem.from_dict(d)


@pytest.mark.parametrize("bad", [
    lambda d: d["model"].__setitem__("A", {1, 2}),          # a set: no TOML type
    lambda d: d["model"].__setitem__("A", object()),
    lambda d: d.__setitem__(3, "x"),                        # a key that is not a string
])
def test_a_malformed_dict_is_an_input_error(bad):
    d = tomllib.loads(open(experiment("carpark1d.toml")).read())
    bad(d)
    with pytest.raises(mlsr.InputError):
        mlsr.Problem.from_dict(d)


def test_not_a_dict_is_an_input_error():
    with pytest.raises(mlsr.InputError, match="dict"):
        mlsr.Problem.from_dict([1, 2, 3])


def test_input_error_is_a_value_error():
    assert issubclass(mlsr.InputError, ValueError)


def test_quantify_of_a_reduction_is_the_command_lines(tmp_path):
    """mlsr.quantify accepts [reduction] problems (the library's quantify_and_compose) and
    reports what `mlsr quantify --json` reports: R_r, its shape, and the composed numbers."""
    from conftest import cli_json
    for shape in ("ellipsoid", "box"):
        text = open(experiment("benchmarks/bas4d_reduced.toml")).read()
        text = text.replace("truncation = 1e-4", f'truncation = 1e-4\nshape = "{shape}"')
        path = tmp_path / f"b4r_{shape}.toml"
        path.write_text(text)
        q = mlsr.quantify(mlsr.Problem.from_file(str(path)))
        cli = cli_json("quantify", str(path))
        r = q["reduction"]
        assert r["shape"] == shape == cli["reduction"]["shape"]
        assert r["epsilon"] == pytest.approx(cli["reduction"]["epsilon"], rel=1e-12)
        assert r["delta"] == cli["reduction"]["delta"]
        composed = np.asarray(r["composed_delta"])
        assert composed == pytest.approx(np.minimum(1.0, np.asarray(q["delta"]) + r["delta"]), abs=1e-15)
        if shape == "box":
            assert len(r["box"]) == 4 and r["composed_output"][0] == pytest.approx(
                cli["reduction"]["composed_output"][0], rel=1e-12)
        else:
            assert r["composed_output"][0] == pytest.approx(0.02 + r["epsilon"], rel=1e-12)
