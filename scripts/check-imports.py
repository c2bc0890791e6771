#!/usr/bin/env python3
"""The workspace's module layering: no import circle, no import that runs back up.

    scripts/check-imports.py            # every crate under crates/ and the firmware
    scripts/check-imports.py -v         # also print each crate's module graph

For each crate, every `crate::`, `super::` and `self::` path in its sources (in `use` items and
inline) is resolved to the module it names. Two rules, checked per crate:

1. **No circle** between sibling modules: group the modules by their parent; within a parent,
   an edge A → B means some file in A (or below it) names something in B (or below it). A
   circle in that graph (Tarjan's strongly connected components) is an error, named with the
   file and line of each edge in it.
2. **Nothing runs back up to the crate root**: a function, type, trait, constant or static
   defined in `lib.rs` / `main.rs` itself may not be named from another module of the crate;
   the root declares modules and re-exports, and shared items live in a module at the bottom
   (e.g. an error type). Type aliases (`pub type Vec3 = …`, the crate's vocabulary) and
   `#[macro_export]` macros (which Rust puts at the root) are exempt.

Its own parse (no rustc): good enough for this code's style (one `use` tree per item, no macros
that expand to paths, modules in files). Exit 1 on any error.
"""
import os
import re
import sys
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

USE_RE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", re.M | re.S)
INLINE_RE = re.compile(r"\b((?:crate|super|self)(?:::[A-Za-z_][A-Za-z0-9_]*)+)")
MOD_RE = re.compile(r"^\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+([A-Za-z_][A-Za-z0-9_]*)\s*;", re.M)
INLINE_MOD_RE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+([A-Za-z_][A-Za-z0-9_]*)\s*\{", re.M)


def strip_comments(text):
    """The source with comments, string and char literals blanked (newlines kept, so that line
    numbers stay right): a small lexer, because `"//"` in a string is not a comment."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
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
        elif c == "r" and re.match(r'r#*"', text[i:]) and not (i and (text[i - 1].isalnum() or text[i - 1] == "_")):
            hashes = re.match(r'r(#*)"', text[i:]).group(1)
            end = text.find('"' + hashes, i + 2 + len(hashes))
            end = n if end < 0 else end + 1 + len(hashes)
            out.append('""' + "\n" * text.count("\n", i, end))
            i = end
        elif c == '"' or (c == "b" and text.startswith('b"', i)):
            j = i + (2 if c == "b" else 1)
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j + 1
        elif c == "'" and re.match(r"'(?:\\.|[^'\\])'", text[i:]):
            m = re.match(r"'(?:\\[^']*|[^'\\])'", text[i:])
            out.append("' '")
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def test_free(text):
    """The text without its `#[cfg(test)] mod tests { … }` block (tests may use anything)."""
    m = re.search(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*mod\s+\w+\s*\{", text)
    if not m:
        return text
    depth, i = 0, m.end() - 1
    while i < len(text):
        if text[i] == "{":
            depth += 1
        elif text[i] == "}":
            depth -= 1
            if depth == 0:
                break
        i += 1
    return text[: m.start()] + "\n" * text[m.start() : i].count("\n") + text[i + 1 :]


def expand_use_tree(tree):
    """`a::{b, c::{d, e}}` → ['a::b', 'a::c::d', 'a::c::e'] (aliases and globs kept as paths)."""
    tree = re.sub(r"\s+as\s+[A-Za-z_]\w*", "", tree)
    tree = re.sub(r"\s+", "", tree)

    def split_top(s):
        parts, depth, cur = [], 0, ""
        for ch in s:
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
            else:
                cur += ch
        if cur:
            parts.append(cur)
        return parts

    def go(prefix, s):
        if "{" in s:
            head, rest = s.split("{", 1)
            inner = rest[: rest.rfind("}")]
            out = []
            for p in split_top(inner):
                out += go(prefix + head, p)
            return out
        return [prefix + s]

    return [p.rstrip(":") for p in go("", tree)]


class Crate:
    def __init__(self, name, src, root_file):
        self.name, self.src, self.root_file = name, src, root_file
        self.files = {}  # module path tuple -> file
        self.inline = set()  # module paths declared inline
        self.collect(root_file, ())
        root = test_free(strip_comments(open(root_file, encoding="utf-8").read()))
        self.root_items = set(re.findall(
            r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:fn|struct|enum|trait|const|static|union)\s+([A-Za-z_]\w*)",
            root, re.M))

    def collect(self, path, modpath):
        self.files[modpath] = path
        text = strip_comments(open(path, encoding="utf-8").read())
        for m in INLINE_MOD_RE.finditer(text):
            self.inline.add(modpath + (m.group(1),))
        base = os.path.dirname(path)
        stem = os.path.splitext(os.path.basename(path))[0]
        if path != self.root_file and stem != "mod":
            base = os.path.join(base, stem)
        for m in MOD_RE.finditer(text):
            name = m.group(1)
            attr = re.search(r'#\[path\s*=\s*"([^"]+)"\]\s*(?:pub\s+)?mod\s+' + name, open(path).read())
            if attr:
                continue  # a #[path] include: outside the crate's tree
            if re.search(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*mod\s+" + name + r"\s*;", text):
                continue  # a test module in its own file: tests may use anything, as inline
            for cand in (os.path.join(base, name + ".rs"), os.path.join(base, name, "mod.rs")):
                if os.path.exists(cand):
                    self.collect(cand, modpath + (name,))
                    break

    def is_module(self, modpath):
        return modpath in self.files or modpath in self.inline

    def resolve(self, modpath, path):
        """The module path a `crate::`/`super::`/`self::` path names (its longest module prefix),
        and whether its last named segment is an item of that module (not a module)."""
        segs = path.split("::")
        if segs[0] == "crate":
            cur, rest = (), segs[1:]
        else:
            cur = modpath
            rest = segs
            while rest and rest[0] in ("super", "self"):
                if rest[0] == "super":
                    cur = cur[:-1]
                rest = rest[1:]
        target = cur
        item = False
        for s in rest:
            if s == "*":
                break
            if self.is_module(target + (s,)):
                target = target + (s,)
            else:
                item = True
                break
        return target, item


def check_crate(crate, verbose):
    errors = []
    edges = defaultdict(list)  # (parent, a, b) -> [(file, line)]
    for modpath, path in crate.files.items():
        raw = open(path, encoding="utf-8").read()
        text = test_free(strip_comments(raw))
        refs = []
        for m in USE_RE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            for p in expand_use_tree(m.group(1)):
                if p.split("::")[0] in ("crate", "super", "self"):
                    refs.append((line, p))
        body = USE_RE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
        for m in INLINE_RE.finditer(body):
            refs.append((body.count("\n", 0, m.start()) + 1, m.group(1)))
        for line, p in refs:
            target, item = crate.resolve(modpath, p)
            where = f"{os.path.relpath(path, ROOT)}:{line}"
            named = [x for x in p.split("::") if x not in ("crate", "super", "self")]
            if target == () and item and modpath != () and named and named[0] in crate.root_items:
                errors.append(f"{where}: `{p}` names an item of the crate root ({os.path.basename(crate.root_file)}): move it into a module at the bottom")
            # sibling edge: the deepest common parent, and the two children under it
            k = 0
            while k < min(len(modpath), len(target)) and modpath[k] == target[k]:
                k += 1
            if k < len(modpath) and k < len(target):
                edges[(modpath[:k], modpath[k], target[k])].append(where)
    graphs = defaultdict(lambda: defaultdict(set))
    for (parent, a, b) in edges:
        graphs[parent][a].add(b)
    for parent, g in graphs.items():
        for scc in tarjan(g):
            if len(scc) > 1:
                names = sorted(scc)
                shown = "::".join(("crate",) + parent)
                detail = []
                for a in names:
                    for b in names:
                        if (parent, a, b) in edges:
                            detail.append(f"    {a} → {b} at {edges[(parent, a, b)][0]}")
                errors.append(f"{crate.name}: import circle among {shown}::{{{', '.join(names)}}}\n" + "\n".join(detail))
        if verbose:
            print(f"{crate.name} {'::'.join(('crate',) + parent)}: " + "; ".join(f"{a} → {sorted(bs)}" for a, bs in sorted(g.items())))
    return errors


def tarjan(g):
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]
    nodes = set(g) | {b for bs in g.values() for b in bs}

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            out.append(comp)

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def crates():
    found = []
    for d in sorted(os.listdir(os.path.join(ROOT, "crates"))) + ["../firmware/cortex-m7", "../."]:
        base = os.path.normpath(os.path.join(ROOT, "crates", d))
        for root_file in ("src/lib.rs", "src/main.rs"):
            p = os.path.join(base, root_file)
            if os.path.exists(p):
                found.append(Crate(os.path.relpath(base, ROOT) + ":" + root_file, os.path.join(base, "src"), p))
    return found


def main():
    verbose = "-v" in sys.argv
    errors = []
    for c in crates():
        errors += check_crate(c, verbose)
    for e in errors:
        print(e)
    if errors:
        print(f"check-imports: {len(errors)} error(s)")
        sys.exit(1)
    print("check-imports: no import circle, nothing runs back up to a crate root")


if __name__ == "__main__":
    main()
