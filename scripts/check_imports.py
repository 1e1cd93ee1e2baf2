#!/usr/bin/env python3
"""Import circles and upward imports in the two crates (issue #47).

usage: check_imports.py [--quiet]

Reads every `.rs` file of `src/` (crate `dexfarm`) and `learn/src/` (crate `dexfarm-learn`),
maps each file to its module (`src/quality/executed.rs` is `quality::executed`, a `mod.rs` is
its folder), and finds which modules each file refers to: every `crate::a::b` path (in `use`
trees, braces expanded, and in code), `super::` and `self::` paths, and in `learn/` the
`dexfarm::` paths (an edge into the farm crate, which only the layer rule looks at). A name
that a parent module re-exports (`pub use sim_trial::{Q1Settings, …}` in `quality/mod.rs`) is
followed to the module that defines it, so a circle hidden behind a re-export is still found.
Comments, string literals and `#[cfg(test)]` modules are left out (a test may use any module of
its crate).

It reports
- every import circle: a strongly connected set of two or more modules of one crate (sibling
  files, or top-level modules of the crate); a child using its parent's own items is a circle
  only when the parent uses the child back outside its `mod` and `pub use` lines;
- every upward import in `dexfarm`: a top-level module using one on a higher floor of
  `FLOORS` (the layer table of docs/ARCHITECTURE.md, lowest first; modules on one floor may use
  each other).

Exit 0 when there are none, 1 otherwise. Needs only Python 3.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# docs/ARCHITECTURE.md's layers, lowest first; a module may use its own floor and those below
FLOORS = [
    ["math", "rng"],
    ["geometry"],
    ["plot"],
    ["assets", "labels"],
    ["hand"],
    ["quality"],
    ["grasp"],
    ["scene", "detect"],
    ["io"],
    ["farm"],
    ["dataset"],
    ["cli"],
]
# files of the crate root that are not layers (the crate's own root, the binaries)
ROOT_FILES = {"lib", "main"}


def strip_comments_and_strings(text):
    """The text with comments, string and char literals blanked (lines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    out.append("\n" if text[i] == "\n" else "")
                    i += 1
        elif c == "r" and re.match(r'r#*"', text[i:]) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'r(#*)"', text[i:])
            end = '"' + m.group(1)
            j = text.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:]):
            m = re.match(r"'(\\.|[^\\'])'", text[i:])
            out.append("' '")
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def drop_test_modules(text):
    """The text without its `#[cfg(test)] mod … { … }` blocks (lines kept): tests may use any
    module of their crate."""
    while True:
        m = re.search(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{", text)
        if not m:
            return text
        depth, i = 1, m.end()
        while i < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            i += 1
        text = text[: m.start()] + "\n" * text.count("\n", m.start(), i) + text[i:]


def expand_use_tree(tree):
    """`a::{b, c::{d, e}}` → ['a::b', 'a::c::d', 'a::c::e'] (aliases and globs dropped)."""
    tree = re.sub(r"\s+", "", tree)
    brace = tree.find("{")
    if brace < 0:
        return [re.sub(r"as\w+$", "", tree).rstrip(":")]
    prefix, inner = tree[:brace], tree[brace + 1 : tree.rfind("}")]
    parts, depth, start = [], 0, 0
    for k, ch in enumerate(inner):
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(inner[start:k])
            start = k + 1
    parts.append(inner[start:])
    paths = []
    for p in parts:
        if not p:
            continue
        for sub in expand_use_tree(p):
            paths.append((prefix + sub).rstrip(":") if sub != "self" else prefix.rstrip(":"))
    return paths


class Crate:
    def __init__(self, name, src):
        self.name, self.src = name, src
        self.modules = {}  # module path (tuple) -> file
        for f in sorted(src.rglob("*.rs")):
            rel = f.relative_to(src).with_suffix("")
            parts = rel.parts
            if parts and parts[0] == "bin":
                continue
            if parts[-1] == "mod":
                parts = parts[:-1]
            if parts in ((), ("lib",), ("main",)):
                parts = ()
            self.modules[tuple(parts)] = f
        self.texts = {m: drop_test_modules(strip_comments_and_strings(f.read_text())) for m, f in self.modules.items()}
        self.reexports = {m: self._reexports(m) for m in self.modules}

    def _reexports(self, module):
        """name → module path, for `pub use` lines of `module` that point into its children."""
        names = {}
        for m in re.finditer(r"pub(?:\([^)]*\))?\s+use\s+([^;]+);", self.texts[module]):
            for path in expand_use_tree(m.group(1)):
                segs = [s for s in path.split("::") if s]
                if not segs:
                    continue
                if segs[0] == "self":
                    segs = segs[1:]
                target = self.resolve(module, segs[:-1], follow=False)
                if target is not None and target != module:
                    names[segs[-1]] = target
        return names

    def resolve(self, here, segs, follow=True):
        """The module a path (relative to `here` already made absolute) lands in."""
        if segs and segs[0] == "crate":
            segs, base = segs[1:], ()
        elif segs and segs[0] == "super":
            base = here
            while segs and segs[0] == "super":
                base, segs = base[:-1], segs[1:]
        elif segs and segs[0] == "self":
            base, segs = here, segs[1:]
        else:
            base = here
            if not segs or (base + (segs[0],)) not in self.modules:
                return None
        cur = base
        for k, s in enumerate(segs):
            nxt = cur + (s,)
            if nxt in self.modules:
                cur = nxt
                continue
            if follow and s in self.reexports.get(cur, {}):
                target = self.reexports[cur][s]
                # the re-exported item, or a path through it: follow into the defining module
                return self.resolve(target, segs[k:], follow) if target + (s,) in self.modules else target
            break
        return cur

    def edges(self):
        """(from module, to module, line) for every reference between two modules."""
        out = set()
        for here, text in self.texts.items():
            mod_lines = set()
            for m in re.finditer(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:mod\s+\w+\s*;|use\s+[^;]*;)", text, re.M):
                if re.match(r"\s*pub", m.group(0)) and "use" in m.group(0):
                    mod_lines.add(m.start())
            refs = []
            for m in re.finditer(r"\buse\s+([^;]+);", text):
                if any(abs(m.start() - k) < 20 and text[k : m.end()].lstrip().startswith("pub") for k in mod_lines):
                    continue  # a re-export is not a use of the module
                for path in expand_use_tree(m.group(1)):
                    refs.append((path, text.count("\n", 0, m.start()) + 1))
            for m in re.finditer(r"(?<![\w:])((?:crate|super|self)(?:::\w+)+)", text):
                line_start = text.rfind("\n", 0, m.start()) + 1
                if re.match(r"\s*(pub(\([^)]*\))?\s+)?use\b", text[line_start:]):
                    continue
                refs.append((m.group(1), text.count("\n", 0, m.start()) + 1))
            for path, line in refs:
                segs = [s for s in path.split("::") if s and s != "*"]
                if not segs or segs[0] not in ("crate", "super", "self"):
                    continue
                target = self.resolve(here, segs)
                if target is None or target == here:
                    continue
                out.add((here, target, line))
        return out


def sccs(nodes, adj):
    index, low, stack, on, result, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(adj.get(v, ())):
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
                result.append(sorted(comp))

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return result


def name(m):
    return "::".join(m) or "(crate root)"


def main():
    quiet = "--quiet" in sys.argv
    problems = []
    floor_of = {m: k for k, row in enumerate(FLOORS) for m in row}
    for crate in (Crate("dexfarm", ROOT / "src"), Crate("dexfarm-learn", ROOT / "learn" / "src")):
        edges = crate.edges()
        where = {}
        for a, b, line in sorted(edges):
            where.setdefault((a, b), line)
        # circles between files: a module and the modules it uses, at every level (an edge into
        # a child or a parent counts as an edge to that module)
        adj = {}
        for (a, b) in where:
            if a == () or b == ():
                continue  # the crate root declares everything
            if a[: len(b)] == b or b[: len(a)] == a:
                continue  # parent ↔ child: a module's own parts
            adj.setdefault(a, set()).add(b)
        for comp in sccs(crate.modules, adj):
            cycle = ", ".join(name(m) for m in comp)
            problems.append(f"{crate.name}: import circle between {cycle}")
            for a in comp:
                for b in comp:
                    if (a, b) in where:
                        problems.append(f"    {crate.modules[a].relative_to(ROOT)}:{where[(a, b)]} uses {name(b)}")
        # circles between top-level modules
        top = {}
        for (a, b) in where:
            if a and b and a[0] != b[0]:
                top.setdefault((a[0],), set()).add((b[0],))
        for comp in sccs({(m[0],) for m in crate.modules if m}, top):
            problems.append(f"{crate.name}: import circle between top-level modules {', '.join(name(m) for m in comp)}")
        if crate.name != "dexfarm":
            continue
        for (a, b), line in sorted(where.items()):
            if not a or not b or a[0] == b[0]:
                continue
            fa, fb = floor_of.get(a[0]), floor_of.get(b[0])
            if fa is None or fb is None:
                problems.append(f"dexfarm: module {a[0] if fa is None else b[0]} is on no floor of scripts/check_imports.py")
            elif fb > fa:
                problems.append(
                    f"dexfarm: upward import: {crate.modules[a].relative_to(ROOT)}:{line} ({a[0]}, floor {fa}) uses {name(b)} (floor {fb})"
                )
        if not quiet:
            print(f"check_imports: {crate.name}: {len(crate.modules)} modules, {len(where)} module-to-module uses")
    for p in dict.fromkeys(problems):
        print(p)
    if problems:
        sys.exit(1)
    print("check_imports: no import circle, no upward import")


if __name__ == "__main__":
    main()
