#!/usr/bin/env python3
"""Collects the outputs of experiments/benchmarks.sh into results.md, results.json and the
data + gnuplot script of the bound-vs-measured figure. Standard library only.

Usage: benchmarks_table.py OUT_DIR NAME...  (reads OUT_DIR/NAME.{info,synth,verify}.json,
NAME.time, NAME.*.rc and experiments/benchmarks/NAME.toml)."""
import json
import math
import os
import sys
import tomllib

ARCH19 = ("A. Abate et al., ARCH-COMP19 Category Report: Stochastic Modelling, "
          "EPiC Series in Computing 61, pp. 62-102 (2019)")
ARCH20 = ("A. Abate et al., ARCH-COMP20 Category Report: Stochastic Models, "
          "EPiC Series in Computing 74, pp. 76-106 (2020)")
SYSCORE = "SySCoRe-software, Tutorials/"

# Where each problem comes from and the anchor tool's published figure. "not checked" marks
# a figure we could not read in the source ourselves (see docs/benchmarks-field.md).
META = {
    "bas4d": dict(
        source="ARCH-COMP19 CS1 (BAS 4-D)",
        anchor="StocHy (IMDP) ≥ 0.99 in 0.43 s; SReachTools ≥ 0.8 in 0.86 s (as quoted in issue 12; table not checked)",
        citation=ARCH19),
    "bas7d": dict(
        source="ARCH-COMP19 CS2 (BAS 7-D)",
        anchor="not checked",
        citation=ARCH19),
    "bas4d_reduced": dict(
        source="ARCH-COMP19 CS1 (BAS 4-D), reduced to the two rooms (SPEC §12)",
        anchor="SySCoRe (reduction) ε ≈ 0.1 + 0.022 on 2000² cells, ~50 s (as quoted in issue 13; not checked)",
        citation=ARCH19 + "; anchor: " + SYSCORE + "BAS"),
    "bas7d_reduced": dict(
        source="ARCH-COMP19 CS2 (BAS 7-D), reduced to the room (SPEC §12)",
        anchor="SySCoRe (reduction to 2-D) ε ≈ 0.24 + 0.11 on 3000² cells, ~120 s (as quoted in issue 13; not checked)",
        citation=ARCH19 + "; anchor: " + SYSCORE + "BAS"),
    "integrator_chain_2": dict(
        source="ARCH-COMP20 integrator chain, n = 2",
        anchor="not checked",
        citation=ARCH20),
    "integrator_chain_3": dict(
        source="ARCH-COMP20 integrator chain, n = 3",
        anchor="not checked",
        citation=ARCH20),
    "syscore_carpark2d": dict(
        source="SySCoRe tutorial CarPark2D (ε = 1.005)",
        anchor="no bound published in the tutorial; its header: runtime ≈ 10 s (MATLAB)",
        citation=SYSCORE + "CarPark2D_RunningExample.m"),
    "syscore_carpark2d_bilayer": dict(
        source="SySCoRe tutorial CarPark2D, two layers",
        anchor="(single layer above)",
        citation=SYSCORE + "CarPark2D_RunningExample.m"),
    "syscore_package_delivery": dict(
        source="SySCoRe tutorial PackageDelivery (ε = 0.075)",
        anchor="no bound published in the tutorial; its header: runtime ≈ 10 s (MATLAB)",
        citation=SYSCORE + "PackageDelivery.m"),
    "syscore_package_delivery_bilayer": dict(
        source="SySCoRe tutorial PackageDelivery, two layers",
        anchor="(single layer above)",
        citation=SYSCORE + "PackageDelivery.m"),
}


def load_json(path):
    try:
        with open(path) as f:
            text = f.read()
        return json.loads(text) if text.strip() else None
    except (OSError, json.JSONDecodeError):
        return None


def read_text(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError:
        return ""


def last_error_line(path):
    text = read_text(path)
    lines = [l for l in text.splitlines() if l.startswith("mlsr:")]
    if lines:
        return lines[-1][len("mlsr: "):]
    rest = text.strip().splitlines()
    return rest[-1] if rest else "no message"


def fmt(x, digits=4):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:.{digits}f}"


def collect(out, name):
    toml_path = f"experiments/benchmarks/{name}.toml"
    with open(toml_path, "rb") as f:
        problem = tomllib.load(f)
    meta = META.get(name, dict(source="?", anchor="—", citation="—"))
    row = dict(problem=name, file=toml_path, source=meta["source"], anchor=meta["anchor"],
               citation=meta["citation"], n=len(problem["model"]["A"]),
               epsilon=[l["epsilon"] for l in problem["layers"]],
               x0=problem.get("synthesis", {}).get("initial_state"))
    info = load_json(f"{out}/{name}.info.json")
    synth = load_json(f"{out}/{name}.synth.json")
    verify = load_json(f"{out}/{name}.verify.json")
    if info:
        row.update(cells=info["num_cells"], inputs=info["num_inputs"], dfa_states=info["num_dfa_states"])
    if not synth:
        row["status"] = "not run"
        row["reason"] = last_error_line(f"{out}/{name}.synth.err")
        if not info:
            row["info_reason"] = last_error_line(f"{out}/{name}.info.err")
        row["verdict"] = "cannot run: " + row["reason"]
        return row, []
    wall, kib = read_text(f"{out}/{name}.time").split()[:2]
    row.update(status="ran", cells=synth["num_cells"], inputs=synth["num_inputs"],
               dfa_states=synth["num_dfa_states"], method=synth["abstraction_method"],
               method_reason=synth["abstraction_choice"], delta=synth["delta"],
               bound_at_x0=synth.get("bound_at_initial_state"),
               max_bound=synth["max_initial_lower_bound"], mean_bound=synth.get("mean_initial_lower_bound"),
               synthesis_seconds=float(wall), synthesis_seconds_internal=synth["seconds"],
               peak_memory_mib=int(kib) / 1024.0, threads=synth["threads"],
               iterations=synth["iterations"], converged=synth["converged"],
               reduction=synth.get("reduction"))
    points = []
    if verify:
        x0 = row["x0"]
        k0 = 0
        if x0 is not None:
            best = min(range(len(verify["initial_states"])),
                       key=lambda k: max(abs(a - b) for a, b in zip(verify["initial_states"][k], x0)))
            k0 = best
        row.update(measured_at_x0=verify["empirical"][k0], measured_ci=[verify["ci_low"][k0], verify["ci_high"][k0]],
                   verified_bound_at_x0=verify["lower_bound"][k0], samples=verify["samples"],
                   verified_states=len(verify["initial_states"]), verify_pass=verify["pass"],
                   exit_rate=verify["exit_rate"])
        row["verdict"] = "PASS" if verify["pass"] else "FAIL (a bound above its confidence limit)"
        for k in range(len(verify["initial_states"])):
            points.append((verify["lower_bound"][k], verify["empirical"][k], verify["ci_low"][k],
                           verify["ci_high"][k]))
    else:
        row["verdict"] = "not verified"
    return row, points


def layers_text(row):
    eps = ", ".join(f"{e:g}" for e in row["epsilon"])
    if "delta" not in row:
        return f"ε = {eps}"
    d = row["delta"]
    deltas = "; ".join(" ".join(f"{v:.3g}" for v in r) for r in d)
    text = f"{len(row['epsilon'])}: ε = ({eps}), δ = [{deltas}]"
    if row.get("reduction"):  # SPEC §12: δ above is the composed δ_ij + δ_r
        r = row["reduction"]
        text += (f"; reduced {r['full_dimension']}-D → {r['reduced_dimension']}-D: "
                 f"ε_r = {r['epsilon']:.3g}, δ_r = {r['delta']:.3g} (composed: ε_r + ε_i, δ_ij + δ_r)")
    return text


def markdown(rows, machine):
    head = ["problem", "source", "n", "cells", "inputs", "DFA states", "layers (ε, δ)", "method",
            "bound at x0", "max / mean bound", "measured at x0 [99% CI]", "synthesis", "peak memory",
            "verdict", "anchor (published)"]
    lines = [f"Measured on {machine}.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if r.get("status") != "ran":
            cells = [r["problem"], r["source"], str(r["n"]), str(r.get("cells", "—")), str(r.get("inputs", "—")),
                     str(r.get("dfa_states", "—")), layers_text(r), "—", "—", "—", "—", "—", "—",
                     "cannot run: " + r["reason"].replace("|", "\\|"), f"{r['anchor']} [{r['citation']}]"]
        else:
            measured = "—"
            if "measured_at_x0" in r:
                lo, hi = r["measured_ci"]
                measured = f"{fmt(r['measured_at_x0'])} [{fmt(lo)}, {fmt(hi)}] ({r['samples']} runs)"
            cells = [r["problem"], r["source"], str(r["n"]), f"{r['cells']:,}", str(r["inputs"]), str(r["dfa_states"]),
                     layers_text(r), r["method"], fmt(r["bound_at_x0"]),
                     f"{fmt(r['max_bound'])} / {fmt(r['mean_bound'])}", measured,
                     f"{r['synthesis_seconds']:.1f} s ({r['threads']} threads)", f"{r['peak_memory_mib']:.0f} MiB",
                     r["verdict"], f"{r['anchor']} [{r['citation']}]"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Bounds are mlsr's guaranteed lower bounds (SPEC §6); \"measured\" is the Monte-Carlo",
              "frequency of the controlled real system from x0 (coupled M̂‖M, SPEC §8), with its",
              "Clopper–Pearson interval; PASS means no verified bound lies above its upper confidence",
              "limit (Bonferroni over the initial states) and no exit rate significantly above its δ.",
              "Synthesis time is wall-clock of `mlsr synth` (from /usr/bin/time, with its peak RSS)."]
    return "\n".join(lines) + "\n"


def figure(out, rows, series):
    with open(f"{out}/bound_vs_measured.dat", "w") as f:
        f.write("# bound_vs_measured: every verified initial state of every benchmark\n")
        f.write("# one block per benchmark (gnuplot index = order below)\n")
        f.write("# bound empirical ci_low ci_high\n")
        for name, points in [(n, p) for n, p in series if p]:  # gnuplot indexes non-empty blocks
            f.write(f"# {name}\n")
            for p in points:
                f.write(" ".join(f"{v:.10g}" for v in p) + "\n")
            f.write("\n\n")
    plots = ["x with lines lc rgb '#888888' dt 2 title 'measured = bound'"]
    for k, (name, points) in enumerate([(n, p) for n, p in series if p]):
        if points:
            plots.append(f"'bound_vs_measured.dat' index {k} using 1:2:3:4 with yerrorbars pt 7 ps 1.2 "
                         f"title '{name.replace('_', ' ')}'")
    common = ("set xlabel 'guaranteed lower bound'\nset ylabel 'measured satisfaction (99% Clopper–Pearson)'\n"
              "set xrange [-0.02:1.02]\nset yrange [-0.02:1.02]\nset key right bottom\nset grid\nset size square\n"
              "set title 'Field benchmarks: bound vs measured (above the dashed line = sound)'\n"
              "plot " + ", \\\n     ".join(plots) + "\n")
    with open(f"{out}/bound_vs_measured.gp", "w") as f:
        f.write("# Draws bound_vs_measured.png and .svg from bound_vs_measured.dat (run in this directory).\n")
        f.write("set terminal pngcairo size 900,900 font ',11'\nset output 'bound_vs_measured.png'\n" + common)
        f.write("set terminal svg size 900,900 font 'sans,11'\nset output 'bound_vs_measured.svg'\nreplot\n")


def main():
    out, names = sys.argv[1], sys.argv[2:]
    machine = read_text(f"{out}/machine.txt").strip()
    rows, series = [], []
    for name in names:
        row, points = collect(out, name)
        rows.append(row)
        series.append((name, points))
    with open(f"{out}/results.json", "w") as f:
        json.dump(dict(machine=machine, benchmarks=rows), f, indent=2)
    with open(f"{out}/results.md", "w") as f:
        f.write("# Field benchmarks: measured results\n\n" + markdown(rows, machine))
    figure(out, rows, series)
    print(open(f"{out}/results.md").read())


if __name__ == "__main__":
    main()
