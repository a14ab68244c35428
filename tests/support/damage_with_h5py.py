#!/usr/bin/env python3
"""Writes the h5py part of the damaged-file corpus (tests/unit/test_damaged_files.cpp).

Usage: damage_with_h5py.py GOOD.policy.h5 GOOD.verify.h5 OUTDIR

OUTDIR/rewritten.{policy,verify}.h5: the good files copied dataset by dataset by
h5py, chunked and gzip-compressed, strings as h5py writes them by default (variable
length), with no mlsr seal (must be accepted). Every other file is one damage, named
as the test expects (the test seals those again: it checks the validation behind the
seal).
"""
import shutil
import sys

import h5py
import numpy as np


def rewrite(source, target):
    with h5py.File(source, "r") as src, h5py.File(target, "w") as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value.decode() if isinstance(value, bytes) else value

        def copy(name, obj):
            if not isinstance(obj, h5py.Dataset):
                return
            data = obj[()]
            if obj.dtype.kind in "OS":
                dst.create_dataset(name, data=obj.asstr()[()], dtype=h5py.string_dtype())
            elif obj.shape and obj.size > 0:
                dst.create_dataset(name, data=data, chunks=True, compression="gzip")
            else:
                dst.create_dataset(name, data=data)

        src.visititems(copy)


def damaged(good, outdir, name, change, suffix):
    path = f"{outdir}/{name}.{suffix}.h5"
    shutil.copyfile(good, path)
    with h5py.File(path, "r+") as f:
        change(f)


def replace(f, name, data, **kw):
    del f[name]
    f.create_dataset(name, data=data, **kw)


def main():
    policy, verify, outdir = sys.argv[1:4]
    rewrite(policy, f"{outdir}/rewritten.policy.h5")
    rewrite(verify, f"{outdir}/rewritten.verify.h5")

    def p(name, change):
        damaged(policy, outdir, name, change, "policy")

    def v(name, change):
        damaged(verify, outdir, name, change, "verify")

    p("delta_wrong_shape", lambda f: replace(f, "/layers/delta", np.zeros((3, 3))))
    p("cells_as_float", lambda f: replace(f, "/grid/cells", f["/grid/cells"][()].astype(np.float64)))

    def bound_nan(f):
        b = f["/result/initial_lower_bound"][()]
        b[3] = np.nan
        f["/result/initial_lower_bound"][...] = b

    p("bound_nan", bound_nan)
    p("ap_as_numbers", lambda f: replace(f, "/dfa/ap", np.array([1, 2], dtype=np.int32)))
    p("inside_as_bool", lambda f: replace(f, "/grid/inside", f["/grid/inside"][()].astype(bool)))
    p("missing_dfa", lambda f: f.__delitem__("/dfa"))

    def foreign(f):
        for key in list(f.keys()):
            del f[key]
        f.attrs["format"] = "something-else-2"
        f["/images/frame0"] = np.zeros((4, 4))

    p("foreign", foreign)
    p("value_wrong_rank", lambda f: replace(f, "/policy/value", f["/policy/value"][()].reshape(2, -1)))

    def input_overflow(f):
        a = f["/policy/input"][()].astype(np.int64)
        a.flat[0] = 2**32
        replace(f, "/policy/input", a)

    p("input_int64_overflow", input_overflow)

    def outcome(f):
        o = f["/trajectories/outcome"][()]
        o[0] = 99
        f["/trajectories/outcome"][...] = o

    v("outcome_out_of_range", outcome)
    v("ci_wrong_shape", lambda f: replace(f, "/initial_states/ci_high", f["/initial_states/ci_high"][()].reshape(-1, 1)))
    v("missing_exits", lambda f: f.__delitem__("/exits"))


if __name__ == "__main__":
    main()
