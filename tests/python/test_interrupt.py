"""Ctrl-C stops a long call cleanly: KeyboardInterrupt, and nothing half written."""

import os
import signal
import subprocess
import sys
import time

from conftest import experiment

SCRIPT = r"""
import sys, mlsr
problem = mlsr.Problem.from_file(sys.argv[1])
print("ready", flush=True)
try:
    mlsr.synthesize(problem, threads=1).save(sys.argv[2])
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(7)
"""


def test_ctrl_c_interrupts_a_synthesis(tmp_path):
    out = tmp_path / "policy.h5"
    # package_delivery_400 sweeps for over 10 s on one thread: the signal lands in the DP.
    p = subprocess.Popen([sys.executable, "-c", SCRIPT, experiment("package_delivery_400.toml"), str(out)],
                         stdout=subprocess.PIPE, text=True, env=os.environ.copy())
    assert p.stdout.readline().strip() == "ready"
    time.sleep(6.0)
    started = time.monotonic()
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate(timeout=120)
    assert p.returncode == 7, f"exit {p.returncode}, output {stdout!r}"
    assert "interrupted" in stdout
    assert time.monotonic() - started < 60
    assert not out.exists() and os.listdir(tmp_path) == []
