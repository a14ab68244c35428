#!/usr/bin/env python3
"""The includes follow the layering of docs/architecture.md (ctest unit.include_layers).

A static library's link list does not stop an include by itself (every target's include
directory is the tree's root), so this check does: each file of a layer may include only its
own layer and the layers that layer links in the top-level CMakeLists.txt.

- common/<part>/: the parts named in `set(MLSR_COMMON_<part>_LINKS ...)` (mlsr::common_<x>),
  read from CMakeLists.txt, so that the build graph stays the one source of the rule;
- synth/<part>/: common/ (any part) and the parts named in `set(MLSR_SYNTH_<part>_LINKS ...)`
  (mlsr::synth_<x>), read from CMakeLists.txt the same way;
- verify/: common only (verify may not include synth); plots/: common, synth, verify;
- cli/ and python/: every layer.

Usage: include_layers.py [ROOT] [--graph]. Exit 1 listing each include against the layering, 0
when none. --graph also prints the imports as they are (folder -> folder it includes, with the
number of includes; common/ as one folder), the drawing of docs/architecture.md.
"""

import os
import re
import sys

TOP_LAYERS = {
    "verify": {"verify", "common"},
    "plots": {"plots", "synth", "verify", "common"},
}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([a-z_]+)/(?:([a-z_]+)/)?[^"]*"', re.M)


def layer_parts(cmake_text, layer):
    """The parts of common/ or synth/ and, for each, the parts of the same layer it may include."""
    upper = layer.upper()
    parts = re.search(r"set\(MLSR_%s_PARTS ([a-z_ ]+)\)" % upper, cmake_text)
    if not parts:
        raise SystemExit(f"include_layers.py: CMakeLists.txt has no set(MLSR_{upper}_PARTS ...)")
    allowed = {}
    for part in parts.group(1).split():
        links = re.search(r"set\(MLSR_%s_%s_LINKS([^)]*)\)" % (upper, part), cmake_text)
        if not links:
            raise SystemExit(f"include_layers.py: CMakeLists.txt has no set(MLSR_{upper}_{part}_LINKS ...)")
        allowed[part] = {part} | set(re.findall(r"mlsr::%s_([a-z_]+)" % layer, links.group(1)))
    return allowed


def sources(folder):
    for dirpath, _, files in os.walk(folder):
        for name in sorted(files):
            if name.endswith((".hpp", ".cpp", ".hpp.in")):
                yield os.path.join(dirpath, name)


def folder_of(relative):
    """common, synth/<part> (or synth for a file at its top), verify, plots, cli, python."""
    pieces = relative.split("/")
    if pieces[0] == "synth" and len(pieces) >= 3:
        return "synth/" + pieces[1]
    return pieces[0]


def print_graph(edges):
    for source in sorted(edges):
        targets = edges[source]
        print(f"{source:16} -> " + ", ".join(f"{t} ({targets[t]})" for t in sorted(targets)))


def main():
    arguments = [a for a in sys.argv[1:] if a != "--graph"]
    graph = len(arguments) != len(sys.argv) - 1
    root = arguments[0] if arguments else os.path.join(os.path.dirname(__file__), "..")
    edges = {}
    with open(os.path.join(root, "CMakeLists.txt"), encoding="utf-8") as f:
        cmake_text = f.read()
    allowed_parts = {"common": layer_parts(cmake_text, "common"), "synth": layer_parts(cmake_text, "synth")}
    violations = []
    for layer in ["common", "synth", *TOP_LAYERS, "cli", "python"]:
        for path in sources(os.path.join(root, layer)):
            relative = os.path.relpath(path, root)
            pieces = relative.split(os.sep)
            with open(path, encoding="utf-8") as f:
                text = f.read()
            for top, part in INCLUDE.findall(text):
                if top not in ("common", "synth", "verify", "plots", "cli", "python"):
                    continue  # a generated header (mlsr/version.hpp) or a library's own
                target = f"synth/{part}" if top == "synth" and part else top
                source = folder_of(relative)
                if target != source:
                    edges.setdefault(source, {}).setdefault(target, 0)
                    edges[source][target] += 1
                if layer in ("cli", "python"):
                    continue  # every layer
                if layer in ("common", "synth"):
                    parts = allowed_parts[layer]
                    if len(pieces) < 3:
                        violations.append(f"{relative}: a file at the top of {layer}/ (expected {layer}/<part>/)")
                        break
                    own = pieces[1]
                    if own not in parts:
                        violations.append(f"{relative}: {layer}/{own}/ is not a part of MLSR_{layer.upper()}_PARTS")
                        break
                    if layer == "synth" and top == "common":
                        continue  # every part of synth/ links all of common/
                    if top != layer:
                        below = "common/" if layer == "common" else "common/ and synth/"
                        violations.append(f"{relative} includes {top}/ ({layer}/ includes only {below})")
                    elif part not in parts[own]:
                        violations.append(f"{relative} includes {layer}/{part}/ ({layer}/{own}/ may include: "
                                          f"{', '.join(sorted(parts[own]))})")
                elif top not in TOP_LAYERS[layer]:
                    violations.append(f"{relative} includes {top}/ ({layer}/ may include: "
                                      f"{', '.join(sorted(TOP_LAYERS[layer]))})")
    if graph:
        print_graph(edges)
    for v in violations:
        print(v)
    if violations:
        print(f"{len(violations)} include(s) against the layering (docs/architecture.md)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
