"""A closed loop written in plain numpy with mlsr.Controller: SySCoRe's 2-D car park, the real
system simulated by the user, the controller told only the measured states. Prints the
measured satisfaction over 2,000 runs next to the guarantee (it must not be below it).

    PYTHONPATH=build/python /usr/bin/python3 experiments/python/closed_loop.py
"""

import os
import sys

import numpy as np

import mlsr

HERE = os.path.dirname(os.path.abspath(__file__))


def main(runs=2000, seed=2026):
    problem = mlsr.Problem.from_file(os.path.join(HERE, "..", "benchmarks", "syscore_carpark2d.toml"))
    policy = mlsr.synthesize(problem)
    x0 = np.array(problem.initial_state)
    bound = policy.query(x0)["lower_bound"]
    m = policy.model  # state frame, w ~ N(0, I)
    rng = np.random.default_rng(seed)
    controller = mlsr.Controller(policy, x0, seed=seed)
    successes, steps = 0, []
    for _ in range(runs):
        controller.reset(x0)
        x, k = x0.copy(), 0
        while controller.status == "running" and k < 1000:
            u = controller.input()
            x = m["A"] @ x + m["B"] @ u + m["offset"] + m["Bw"] @ rng.standard_normal(m["Bw"].shape[1])
            controller.observe(x)  # the controller recovers the noise from the measured state
            k += 1
        if controller.status == "accepted":
            successes += 1
            steps.append(k)
    rate = successes / runs
    se = np.sqrt(rate * (1 - rate) / runs)
    print(f"guaranteed {bound:.4f}; measured {rate:.4f} ± {2.58 * se:.4f} (99 %) over {runs} runs; "
          f"mean steps to satisfaction {np.mean(steps):.1f}")
    return 0 if rate + 2.58 * se >= bound else 2


if __name__ == "__main__":
    sys.exit(main())
