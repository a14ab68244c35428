#!/usr/bin/env python3
"""The includes follow the layering of docs/architecture.md (ctest unit.include_layers).

A static library's link list does not stop an include by itself (every target's include
directory is the tree's root), so this check does: each file of a layer may include only its
own layer and the layers that layer links in the top-level CMakeLists.txt.

- common/<part>/: the parts named in `set(MLSR_COMMON_<part>_LINKS ...)` (mlsr::common_<x>),
  read from CMakeLists.txt, so that the build graph stays the one source of the rule;
- synth/ and verify/: common only (verify may not include synth); plots/: common, synth, verify;
- cli/ and python/: every layer.

Usage: include_layers.py [ROOT]. Exit 1 listing each include against the layering, 0 when none.
"""

import os
import re
import sys

TOP_LAYERS = {
    "synth": {"synth", "common"},
    "verify": {"verify", "common"},
    "plots": {"plots", "synth", "verify", "common"},
}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([a-z_]+)/(?:([a-z_]+)/)?[^"]*"', re.M)


def common_parts(cmake_text):
    parts = re.search(r"set\(MLSR_COMMON_PARTS ([a-z_ ]+)\)", cmake_text)
    if not parts:
        raise SystemExit("include_layers.py: CMakeLists.txt has no set(MLSR_COMMON_PARTS ...)")
    allowed = {}
    for part in parts.group(1).split():
        links = re.search(r"set\(MLSR_COMMON_%s_LINKS([^)]*)\)" % part, cmake_text)
        if not links:
            raise SystemExit(f"include_layers.py: CMakeLists.txt has no set(MLSR_COMMON_{part}_LINKS ...)")
        allowed[part] = {part} | set(re.findall(r"mlsr::common_([a-z_]+)", links.group(1)))
    return allowed


def sources(folder):
    for dirpath, _, files in os.walk(folder):
        for name in sorted(files):
            if name.endswith((".hpp", ".cpp", ".hpp.in")):
                yield os.path.join(dirpath, name)


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
    with open(os.path.join(root, "CMakeLists.txt"), encoding="utf-8") as f:
        allowed_parts = common_parts(f.read())
    violations = []
    for layer in ["common", *TOP_LAYERS]:
        for path in sources(os.path.join(root, layer)):
            relative = os.path.relpath(path, root)
            pieces = relative.split(os.sep)
            with open(path, encoding="utf-8") as f:
                text = f.read()
            for top, part in INCLUDE.findall(text):
                if top not in ("common", "synth", "verify", "plots", "cli", "python"):
                    continue  # a generated header (mlsr/version.hpp) or a library's own
                if layer == "common":
                    if len(pieces) < 3:
                        violations.append(f"{relative}: a file at the top of common/ (expected common/<part>/)")
                        break
                    own = pieces[1]
                    if own not in allowed_parts:
                        violations.append(f"{relative}: common/{own}/ is not a part of MLSR_COMMON_PARTS")
                        break
                    if top != "common":
                        violations.append(f"{relative} includes {top}/ (common/ includes only common/)")
                    elif part not in allowed_parts[own]:
                        violations.append(f"{relative} includes common/{part}/ (common/{own}/ may include: "
                                          f"{', '.join(sorted(allowed_parts[own]))})")
                elif top not in TOP_LAYERS[layer]:
                    violations.append(f"{relative} includes {top}/ ({layer}/ may include: "
                                      f"{', '.join(sorted(TOP_LAYERS[layer]))})")
    for v in violations:
        print(v)
    if violations:
        print(f"{len(violations)} include(s) against the layering (docs/architecture.md)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
