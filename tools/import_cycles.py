#!/usr/bin/env python3
"""Import circles between the top-level modules of a Rust crate's src/.

Usage: tools/import_cycles.py crates/proguide/src [crates/proguide-cli/src/cmd ...]
A folder below src/ is checked among its own children (siblings).
Counts `crate::x` paths in code (not in comments, not in #[cfg(test)] modules)
and prints every strongly connected group of modules with the edges inside it.
Exits 1 when there is a circle.
"""
import os
import re
import sys


def deps(src):
    g = {}
    # For a folder below src/ (e.g. src/cmd), `crate::cmd::x` names sibling x.
    parts = src.rstrip("/").split("/src/")
    prefix = ("crate::" + parts[1].replace("/", "::") + "::") if len(parts) == 2 else ""
    for root, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            p = os.path.relpath(os.path.join(root, f), src)
            top = p.split(os.sep)[0].removesuffix(".rs")
            if top in ("lib", "main", "prelude") or f == "tests.rs":
                continue
            text = open(os.path.join(root, f)).read()
            text = re.sub(r"#\[cfg\(test\)\]\s*mod tests\s*\{.*", "", text, flags=re.S)
            code = "\n".join(l for l in text.split("\n") if not l.lstrip().startswith("//"))
            refs = set(re.findall(r"crate::([a-z_][a-z0-9_]*)", code))
            if prefix:
                refs |= set(re.findall(prefix + r"([a-z_][a-z0-9_]*)", code))
            if os.sep not in p:
                # A file directly in the folder: `super::x` is a sibling.
                refs |= set(re.findall(r"super::([a-z_][a-z0-9_]*)", code))
            for grp in re.findall(r"crate::\{([^}]*)\}", code):
                refs |= set(re.findall(r"(?:^|,)\s*([a-z_][a-z0-9_]*)", grp))
            g.setdefault(top, set()).update(r for r in refs if r != top)
    return {k: {r for r in v if r in g} for k, v in g.items()}


def cycles(g):
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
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
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


found = False
for src in sys.argv[1:]:
    g = deps(src)
    for comp in cycles(g):
        found = True
        print(f"{src}: circle among {', '.join(comp)}")
        for a in comp:
            print(f"  {a} -> {', '.join(sorted(g[a] & set(comp)))}")
    if not cycles(g):
        print(f"{src}: no import circle among {len(g)} modules")
sys.exit(1 if found else 0)
