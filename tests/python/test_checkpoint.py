"""Checkpoints of `mlsr synth` (issue #36; docs/checkpoint.md): a run killed at a point of the DP
and rerun gives the uninterrupted run's policy file bit for bit (scripts/policy_diff.py, which
skips the timings); SIGTERM writes a checkpoint and exits 1 without a policy file; damaged or
foreign checkpoints are refused with exit 1.

The points are hit deterministically by the hidden MLSR_TEST_STOP_AT=PHASE:N[:TERM]
(synth/pipeline/checkpoint_stage.hpp): the process raises SIGKILL (SIGTERM) on itself.
"""

import os
import signal
import subprocess

import pytest

from conftest import BINARY, SOURCE, experiment

POLICY_DIFF = os.path.join(SOURCE, "scripts", "policy_diff.py")
PYTHON = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else "python3"


def problem_text(name="carpark2d", progress_slack=1e-4):
    """An experiment with the progress optimisation on, so that all the stages after the DP run
    too. carpark2d (40 × 40): value iteration with an extrapolation, a one-sweep interval check;
    carpark1d (the paper's car park): five policy steps and an eight-sweep interval check after
    the last of them (the 2-D problems small enough for a test take no policy steps)."""
    with open(experiment(name + ".toml")) as f:
        text = f.read()
    return text.replace("[synthesis]\n", f"[synthesis]\nprogress_slack = {progress_slack}\n", 1)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("checkpoint")
    problems, bases = {}, {}
    for name in ("carpark2d", "carpark1d"):
        problems[name] = d / f"{name}_progress.toml"
        problems[name].write_text(problem_text(name))
        bases[name] = d / f"{name}_base.h5"
        p = synth(problems[name], bases[name], threads=2)
        assert p.returncode == 0, p.stderr
    return d, problems, bases


def synth(problem, out, checkpoint=None, threads=2, stop=None, every="0"):
    args = [BINARY, "synth", str(problem), "-o", str(out), "--threads", str(threads)]
    if checkpoint is not None:
        args += ["--checkpoint", str(checkpoint), "--checkpoint-every", every]
    env = os.environ.copy()
    env.pop("MLSR_TEST_STOP_AT", None)
    if stop:
        env["MLSR_TEST_STOP_AT"] = stop
    return subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)


def same_policy(a, b):
    p = subprocess.run([PYTHON, POLICY_DIFF, str(a), str(b)], capture_output=True, text=True)
    return p.returncode == 0, p.stdout + p.stderr


def test_an_uninterrupted_checkpointing_run_is_the_plain_run(setup):
    d, problems, bases = setup
    problem, base = problems["carpark2d"], bases["carpark2d"]
    out, ck = d / "plain.h5", d / "ck_plain"
    p = synth(problem, out, checkpoint=ck)
    assert p.returncode == 0, p.stderr
    same, why = same_policy(base, out)
    assert same, why
    assert not ck.exists()  # removed once the result is written


# The stop points: early and later sweeps of value iteration, inside a policy step, inside
# the interval check, at the start of the progress optimisation. The kill is before the
# N-th sweep of that phase in the killed process.
STOPS = [("carpark2d", "value_iteration:2"), ("carpark2d", "value_iteration:9"), ("carpark2d", "upper_check:1"),
         ("carpark2d", "progress"), ("carpark1d", "value_iteration:12"), ("carpark1d", "policy_step:3"),
         ("carpark1d", "policy_step:60"), ("carpark1d", "upper_check:5"), ("carpark1d", "progress")]


@pytest.mark.parametrize("problem_name,stop", STOPS)
def test_a_killed_run_resumes_bit_for_bit(setup, problem_name, stop):
    d, problems, bases = setup
    problem, base = problems[problem_name], bases[problem_name]
    name = problem_name + "_" + stop.replace(":", "_")
    out, ck = d / f"{name}.h5", d / f"ck_{name}"
    p = synth(problem, out, checkpoint=ck, threads=2, stop=stop)
    assert p.returncode == -signal.SIGKILL, f"the stop point {stop} was not reached: {p.returncode} {p.stderr}"
    assert not out.exists()
    assert (ck / "dp_state.h5").exists()
    # Resumed with another thread count: the values never depend on it.
    p = synth(problem, out, checkpoint=ck, threads=1)
    assert p.returncode == 0, p.stderr
    assert "resuming from sweep" in p.stderr
    same, why = same_policy(base, out)
    assert same, f"{stop}: {why}"
    assert not ck.exists()


def test_sigterm_writes_a_checkpoint_and_the_rerun_resumes(setup):
    d, problems, bases = setup
    problem, base = problems["carpark2d"], bases["carpark2d"]
    out, ck = d / "term.h5", d / "ck_term"
    # A long interval: the checkpoint is the one the stop writes, not a periodic one.
    p = synth(problem, out, checkpoint=ck, stop="value_iteration:6:TERM", every="3600")
    assert p.returncode == 1, p.stderr
    assert "run the same command again to resume" in p.stderr
    assert not out.exists()
    assert os.listdir(ck) == ["dp_state.h5"]  # no temporary file left
    p = synth(problem, out, checkpoint=ck)
    assert p.returncode == 0, p.stderr
    assert "resuming from sweep" in p.stderr
    resumed_at = int(p.stderr.split("resuming from sweep ")[1].split()[0])
    assert resumed_at >= 5
    same, why = same_policy(base, out)
    assert same, why


@pytest.fixture()
def stopped_checkpoint(setup, tmp_path):
    problem = setup[1]["carpark2d"]
    ck = tmp_path / "ck"
    p = synth(problem, tmp_path / "x.h5", checkpoint=ck, stop="value_iteration:4:TERM", every="3600")
    assert p.returncode == 1, p.stderr
    return problem, ck, ck / "dp_state.h5"


def refused(problem, ck, out, expect):
    before = (ck / "dp_state.h5").read_bytes()
    p = synth(problem, out, checkpoint=ck)
    assert p.returncode == 1, p.stderr
    assert expect in p.stderr, p.stderr
    assert not out.exists()
    assert (ck / "dp_state.h5").read_bytes() == before  # left alone, not replaced by a fresh start


def test_overwritten_bytes_are_refused(stopped_checkpoint, tmp_path):
    problem, ck, f = stopped_checkpoint
    data = bytearray(f.read_bytes())
    for k in (600, len(data) // 2, len(data) - 10):
        data[k] ^= 0xFF
    f.write_bytes(bytes(data))
    refused(problem, ck, tmp_path / "out.h5", "damaged")


def test_a_truncated_checkpoint_is_refused(stopped_checkpoint, tmp_path):
    problem, ck, f = stopped_checkpoint
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 3])
    refused(problem, ck, tmp_path / "out.h5", "damaged")


def test_a_checkpoint_of_another_problem_is_refused(stopped_checkpoint, tmp_path):
    _, ck, _ = stopped_checkpoint
    other = tmp_path / "other.toml"
    other.write_text(problem_text("carpark2d", progress_slack=2e-4))
    refused(other, ck, tmp_path / "out.h5", "another problem")


def test_an_unsealed_checkpoint_is_refused(stopped_checkpoint, tmp_path):
    problem, ck, f = stopped_checkpoint
    f.write_bytes(f.read_bytes()[512:])  # the HDF5 file without its seal (user block)
    p = synth(problem, tmp_path / "out.h5", checkpoint=ck)
    assert p.returncode == 1, p.stderr
    assert "checkpoint" in p.stderr and not (tmp_path / "out.h5").exists()


PYTHON_SYNTH = r"""
import sys, mlsr
problem = mlsr.Problem.from_file(sys.argv[1])
mlsr.synthesize(problem, threads=int(sys.argv[4]), output=sys.argv[2], checkpoint=sys.argv[3], checkpoint_every=0)
"""


def test_python_synthesize_takes_the_same_checkpoints(setup):
    import sys
    d, problems, bases = setup
    problem, base = problems["carpark1d"], bases["carpark1d"]
    out, ck = d / "python.h5", d / "ck_python"
    env = os.environ.copy()
    env["MLSR_TEST_STOP_AT"] = "policy_step:20"
    args = [sys.executable, "-c", PYTHON_SYNTH, str(problem), str(out), str(ck)]
    p = subprocess.run(args + ["2"], capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert (ck / "dp_state.h5").exists() and not out.exists()
    env.pop("MLSR_TEST_STOP_AT")
    p = subprocess.run(args + ["1"], capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr
    assert "resuming from sweep" in p.stderr
    same, why = same_policy(base, out)
    assert same, why
    assert not ck.exists()


def test_mlsr_run_checkpoints_each_problem_in_its_folder(setup, tmp_path):
    import shutil
    if not shutil.which("gnuplot") and not os.environ.get("MLSR_GNUPLOT"):
        pytest.skip("mlsr run needs gnuplot")
    _, problems, bases = setup
    out, ck = tmp_path / "run", tmp_path / "ck"
    args = [BINARY, "run", str(problems["carpark1d"]), "-o", str(out), "--no-verify", "--no-sweep", "--no-svg",
            "--checkpoint", str(ck), "--checkpoint-every", "0"]
    env = os.environ.copy()
    env["MLSR_TEST_STOP_AT"] = "policy_step:20"
    p = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert (ck / "carpark1d" / "dp_state.h5").exists()
    env.pop("MLSR_TEST_STOP_AT")
    p = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr
    assert "resuming from sweep" in p.stderr
    same, why = same_policy(bases["carpark1d"], out / "carpark1d.policy.h5")
    assert same, why
    assert not ck.exists()


def test_checkpoints_under_mpirun_are_removed_after_the_policy_file(setup, tmp_path):
    """Each rank writes its part (tests/mpi/test_distributed_checkpoint.cpp kills and resumes);
    an uninterrupted run leaves the policy file and no checkpoint folder."""
    import shutil
    mpirun = shutil.which("mpirun")
    if not mpirun:
        pytest.skip("no mpirun")
    problem = setup[1]["carpark1d"]
    out, ck = tmp_path / "mpi.h5", tmp_path / "ck"
    env = dict(os.environ, OMPI_MCA_btl_vader_single_copy_mechanism="none", OMP_NUM_THREADS="1")
    p = subprocess.run([mpirun, "--allow-run-as-root", "--oversubscribe", "-np", "2", BINARY, "synth", str(problem),
                        "-o", str(out), "--checkpoint", str(ck), "--checkpoint-every", "0"],
                       capture_output=True, text=True, timeout=300, env=env)
    if "distributed over 2 processes" not in p.stderr:
        pytest.skip("this mlsr is built without MPI")
    assert p.returncode == 0, p.stderr
    assert "checkpoint of sweep" in p.stderr
    assert out.exists() and not ck.exists()
