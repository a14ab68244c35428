"""The paper's car park from Python: the four variants of `mlsr run` (scripts/carpark.sh),
their bounds at x0 = -8 and a verification of each, with the same numbers as the command line.

    PYTHONPATH=build/python /usr/bin/python3 experiments/python/carpark_study.py
"""

import os
import sys

import mlsr

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = ["carpark1d_layer1", "carpark1d_layer2", "carpark1d_fixed", "carpark1d"]


def main():
    print(f"mlsr {mlsr.__version__}")
    ok = True
    for name in VARIANTS:
        problem = mlsr.Problem.from_file(os.path.join(HERE, "..", name + ".toml"))
        policy = mlsr.synthesize(problem)
        check = mlsr.verify(policy, samples=1000, initial_states=[list(problem.initial_state)])
        print(f"{name:18s} layers {policy.num_layers}  bound at x0 = -8: {policy.bound_at_initial_state:.6f}  "
              f"measured {check['empirical'][0]:.3f} [{check['ci_low'][0]:.3f}, {check['ci_high'][0]:.3f}]  "
              f"{'PASS' if check['pass'] else 'FAIL'}")
        ok = ok and check["pass"]
    return 0 if ok else 2


if __name__ == "__main__":
    sys.exit(main())
