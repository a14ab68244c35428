"""Two Python threads synthesising two problems at once (issue #36, a thread-safe library).

The thread count of a call travels down in its options to every OpenMP region
(common/core/thread_count.hpp; nothing sets OpenMP's own count), and a synthesis releases the
GIL, so two calls with threads = 1 and 2 really run at the same time. Each result must be bit
for bit its sequential run's (values, inputs and layers compared as bytes), and each report
must name its own thread count. Both problems have more cells than the DP's parallel
threshold (512), so the threaded kernels run.
"""

import threading
import time

import numpy as np

import mlsr
from conftest import experiment


def arrays(policy):
    return {k: np.ascontiguousarray(getattr(policy, k)).tobytes() for k in ("value", "input", "next_layer")}


def run_at_once(jobs):
    """jobs: name → (problem, threads); returns name → (arrays, reported threads, start, end)."""
    results, errors = {}, []

    def run(name, problem, threads):
        try:
            start = time.monotonic()
            policy = mlsr.synthesize(problem, threads=threads)
            results[name] = (arrays(policy), policy.report["threads"], start, time.monotonic())
        except BaseException as e:  # re-raised in the main thread
            errors.append(e)

    workers = [threading.Thread(target=run, args=(name, p, t)) for name, (p, t) in jobs.items()]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    if errors:
        raise errors[0]
    return results


def test_two_threads_at_once_equal_their_sequential_runs():
    problems = {"carpark2d": mlsr.Problem.from_file(experiment("carpark2d.toml")),
                "package_delivery": mlsr.Problem.from_file(experiment("package_delivery.toml"))}
    sequential = {name: arrays(mlsr.synthesize(p, threads=1)) for name, p in problems.items()}
    # Both assignments of the counts: the results are also independent of the thread count.
    for counts in ({"carpark2d": 1, "package_delivery": 2}, {"carpark2d": 2, "package_delivery": 1}):
        results = run_at_once({name: (problems[name], counts[name]) for name in problems})
        for name, (got, threads, _, _) in results.items():
            assert threads == counts[name], f"{name}: report says {threads} threads, asked {counts[name]}"
            for key in got:
                assert got[key] == sequential[name][key], f"{name} with {counts[name]} threads: {key} differs"
        # They ran at the same time (the GIL is released during the synthesis).
        (_, _, s1, e1), (_, _, s2, e2) = results.values()
        assert max(s1, s2) < min(e1, e2)
