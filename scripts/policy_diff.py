#!/usr/bin/env python3
"""Whether two mlsr HDF5 files (policy, reduction or verify files) hold the same results, bit for bit.

Compares every dataset and attribute of A and B, to the byte (NaN equal to NaN of the same bits),
except what measures the run rather than the result: datasets or attributes whose name says
seconds, time or timing, the version and commit of the binary, and the seal (its hash covers
the timings). Used to show that a change of structure leaves every policy file as it was
(issue #33): run the old and the new binary on the same problems and compare the outputs.

Usage: policy_diff.py A.h5 B.h5            one pair
       policy_diff.py DIR_A DIR_B          every *.h5 of DIR_A against the same name in DIR_B
Prints one line per file (`same` or the first differences); exit 0 when all are the same, 1 when
any differs or is missing, 2 on bad arguments.
"""

import os
import re
import sys

import h5py
import numpy as np

# Names that measure the run, not its result.
SKIP = re.compile(r"(^|_)(seconds|time|timing|timings|mlsr_version|commit|seal|sealed)($|_)", re.I)


def skipped(name):
    return any(SKIP.search(part) for part in name.split("/"))


def same_values(a, b):
    """Equal to the byte (so NaN equals a NaN of the same bits, and -0.0 differs from 0.0)."""
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def items(f):
    found = {}

    def visit(name, obj):
        if skipped(name):
            return
        if isinstance(obj, h5py.Dataset):
            found["dataset " + name] = obj[()]
        for key, value in obj.attrs.items():
            if not skipped(key):
                found[f"attribute {name}@{key}"] = value

    for key, value in f.attrs.items():
        if not skipped(key):
            found[f"attribute /@{key}"] = value
    f.visititems(visit)
    return found


def compare(path_a, path_b):
    with h5py.File(path_a, "r") as fa, h5py.File(path_b, "r") as fb:
        a, b = items(fa), items(fb)
    differences = [f"only in A: {k}" for k in sorted(a.keys() - b.keys())]
    differences += [f"only in B: {k}" for k in sorted(b.keys() - a.keys())]
    for key in sorted(a.keys() & b.keys()):
        va, vb = np.asarray(a[key]), np.asarray(b[key])
        if not same_values(va, vb):
            differences.append(f"differs: {key}")
    return differences


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip().split("\n\n")[-2], file=sys.stderr)
        return 2
    a, b = argv[1], argv[2]
    if os.path.isdir(a) and os.path.isdir(b):
        pairs = [(os.path.join(a, n), os.path.join(b, n)) for n in sorted(os.listdir(a)) if n.endswith(".h5")]
    elif os.path.isfile(a) and os.path.isfile(b):
        pairs = [(a, b)]
    else:
        print(f"policy_diff.py: give two files or two folders (got {a!r}, {b!r})", file=sys.stderr)
        return 2
    status = 0
    for pa, pb in pairs:
        name = os.path.basename(pa)
        if not os.path.isfile(pb):
            print(f"{name}: missing in {b}")
            status = 1
            continue
        differences = compare(pa, pb)
        if differences:
            status = 1
            print(f"{name}: {len(differences)} difference(s): " + "; ".join(differences[:5]))
        else:
            print(f"{name}: same")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))
