#!/usr/bin/env python3
"""Lists import circles between the files of each crate of the workspace.

A file imports another when it names a path into it: `use crate::a::b`,
`use super::x`, `crate::a::f()` or `child::f()` in code. Paths are resolved
to the file that holds the module (an item of an inline module counts for
its file). A re-export (`pub use child::X`) is the module tree's facade, not
a dependency, and is not counted. A circle is a strongly connected set of
two or more files. Exit status 1 when there is one, 0 otherwise.

    python3 .ci/import_cycles.py [--allow FILE] [ROOT]   # ROOT: default cwd

`--allow FILE` lists known circles (one per line, its files), reported but
not failed; an entry that no longer matches a circle fails, so the list
only shrinks.
"""

import os
import re
import sys

WORD = r"[A-Za-z_][A-Za-z0-9_]*"


def strip(code):
    """Code without comments, string and char literals (braces kept honest)."""
    out, i, n = [], 0, len(code)
    while i < n:
        c = code[i]
        if code.startswith("//", i):
            j = code.find("\n", i)
            i = n if j < 0 else j
        elif code.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if code.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif code.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    if code[i] == "\n":
                        out.append("\n")
                    i += 1
        elif c == "r" and re.match(r'r#*"', code[i:i + 10]) and (i == 0 or not code[i - 1].isalnum() and code[i - 1] != "_"):
            m = re.match(r'r(#*)"', code[i:])
            end = code.find('"' + m.group(1), i + len(m.group(0)))
            end = n if end < 0 else end + 1 + len(m.group(1))
            out.append('""' + "\n" * code.count("\n", i, end))
            i = end
        elif c == '"':
            j = i + 1
            while j < n and code[j] != '"':
                j += 2 if code[j] == "\\" else 1
            out.append('""' + "\n" * code.count("\n", i, j))
            i = j + 1
        elif c == "'":
            m = re.match(r"'(\\.|\\u\{[0-9a-fA-F]+\}|\\x[0-9a-fA-F]{2}|[^\\'])'", code[i:])
            if m:
                out.append("' '")
                i += len(m.group(0))
            else:  # a lifetime
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


class Crate:
    def __init__(self, name, src, roots):
        self.name, self.src = name, src
        self.files = {}  # module path (tuple) -> file
        for root in roots:
            self.walk(root, ())

    def walk(self, path, module):
        if path in self.files.values():
            return
        self.files[module] = path
        code = strip(open(path, encoding="utf-8").read())
        base = os.path.dirname(path)
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem not in ("mod", "lib", "main") and module:
            base = os.path.join(base, stem)
        for m in re.finditer(r"(#\[path\s*=\s*\"[^\"]*\"\]\s*)?\bmod\s+(" + WORD + r")\s*;", code):
            name = m.group(2)
            for cand in (os.path.join(base, name + ".rs"), os.path.join(base, name, "mod.rs")):
                if os.path.exists(cand):
                    self.walk(cand, module + (name,))
                    break

    def resolve(self, segments):
        """The file holding the longest module prefix of `segments`."""
        for k in range(len(segments), -1, -1):
            if tuple(segments[:k]) in self.files:
                return self.files[tuple(segments[:k])]
        return None


def inline_depth(code, pos):
    """Number of inline `mod x { … }` blocks enclosing `pos`."""
    depth, stack = 0, []
    for m in re.finditer(r"\bmod\s+" + WORD + r"\s*\{|\{|\}", code[:pos]):
        t = m.group(0)
        if t == "}":
            if stack and stack.pop():
                depth -= 1
        else:
            is_mod = t != "{"
            stack.append(is_mod)
            depth += is_mod
    return depth


def edges_of(crate):
    edges = {}
    by_file = {f: m for m, f in crate.files.items()}
    for f, module in by_file.items():
        code = strip(open(f, encoding="utf-8").read())
        out = edges.setdefault(f, set())
        children = [m[-1] for m in crate.files if len(m) == len(module) + 1 and m[:-1] == module]
        starts = ["crate", "super", "self"] + children
        head_re = r"(?<![:\w])(?:" + "|".join(map(re.escape, starts)) + r")\b"
        for m in re.finditer(head_re + r"(?:\s*::\s*(?:" + WORD + r"|\{[^;]*?\}))+", code):
            text = re.sub(r"\s+", "", m.group(0))
            groups = []
            brace = text.find("{")
            if brace >= 0:
                head = text[:brace].rstrip(":")
                inner = text[brace + 1: text.rfind("}")]
                parts, level, cur = [], 0, ""
                for ch in inner:
                    if ch == "," and level == 0:
                        parts.append(cur)
                        cur = ""
                        continue
                    level += ch == "{"
                    level -= ch == "}"
                    cur += ch
                parts.append(cur)
                for p in parts:
                    p = re.split(r"[{]", p)[0].rstrip(":")
                    if p and p != "self" and p != "*":
                        groups.append(head + "::" + p)
                    else:
                        groups.append(head)
            else:
                groups.append(text)
            line_start = code.rfind("\n", 0, m.start()) + 1
            if re.match(r"\s*pub(\([^)]*\))?\s+use\b", code[line_start:m.start()] + " "):
                continue  # a re-export: the module tree's facade, not a dependency
            depth = inline_depth(code, m.start())
            for g in groups:
                segs = [s for s in g.split("::") if s]
                base = list(module)
                if segs[0] == "crate":
                    base, segs = [], segs[1:]
                elif segs[0] in children:
                    if depth:
                        continue  # a name inside an inline module: not the child
                else:
                    # Inside inline modules, `super`/`self` start from them.
                    ups = 0
                    while segs and segs[0] in ("super", "self"):
                        ups += segs[0] == "super"
                        segs = segs[1:]
                    ups = max(ups - depth, 0)
                    base = base[: len(base) - ups] if ups else base
                target = crate.resolve(base + segs)
                if target and target != f:
                    out.add(target)
    return edges


def cycles(edges):
    """Strongly connected components of two or more files (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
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
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def crates(root):
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in ("target", ".git", "node_modules") and not d.startswith(".")]
        if "Cargo.toml" not in filenames:
            continue
        src = os.path.join(dirpath, "src")
        roots = []
        for name in ("lib.rs", "main.rs"):
            if os.path.exists(os.path.join(src, name)):
                roots.append(os.path.join(src, name))
        bins = os.path.join(src, "bin")
        if os.path.isdir(bins):
            roots += [os.path.join(bins, b) for b in sorted(os.listdir(bins)) if b.endswith(".rs")]
        for extra in ("tests", "benches", "examples"):
            d = os.path.join(dirpath, extra)
            if os.path.isdir(d):
                roots += [os.path.join(d, b) for b in sorted(os.listdir(d)) if b.endswith(".rs")]
        if roots:
            # Each root is its own crate (a binary, a test, a bench).
            for r in roots:
                yield Crate(os.path.relpath(r, root), src, [r])


def allowed_sets(path):
    """Known circles, one per line (its files, space-separated), `#` comments."""
    sets = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.split("#", 1)[0].split()
            if line:
                sets.append(set(line))
    return sets


def main():
    args = sys.argv[1:]
    allow = []
    if "--allow" in args:
        i = args.index("--allow")
        allow = allowed_sets(args[i + 1])
        del args[i : i + 2]
    root = args[0] if args else "."
    found, used = 0, set()
    for crate in crates(root):
        for comp in cycles(edges_of(crate)):
            files = [os.path.relpath(f, root) for f in comp]
            known = [k for k, a in enumerate(allow) if set(files) <= a]
            if known:
                used.add(known[0])
                print(f"known circle in {crate.name}: {', '.join(files)}")
                continue
            found += 1
            print(f"circle in {crate.name}: {', '.join(files)}")
    for k, a in enumerate(allow):
        if k not in used:
            found += 1
            print(f"allowed circle no longer there (remove it from the list): {' '.join(sorted(a))}")
    if found:
        print(f"{found} import circle problem(s) between files")
        return 1
    print("no import circles between files" + (" beyond the known ones" if used else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
