#!/usr/bin/env python3
"""The stereo crate's module graph, drawn from its own paths, and a check that it has no cycle.

A module is a file of crates/stereo/src (lib.rs, x.rs, x/mod.rs, x/y.rs). An edge A -> B means
that A names an item of B: a `use crate::...`, `use super::...`, `use self::...` or `use
child::...` path, or such a path in code (`crate::x::f()`, `super::g`, `child::h`). A path that
reaches a re-export (`pub use`) is followed to the module that defines the item. A parent
declaring its children with `mod` is not an edge; inline modules (`mod tests { .. }`) belong
to their file. Comments and string literals are skipped, so doc links are not edges.

It prints the files, lines and files per architecture (files compiled only for one
`target_arch`), the levels (longest-path layering: level 0 imports nothing of the crate), the
edge count, and, exiting 1, every edge that points back up (closes a cycle) with its cycle.

    python3 scripts/stereo-imports.py [SRC_DIR]      # default crates/stereo/src
    python3 scripts/stereo-imports.py --self-test    # a fake tree with a cycle must fail
"""

import os
import re
import sys
import tempfile

ITEM_KW = {"fn", "struct", "enum", "trait", "const", "static", "type", "mod", "union", "macro_rules"}


def strip(text):
    """The text with comments, strings and char literals blanked (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif c == '"' or (c in "rb" and re.match(r'(b?r#*"|b")', text[i:i + 8])):
            m = re.match(r'b?r(#*)"', text[i:])
            if m:  # raw string
                end = '"' + m.group(1)
                j = text.find(end, i + m.end())
                j = n if j < 0 else j + len(end)
            else:
                j = i + (2 if c == "b" else 1)
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j += 1
            body = text[i:j]
            # keep short word-like strings (attributes: `target_arch = "x86_64"`)
            keep = re.fullmatch(r'"[A-Za-z0-9_]{1,32}"', body)
            out.append(" " + (body if keep else '""') + "\n" * text.count("\n", i, j))
            i = j
        elif c == "'":
            m = re.match(r"'(\\(x[0-9a-fA-F]{2}|u\{[0-9a-fA-F]+\}|.)|[^\\'])'", text[i:])
            if m:
                out.append(" ' ' ")
                i += m.end()
            else:  # a lifetime
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|::|\{|\}|;|,|\*|#|\[|\]|\(|\)|=|.", re.S)


def tokens(text):
    return [t for t in TOKEN.findall(text) if not t.isspace()]


class Module:
    def __init__(self, path, file, lines):
        self.path = path  # tuple of segments, () for the crate root
        self.file = file
        self.lines = lines
        self.children = {}  # name -> arch or None
        self.inline = set()
        self.items = set()
        self.uses = {}  # local name -> absolute path (tuple) or (path, '*')
        self.globs = []
        self.refs = []  # absolute paths referenced
        self.arch = None


def module_path(rel):
    parts = rel[:-3].split("/")
    if parts == ["lib"]:
        return ()
    if parts[-1] == "mod":
        parts = parts[:-1]
    return tuple(parts)


def parse_use_tree(toks, i, prefix, out):
    """Parses a use tree at toks[i]; appends (path, alias) to out; returns the index after it."""
    path = list(prefix)
    while i < len(toks):
        t = toks[i]
        if t == "{":
            i += 1
            while toks[i] != "}":
                i = parse_use_tree(toks, i, path, out)
                if toks[i] == ",":
                    i += 1
            return i + 1
        if t == "*":
            out.append((tuple(path), "*"))
            return i + 1
        if t == "::":
            i += 1
            continue
        if re.match(r"[A-Za-z_]", t):
            path.append(t)
            i += 1
            if i < len(toks) and toks[i] == "as":
                alias = toks[i + 1]
                i += 2
                out.append((tuple(path), alias))
                return i
            if i < len(toks) and toks[i] == "::":
                continue
            name = path[-1] if path[-1] != "self" else path[-2] if len(path) > 1 else "self"
            out.append((tuple(path), name))
            return i
        return i
    return i


def arch_of(attr_toks):
    s = "".join(attr_toks)
    m = re.search(r'target_arch="(\w+)"', s)
    if m and "not(" not in s and "any(" not in s:
        return m.group(1)
    return None


def scan(mod):
    text = strip(open(mod.file, encoding="utf-8").read())
    toks = tokens(text)
    inline_depth = []  # brace depths at which inline modules opened
    depth = 0
    pending_attr = []
    i = 0
    n = len(toks)

    def absolute(segs):
        """The absolute path of a path written in this file, or None if it is not the crate's."""
        segs = list(segs)
        if not segs:
            return None
        base = list(mod.path)
        here = len(inline_depth)  # inline modules between the file and the code
        if segs[0] == "crate":
            return tuple(segs[1:])
        if segs[0] in ("self", "super"):
            while segs and segs[0] in ("self", "super"):
                if segs[0] == "super":
                    if here:
                        here -= 1
                    else:
                        if not base:
                            return None
                        base.pop()
                segs.pop(0)
            return tuple(base) + tuple(segs) if not here else None
        if segs[0] in mod.children:
            return tuple(base) + tuple(segs)
        if segs[0] in mod.inline:
            return None
        return None

    while i < n:
        t = toks[i]
        if t == "#":
            # an attribute: collect it for a following `mod x;`
            j = i + 1
            if j < n and toks[j] == "!":
                j += 1
            if j < n and toks[j] == "[":
                d, k = 0, j
                while k < n:
                    if toks[k] == "[":
                        d += 1
                    elif toks[k] == "]":
                        d -= 1
                        if d == 0:
                            break
                    k += 1
                attr = toks[j:k + 1]
                if toks[i + 1] == "!" and not inline_depth and depth == 0:
                    a = arch_of(attr)
                    if a:
                        mod.arch = a
                pending_attr.append(attr)
                i = k + 1
                continue
        if t == "{":
            depth += 1
        elif t == "}":
            depth -= 1
            if inline_depth and inline_depth[-1] == depth:
                inline_depth.pop()
        elif t == "mod" and i + 2 < n and re.match(r"[A-Za-z_]", toks[i + 1]):
            name = toks[i + 1]
            if toks[i + 2] == ";":
                arch = None
                for a in pending_attr:
                    arch = arch or arch_of(a)
                if not inline_depth:
                    mod.children[name] = arch
                i += 3
                pending_attr = []
                continue
            if toks[i + 2] == "{":
                mod.inline.add(name)
                inline_depth.append(depth)
                depth += 1
                i += 3
                pending_attr = []
                continue
        elif t == "use":
            out = []
            j = parse_use_tree(toks, i + 1, [], out)
            for path, alias in out:
                a = absolute(path)
                if a is None:
                    continue
                if alias == "*":
                    mod.refs.append((a, True))
                    if not inline_depth:
                        mod.globs.append(a)
                else:
                    mod.refs.append((a, False))
                    if not inline_depth:
                        mod.uses[alias] = a
            i = j
            pending_attr = []
            continue
        elif t in ITEM_KW and i + 1 < n and re.match(r"[A-Za-z_]", toks[i + 1]) and not inline_depth:
            if t != "mod" and (t != "const" or toks[i + 1] not in ("fn", "unsafe", "_")):
                mod.items.add(toks[i + 1])
            elif t == "const" and toks[i + 1] == "fn" and i + 2 < n:
                mod.items.add(toks[i + 2])
        elif t == "fn" and i + 1 < n and not inline_depth:
            mod.items.add(toks[i + 1])
        elif re.match(r"[A-Za-z_]", t) and i + 1 < n and toks[i + 1] == "::" and (i == 0 or toks[i - 1] != "::"):
            # a path in code: take its segments
            segs = [t]
            j = i + 1
            while j + 1 < n and toks[j] == "::" and re.match(r"[A-Za-z_]", toks[j + 1]):
                segs.append(toks[j + 1])
                j += 2
            a = absolute(segs)
            if a is not None:
                mod.refs.append((a, False))
            i = j
            continue
        if t in (";", "{", "}"):
            pending_attr = []
        i += 1


def load(src):
    mods = {}
    for root, _, files in os.walk(src):
        for f in sorted(files):
            if f.endswith(".rs"):
                full = os.path.join(root, f)
                rel = os.path.relpath(full, src).replace(os.sep, "/")
                with open(full, encoding="utf-8") as fh:
                    lines = sum(1 for _ in fh)
                m = Module(module_path(rel), full, lines)
                m.rel = rel
                mods[m.path] = m
    for m in mods.values():
        scan(m)
    # architecture: a file is for one architecture when it or an ancestor is declared so
    for m in mods.values():
        p = m.path
        while p and not m.arch:
            parent = mods.get(p[:-1])
            if parent and parent.children.get(p[-1]):
                m.arch = parent.children[p[-1]]
            p = p[:-1]
    return mods


def resolve(mods, path, seen=None):
    """The module (path) that defines what `path` names."""
    seen = seen or set()
    if path in seen:
        return None
    seen.add(path)
    # the longest prefix that is a module file
    k = len(path)
    while k >= 0 and path[:k] not in mods:
        k -= 1
    if k < 0:
        return None
    m = mods[path[:k]]
    if k == len(path):
        return m.path
    name = path[k]
    if name in m.items or name in m.inline:
        return m.path
    if name in m.uses:
        target = m.uses[name] + path[k + 1:]
        r = resolve(mods, target, seen)
        return r if r is not None else m.path
    for g in m.globs:
        r = resolve(mods, g + path[k:], seen)
        if r is not None and r != g:
            return r
    return m.path


def graph(mods):
    edges = set()
    for m in mods.values():
        for path, glob in m.refs:
            r = resolve(mods, path) if not glob else resolve(mods, path)
            if r is not None and r != m.path:
                edges.add((m.path, r))
    return edges


def name(p):
    return "crate" if not p else "::".join(p)


def analyse(mods, edges, out=print):
    succ = {p: sorted({b for a, b in edges if a == p}) for p in mods}
    pred = {p: sorted({a for a, b in edges if b == p}) for p in mods}
    # An order that leaves few edges pointing back (Eades, Lin and Smyth's greedy heuristic,
    # ties by name): sinks go last, sources first, else the module with the most imports
    # over importers. The edges against it are the ones that point back up.
    left = set(mods)
    first, last = [], []
    while left:
        moved = True
        while moved:
            moved = False
            for v in sorted(left):
                if not any(w in left for w in succ[v]):
                    last.insert(0, v)
                    left.discard(v)
                    moved = True
            for v in sorted(left):
                if not any(w in left for w in pred[v]):
                    first.append(v)
                    left.discard(v)
                    moved = True
        if left:
            v = max(sorted(left), key=lambda v: sum(w in left for w in succ[v]) - sum(w in left for w in pred[v]))
            first.append(v)
            left.discard(v)
    pos = {v: i for i, v in enumerate(first + last)}
    back = []
    for a, b in sorted(edges):
        if pos[b] < pos[a]:
            # the shortest way back from b to a closes the cycle
            prev, todo = {b: None}, [b]
            while todo and a not in prev:
                nxt = []
                for v in todo:
                    for w in succ[v]:
                        if w not in prev:
                            prev[w] = v
                            nxt.append(w)
                todo = nxt
            cyc, v = [], a
            while v is not None:
                cyc.insert(0, v)
                v = prev[v]
            back.append((a, b, [a] + cyc))
    dag = set(edges) - {(a, b) for a, b, _ in back}
    level = {}

    def lev(v):
        if v not in level:
            level[v] = max((lev(b) + 1 for a, b in dag if a == v), default=0)
        return level[v]

    sys.setrecursionlimit(10000)
    for v in mods:
        lev(v)
    files = len(mods)
    lines = sum(m.lines for m in mods.values())
    arch = {}
    for m in mods.values():
        if m.arch:
            arch.setdefault(m.arch, []).append(m.rel)
    out(f"files: {files}, lines: {lines}")
    for a in sorted(arch):
        out(f"files only for {a}: {len(arch[a])} ({', '.join(sorted(arch[a]))})")
    if not arch:
        out("files only for one architecture: 0")
    nlev = max(level.values(), default=-1) + 1
    out(f"levels: {nlev} (0 imports nothing of the crate)")
    for lv in range(nlev - 1, -1, -1):
        ms = sorted(mods[p].rel for p in mods if level[p] == lv)
        out(f"  {lv:2}: {' '.join(ms)}")
    out(f"edges: {len(edges)}")
    if back:
        out(f"cycles: {len(back)} edges point back up:")
        for a, b, cyc in back:
            out(f"  {mods[a].rel} -> {mods[b].rel}   (cycle: {' -> '.join(mods[c].rel for c in cyc)})")
        return 1
    out("cycles: 0")
    return 0


def run(src, verbose=False):
    mods = load(src)
    edges = graph(mods)
    if verbose:
        for a, b in sorted(edges):
            print(f"  edge {mods[a].rel} -> {mods[b].rel}")
    return analyse(mods, edges)


def self_test():
    def tree(files):
        d = tempfile.mkdtemp(prefix="stereo-imports-")
        for rel, body in files.items():
            p = os.path.join(d, rel)
            os.makedirs(os.path.dirname(p), exist_ok=True)
            with open(p, "w") as f:
                f.write(body)
        return d

    quiet = []
    good = tree({
        "lib.rs": "mod base;\nmod stage;\npub use stage::run;\n",
        "base.rs": "pub(crate) const X: u32 = 1; // crate::stage::run in a comment\n",
        "stage/mod.rs": "mod kernel;\nuse crate::base::X;\npub fn run() -> u32 { kernel::k() + X }\n",
        "stage/kernel.rs": "#[cfg(test)]\nmod tests { use super::*; }\npub(crate) fn k() -> u32 { crate::base::X }\n",
    })
    bad = tree({
        "lib.rs": "mod a;\nmod b;\n#[cfg(target_arch = \"x86_64\")]\nmod c;\n",
        "a.rs": "use crate::b::{self, Y};\npub(crate) fn f() -> u32 { b::g() + Y }\n",
        "b.rs": "pub(crate) const Y: u32 = 2;\npub(crate) fn g() -> u32 { super::c::h() }\n",
        "c.rs": "pub(crate) fn h() -> u32 { crate::a::f() }\n",
    })
    ok = True
    mods = load(good)
    e = graph(mods)
    want = {((), ("stage",)), (("stage",), ("stage", "kernel")), (("stage",), ("base",)),
            (("stage", "kernel"), ("base",))}
    if e != want or analyse(mods, e, quiet.append) != 0:
        print(f"self-test: the acyclic tree gave {sorted(e)}")
        ok = False
    mods = load(bad)
    e = graph(mods)
    quiet = []
    if analyse(mods, e, quiet.append) != 1 or not any("cycle:" in q for q in quiet):
        print(f"self-test: the tree with a cycle a -> b -> c -> a passed: {sorted(e)}")
        ok = False
    if not any("x86_64: 1" in q for q in quiet):
        print("self-test: c.rs is not counted as x86_64-only")
        ok = False
    print("self-test: " + ("ok" if ok else "FAILED"))
    return 0 if ok else 1


def main(argv):
    if "--self-test" in argv:
        return self_test()
    verbose = "-v" in argv
    args = [a for a in argv if not a.startswith("-")]
    here = os.path.dirname(os.path.abspath(__file__))
    src = args[0] if args else os.path.join(here, "..", "crates", "stereo", "src")
    return run(os.path.normpath(src), verbose)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
