#!/usr/bin/env python3
"""The library's import rules (README, "Layout"), checked from the sources.

0. Layers: a top-level module imports only modules of its own layer or of a layer above it
   in `LAYERS` (the README's table), and every module is in a layer.
1. No circle: among the top-level modules of src/, and among the files of one directory
   (siblings), no module imports a module that imports it back. A parent's `mod`/`pub use` of
   its own children is containment, not an import, so a child may use its parent's items.
2. The engine (space, state, contact, friction, neighbor, counting_sort, lanes, forces,
   barostat, integrate, minimize, observe, parallel, isa, memory, error: `LAYERS[0]`) imports
   nothing above it: not config, io, run, protocol,
   prepare, sweep, reproduce or bench.
3. io imports neither run nor config.
4. The library does not use clap; only src/bin does.
5. No function in src/ (tests aside) is longer than MAX_FN_LINES lines.

Exit status 1 with one line per broken rule; 0 and a one-line summary otherwise.
"""
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
# The README's Layout table, top to bottom: a module imports its own layer or those above.
LAYERS = [
    ("engine", ["space", "state", "contact", "friction", "neighbor", "parallel", "isa", "forces",
                "counting_sort", "lanes",
                "barostat",
                "integrate", "minimize", "observe", "memory", "error"]),
    ("measurement", ["stats", "correlation", "peak", "widom", "fit", "rng"]),
    ("configuration", ["config", "sizes"]),
    ("files", ["io", "plot"]),
    ("protocols", ["prepare", "protocol"]),
    ("run directories", ["run"]),
    ("analysis", ["sweep", "ising"]),
    ("output", ["reproduce", "bench"]),
]
ENGINE = LAYERS[0][1]
ABOVE_ENGINE = [m for _, ms in LAYERS[1:] for m in ms]


MAX_FN_LINES = 120
FN = re.compile(r'\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)')


def long_functions():
    """(file, line, name, lines) of every function of src/ longer than MAX_FN_LINES, from its
    `fn` line to the closing brace at its indentation (rustfmt's layout), tests aside."""
    found = []
    for dp, _, files in os.walk(ROOT):
        for f in sorted(files):
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dp, f)
            lines = open(path, encoding="utf-8").read().split("\n")
            cut = next((k for k, l in enumerate(lines) if l.startswith("#[cfg(test)]")), len(lines))
            for i, line in enumerate(lines[:cut]):
                m = FN.match(line)
                if not m or line.rstrip().endswith(";"):
                    continue
                indent = len(line) - len(line.lstrip())
                end = next((j for j in range(i, cut) if lines[j].startswith(" " * indent + "}")
                            and len(lines[j]) - len(lines[j].lstrip()) == indent), i)
                if end - i + 1 > MAX_FN_LINES:
                    found.append((os.path.relpath(path, os.path.dirname(ROOT)), i + 1,
                                  m.group(5), end - i + 1))
    return found


def modules():
    """Module path (a::b) -> source text without comments and without its test module."""
    out = {}
    for dp, _, files in os.walk(ROOT):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(dp, f), ROOT)[:-3].split(os.sep)
            if rel[0] == "bin" or rel == ["lib"]:
                continue
            if rel[-1] == "mod":
                rel = rel[:-1]
            text = open(os.path.join(dp, f), encoding="utf-8").read()
            text = "\n".join(l for l in text.split("\n") if not l.strip().startswith("//"))
            cut = text.find("#[cfg(test)]")
            out["::".join(rel)] = text if cut < 0 else text[:cut]
    return out


def resolve(mods, path):
    """The longest prefix of `path` (a list of names) that is a module."""
    for k in range(len(path), 0, -1):
        c = "::".join(path[:k])
        if c in mods:
            return c
    return None


def imports(mods):
    """Module -> the modules it uses (crate:: paths, use crate::{..}, super::, children)."""
    edges = {}
    for m, src in mods.items():
        deps = set()
        parent = m.split("::")[:-1]
        for g in re.finditer(r"crate::((?:\w+::)*\w+)", src):
            deps.add(resolve(mods, g.group(1).split("::")))
        for g in re.finditer(r"crate::\{([^;]*?)\};", src, re.S):
            for item in g.group(1).split(","):
                deps.add(resolve(mods, item.strip().split("::")))
        for g in re.finditer(r"super::(\{[^}]*\}|\w+)", src):
            items = g.group(1).strip("{}").split(",")
            for item in items:
                deps.add(resolve(mods, parent + item.strip().split("::")[:1]))
        deps.discard(None)
        deps.discard(m)
        # A parent's paths into its own children are containment (rule 1).
        edges[m] = {d for d in deps if not d.startswith(m + "::")}
    return edges


def circles(nodes, edges):
    """The strongly connected components with more than one node (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return found


def main():
    mods = modules()
    edges = imports(mods)
    broken = []
    top = lambda m: m.split("::")[0]
    top_edges = {}
    for m, deps in edges.items():
        top_edges.setdefault(top(m), set()).update(top(d) for d in deps if top(d) != top(m))
    layer = {m: k for k, (_, ms) in enumerate(LAYERS) for m in ms}
    for m in sorted(top_edges):
        if m not in layer:
            broken.append("module %s is in no layer of the README's Layout table" % m)
            continue
        for d in sorted(top_edges[m]):
            if d in layer and layer[d] > layer[m]:
                broken.append("%s (%s) imports %s, a layer below (%s)"
                              % (m, LAYERS[layer[m]][0], d, LAYERS[layer[d]][0]))
    for c in circles(top_edges, top_edges):
        broken.append("circle among top-level modules: " + " <-> ".join(c))
    groups = {}
    for m in mods:
        groups.setdefault(tuple(m.split("::")[:-1]), []).append(m)
    for parent, sibs in groups.items():
        if not parent:
            continue  # the top level, checked above
        sib_edges = {m: {d for d in edges[m] if d in sibs} for m in sibs}
        for c in circles(sibs, sib_edges):
            broken.append("circle among the files of src/%s: " % "/".join(parent) + " <-> ".join(c))
    for e in ENGINE:
        bad = sorted(d for d in top_edges.get(e, ()) if d in ABOVE_ENGINE)
        if bad:
            broken.append("engine module %s imports %s" % (e, ", ".join(bad)))
    bad = sorted(d for d in top_edges.get("io", ()) if d in ("run", "config"))
    if bad:
        broken.append("io imports " + ", ".join(bad))
    for m, src in mods.items():
        if re.search(r"\bclap::", src):
            broken.append("the library uses clap in %s" % m)
    for path, line, name, n in long_functions():
        broken.append("%s:%d: fn %s has %d lines (at most %d)" % (path, line, name, n, MAX_FN_LINES))
    for b in broken:
        print("layers: " + b, file=sys.stderr)
    if broken:
        return 1
    print("layers: %d modules in %d layers, no circle, engine below config, io below run, no clap,"
          " no function over %d lines" % (len(mods), len(LAYERS), MAX_FN_LINES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
