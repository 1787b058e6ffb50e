#!/usr/bin/env python3
"""Checks that the import graph of the workspace's crates (src/ and plugins/*/) has no circle
(issue 35): neither between the modules (files) of one crate, nor between the crates.

    python3 scripts/import-cycles.py [ROOT] [--dot FILE] [--depth K] [--all-refs] [--quiet]
    python3 scripts/import-cycles.py --self-test

ROOT is the workspace (default: the folder above scripts/). Exit status: 0 no circle, 1 a
circle (each printed with where its references are), 2 a usage or input error.

The crates: the root package (its lib src/lib.rs and its bin src/main.rs, two targets, each with
its own module tree) and every workspace member of the root Cargo.toml (`plugins/*`). A crate's
name is its Cargo.toml's [package] name.

The modules: found by following `mod NAME;` declarations from the target's root file, the way
rustc does (`a.rs` or `a/mod.rs` next to a mod-rs file, `dir/stem/a.rs` below a non-mod-rs one,
`#[path = "..."]` relative to the declaring file's folder). Files under src/ that no `mod`
reaches (templates read by `include_str!`, say) are not modules. An inline `mod x { ... }` is a
module for resolving paths (`super::` inside it means the file's module), but its references
count as the file's: the unit of the graph is the file.

What a module references (after the lexer drops every comment, doc comments and intra-doc links
included, and every string, char and raw-string literal):
  * every path of every `use` item, brace groups and `self` in them parsed properly, on any
    number of lines (`use crate::{a::X, b::{self, Y}};` references a, b);
  * every path in code that starts with `crate::`, `self::` or `super::` (`$crate::` in a macro
    body and `pub(in crate::x)` do not count).
Paths are made absolute (`self`, `super`, a child module's name or a name imported in the
module at the head of a use path) and resolved to the deepest module that exists. A name that a
module imports or re-exports (`pub use emo::EmoHooks;` in framework/mod.rs) is followed to where
it comes from, so `use super::EmoHooks;` in framework/meter.rs references framework::emo, not
framework. A glob (`use x::*`) references x.

What does not count:
  * a reference from a module to itself, to one of its ancestors or to one of its descendants:
    a parent declares and re-exports its children, and a child using what its parent defines
    is how Rust nests modules; neither is an import between two files of one level;
  * test code: any item under `#[cfg(test)]` (or `cfg(all(test, ...))`) or `#[test]`, every
    inline `mod tests { ... }`, and every module declared under `#[cfg(test)]`
    (`#[cfg(test)] mod testutil;`), which is left out of the graph altogether;
  * references to other crates (the crate graph below covers them).

The crate graph: crate A -> crate B when A's [dependencies], [build-dependencies] or
[target.*.dependencies] (not [dev-dependencies]) name B, a workspace crate (`workspace = true`,
`package = "..."` renames and `path = "..."` followed).

Circles are the strongly connected components (Tarjan) of more than one node. For each, the
script prints the shortest circle through each of its edges, then each edge with the place of
its references (file:line and the path as written; `--all-refs` prints every place, otherwise
the first and a count). `--depth K` first merges every module into its ancestor at depth K (1:
the rooms of src/, `framework`, `report`, ...), for a coarser check. `--dot FILE` writes the
module graph in Graphviz dot, the edges of circles in red.
"""

import argparse
import collections
import contextlib
import glob
import io
import pathlib
import re
import sys
import tempfile
import textwrap
import tomllib

# ---------------------------------------------------------------------------------------------
# Lexer: tokens with line numbers; comments dropped, literals kept as single tokens.

IDENT_RE = re.compile(r"(?:r#)?[A-Za-z_\u0080-\U0010ffff][A-Za-z0-9_\u0080-\U0010ffff]*")
RAW_STR_RE = re.compile(r'(?:b|c)?r(#*)"')
NUM_RE = re.compile(r"[0-9][0-9A-Za-z_]*")


class Tok:
    __slots__ = ("kind", "val", "line")

    def __init__(self, kind, val, line):
        self.kind, self.val, self.line = kind, val, line

    def __repr__(self):
        return f"{self.kind}:{self.val}@{self.line}"


def lex(text):
    toks, i, n, line = [], 0, len(text), 1
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
        elif c.isspace():
            i += 1
        elif text.startswith("//", i):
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
                    line += text[j] == "\n"
                    j += 1
            i = j
        elif (m := RAW_STR_RE.match(text, i)) and (i == 0 or not _ident_char(text[i - 1])):
            close = '"' + m.group(1)
            j = text.find(close, m.end())
            j = n if j < 0 else j
            val = text[m.end() : j]
            toks.append(Tok("str", val, line))
            line += val.count("\n")
            i = j + len(close)
        elif c == '"' or (c in "bc" and text[i + 1 : i + 2] == '"' and not _prev_ident(text, i)):
            j = i + 1 if c == '"' else i + 2
            start = j
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            val = text[start:j]
            toks.append(Tok("str", val, line))
            line += val.count("\n")
            i = j + 1
        elif c == "'" or (c == "b" and text[i + 1 : i + 2] == "'" and not _prev_ident(text, i)):
            q = i if c == "'" else i + 1
            if text[q + 1 : q + 2] == "\\":
                j = q + 3
                while j < n and text[j] != "'":
                    j += 1
                toks.append(Tok("char", text[q + 1 : j], line))
                i = j + 1
            elif text[q + 2 : q + 3] == "'":
                toks.append(Tok("char", text[q + 1], line))
                i = q + 3
            else:  # a lifetime or a label
                m = IDENT_RE.match(text, q + 1)
                end = m.end() if m else q + 1
                toks.append(Tok("life", text[q:end], line))
                i = end
        elif m := IDENT_RE.match(text, i):
            val = m.group(0)
            toks.append(Tok("id", val[2:] if val.startswith("r#") else val, line))
            i = m.end()
        elif m := NUM_RE.match(text, i):
            toks.append(Tok("num", m.group(0), line))
            i = m.end()
        elif text.startswith("::", i):
            toks.append(Tok("p", "::", line))
            i += 2
        else:
            toks.append(Tok("p", c, line))
            i += 1
    return toks


def _ident_char(ch):
    return ch.isalnum() or ch == "_"


def _prev_ident(text, i):
    return i > 0 and _ident_char(text[i - 1])


# ---------------------------------------------------------------------------------------------
# Module trees.


class Module:
    def __init__(self, path, file, owner=None, parent=None):
        self.path = path  # tuple of names, () for the crate root
        self.file = file  # the file it is written in
        self.owner = owner or self  # the file module (itself unless inline)
        self.parent = parent
        self.children = {}  # name -> Module (test-only modules left out)
        self.imports = {}  # name -> (scope Module, segments): module-level `use` items

    def name(self):
        return "::".join(self.path) or "crate"


class Ref:
    __slots__ = ("scope", "segs", "file", "line", "text", "in_use")

    def __init__(self, scope, segs, file, line, text, in_use):
        self.scope, self.segs, self.file, self.line = scope, segs, file, line
        self.text, self.in_use = text, in_use


ITEM_KEYWORDS = {
    "fn", "impl", "struct", "enum", "trait", "mod", "use", "const", "static", "type", "union",
    "macro_rules", "extern", "unsafe", "async", "auto", "default",
}  # fmt: skip
ITEM_ENDS_AT_SEMI = {"use", "const", "static", "type", "let", "extern"}
CLOSE = {"(": ")", "[": "]", "{": "}"}


def cfg_is_test(attr):
    """Whether the attribute's tokens (inside `#[...]`) make its item test-only."""
    vals = [t.val for t in attr]
    if vals == ["test"]:
        return True
    if len(vals) < 4 or vals[0] != "cfg" or vals[1] != "(":
        return False

    def test_only(k):  # the predicate starting at vals[k] -> (test-only?, next index)
        if vals[k] == "test":
            return True, k + 1
        if vals[k] in ("all", "any", "not") and k + 1 < len(vals) and vals[k + 1] == "(":
            op, k, results = vals[k], k + 2, []
            while k < len(vals) and vals[k] != ")":
                r, k = test_only(k)
                results.append(r)
                if k < len(vals) and vals[k] == ",":
                    k += 1
            k += 1
            if op == "all":
                return any(results), k
            if op == "any":
                return bool(results) and all(results), k
            return False, k
        # feature = "x" and the like
        depth = 0
        while k < len(vals) and not (depth == 0 and vals[k] in (",", ")")):
            depth += vals[k] == "("
            depth -= vals[k] == ")"
            k += 1
        return False, k

    return test_only(2)[0]


class Crate:
    """One target (lib or bin) of one package: its module tree and its references."""

    def __init__(self, package, label, root_file, src_dir):
        self.package, self.label, self.src_dir = package, label, src_dir
        self.root = Module((), root_file)
        self.modules = [self.root]  # file modules and inline ones
        self.refs = []
        self.warnings = []
        self.seen_files = {root_file.resolve()}
        self._parse_file(self.root, is_mod_rs=True)

    def file_modules(self):
        return [m for m in self.modules if m.owner is m]

    # --- parsing one file

    def _parse_file(self, module, is_mod_rs):
        try:
            text = module.file.read_text(encoding="utf-8")
        except OSError as e:
            self.warnings.append(f"{module.file}: cannot read: {e}")
            return
        toks = lex(text)
        base_dir = module.file.parent
        child_dir = base_dir if is_mod_rs else base_dir / module.file.stem
        self._walk(toks, 0, len(toks), module, child_dir, base_dir)

    def _walk(self, toks, i, end, scope, child_dir, base_dir):
        """Walks toks[i:end] in module `scope` (its outline children live in child_dir)."""
        path_attr, pending_test, depth = None, False, 0
        while i < end:
            t = toks[i]
            if t.kind == "p" and t.val in ("{", "}"):
                depth += 1 if t.val == "{" else -1
            if t.val == "#" and t.kind == "p":
                inner = i + 1 < end and toks[i + 1].val == "!"
                k = i + 2 if inner else i + 1
                if k < end and toks[k].val == "[":
                    close = self._match(toks, k, end)
                    attr = toks[k + 1 : close]
                    if cfg_is_test(attr):
                        if inner and scope.owner is scope and scope.parent is not None:
                            # `#![cfg(test)]` on top of a file: the module is test-only.
                            self._drop(scope)
                            return end
                        pending_test = True
                    elif len(attr) == 3 and attr[0].val == "path" and attr[1].val == "=":
                        path_attr = attr[2].val
                    i = close + 1
                    continue
            if pending_test:
                i = self._skip_item(toks, i, end)
                pending_test, path_attr = False, None
                continue
            # A module declaration: [pub[(...)]] mod NAME ; | {
            j = self._skip_vis(toks, i, end)
            if (
                j + 1 < end
                and toks[j].val == "mod"
                and toks[j + 1].kind == "id"
                and (j == i or toks[i].val == "pub")
            ):
                name = toks[j + 1].val
                nxt = toks[j + 2] if j + 2 < end else None
                if nxt is not None and nxt.val == ";":
                    self._outline_mod(scope, name, child_dir, base_dir, path_attr, toks[j + 1])
                    i, path_attr = j + 3, None
                    continue
                if nxt is not None and nxt.val == "{":
                    close = self._match(toks, j + 2, end)
                    if name != "tests":
                        child = Module(scope.path + (name,), scope.file, scope.owner, scope)
                        scope.children[name] = child
                        self.modules.append(child)
                        self._walk(toks, j + 3, close, child, child_dir / name, base_dir)
                    i, path_attr = close + 1, None
                    continue
            path_attr = None
            if t.kind == "id" and t.val == "use" and not (i > 0 and toks[i - 1].val == "$"):
                i = self._use_item(toks, i + 1, end, scope, module_level=depth == 0)
                continue
            if (
                t.kind == "id"
                and t.val in ("crate", "self", "super")
                and i + 1 < end
                and toks[i + 1].val == "::"
                and not (i > 0 and toks[i - 1].val in ("::", "$", "in"))
            ):
                segs, i = self._path(toks, i, end)
                self.refs.append(
                    Ref(scope, segs, scope.file, t.line, "::".join(segs), in_use=False)
                )
                continue
            i += 1
        return end

    def _drop(self, module):
        if module.parent is not None:
            module.parent.children.pop(module.path[-1], None)
        self.modules = [m for m in self.modules if m.owner is not module]
        self.refs = [r for r in self.refs if r.scope.owner is not module]

    @staticmethod
    def _match(toks, k, end):
        """The index of the bracket closing the one at toks[k]."""
        opener, closer, depth = toks[k].val, CLOSE[toks[k].val], 0
        for j in range(k, end):
            v = toks[j].val
            if toks[j].kind != "p":
                continue
            if v == opener:
                depth += 1
            elif v == closer:
                depth -= 1
                if depth == 0:
                    return j
        return end - 1

    @staticmethod
    def _skip_vis(toks, i, end):
        if i < end and toks[i].val == "pub":
            i += 1
            if i < end and toks[i].val == "(":
                i = Crate._match(toks, i, end) + 1
        return i

    def _skip_item(self, toks, i, end):
        """The index after the item (or field, arm, statement) starting at toks[i]."""
        while i < end and toks[i].val == "#":  # further attributes
            k = i + 1 + (i + 1 < end and toks[i + 1].val == "!")
            if k < end and toks[k].val == "[":
                i = self._match(toks, k, end) + 1
            else:
                break
        j = self._skip_vis(toks, i, end)
        first = toks[j].val if j < end else ""
        is_item = first in ITEM_KEYWORDS or first in ITEM_ENDS_AT_SEMI
        ends_at_semi = first in ITEM_ENDS_AT_SEMI
        depth, k = 0, i
        while k < end:
            v = toks[k].val if toks[k].kind == "p" else None
            if v in ("(", "[", "{"):
                depth += 1
            elif v in (")", "]", "}"):
                if depth == 0:
                    return k  # the enclosing block ends: the item ended before
                depth -= 1
                if depth == 0 and v == "}" and not ends_at_semi:
                    if k + 1 < end and toks[k + 1].val in (";", ","):
                        return k + 2
                    return k + 1
            elif depth == 0 and v == ";":
                return k + 1
            elif depth == 0 and v == "," and not is_item:
                return k + 1
            k += 1
        return end

    def _outline_mod(self, scope, name, child_dir, base_dir, path_attr, tok):
        if path_attr is not None:
            if scope.owner is scope:
                candidates = [base_dir / path_attr]
            else:  # inside an inline module: below the folder its name gives
                candidates = [child_dir / path_attr]
            is_mod_rs = True  # a #[path] file's children go next to it
        else:
            candidates = [child_dir / f"{name}.rs", child_dir / name / "mod.rs"]
            is_mod_rs = None
        found = [c for c in candidates if c.is_file()]
        if not found:
            self.warnings.append(f"{scope.file}:{tok.line}: `mod {name};` has no file")
            return
        file = found[0]
        if file.resolve() in self.seen_files:
            return
        self.seen_files.add(file.resolve())
        child = Module(scope.path + (name,), file, None, scope)
        scope.children[name] = child
        self.modules.append(child)
        if is_mod_rs is None:
            is_mod_rs = file.name == "mod.rs"
        self._parse_file(child, is_mod_rs)

    @staticmethod
    def _path(toks, i, end):
        segs = [toks[i].val]
        i += 1
        while i + 1 < end and toks[i].val == "::" and toks[i + 1].kind == "id":
            segs.append(toks[i + 1].val)
            i += 2
        return segs, i

    def _use_item(self, toks, i, end, scope, module_level):
        """Parses the use tree from toks[i] to its `;`; records references and imports."""
        semi = i
        depth = 0
        while semi < end:
            v = toks[semi].val if toks[semi].kind == "p" else None
            if v == "{":
                depth += 1
            elif v == "}":
                depth -= 1
            elif v == ";" and depth == 0:
                break
            semi += 1
        leaves = []  # (segments, alias, glob, line)

        def tree(k, prefix):
            if k < semi and toks[k].val == "::":  # `use ::std::...`
                k += 1
            segs = list(prefix)
            line = toks[k].line if k < semi else toks[i].line
            while k < semi:
                t = toks[k]
                if t.kind == "id":
                    segs.append(t.val)
                    k += 1
                    if k < semi and toks[k].val == "::":
                        k += 1
                        continue
                    alias = None
                    if k + 1 < semi and toks[k].val == "as":
                        alias = toks[k + 1].val
                        k += 2
                    if segs[-1] == "self" and len(segs) > 1:
                        segs.pop()  # `a::{self}` is `a`
                    leaves.append((segs, alias, False, line))
                    return k
                if t.val == "*":
                    leaves.append((segs, None, True, line))
                    return k + 1
                if t.val == "{":
                    k += 1
                    while k < semi and toks[k].val != "}":
                        k = tree(k, segs)
                        if k < semi and toks[k].val == ",":
                            k += 1
                    return k + 1
                return semi  # something else (`$crate` in a macro): not a path of this crate
            return k

        k = i
        while k < semi:
            k = tree(k, [])
            if k < semi and toks[k].val == ",":
                k += 1
        for segs, alias, is_glob, line in leaves:
            if not segs:
                continue
            text = "::".join(segs) + ("::*" if is_glob else "")
            self.refs.append(Ref(scope, segs, scope.file, line, text, True))
            if not module_level:
                continue  # a `use` in a function body imports nothing into the module
            name = alias or segs[-1]
            if not is_glob and name != "_":
                scope.imports[name] = (scope, segs)
        return semi + 1

    # --- resolution

    def absolute(self, scope, segs, in_use, seen=None):
        """The absolute path (tuple) of segs written in scope, or None when outside the crate."""
        head = segs[0]
        if head == "crate":
            base, rest = (), segs[1:]
        elif head in ("self", "super"):
            m, k = scope, 0
            if segs[0] == "self":
                k = 1
            while k < len(segs) and segs[k] == "super":
                if m.parent is None:
                    return None
                m, k = m.parent, k + 1
            base, rest = m.path, segs[k:]
        elif not in_use:
            return None
        elif head in scope.children:
            base, rest = scope.path + (head,), segs[1:]
        elif head in scope.imports:
            seen = seen or set()
            key = (id(scope), head)
            if key in seen:
                return None
            seen.add(key)
            s2, segs2 = scope.imports[head]
            if segs2 == segs[:1]:
                return None
            inner = self.absolute(s2, segs2, True, seen)
            if inner is None:
                return None
            base, rest = inner, segs[1:]
        else:
            return None  # another crate, std, or an enum's variants
        return tuple(base) + tuple(rest)

    def module_of(self, path, depth=0):
        """The deepest module on the absolute path, following imports and re-exports."""
        m = self.root
        for k, seg in enumerate(path):
            if seg in m.children:
                m = m.children[seg]
                continue
            if seg in m.imports and depth < 16:
                s2, segs2 = m.imports[seg]
                target = self.absolute(s2, segs2, True)
                if target is not None and target != m.path + (seg,):
                    return self.module_of(tuple(target) + tuple(path[k + 1 :]), depth + 1)
            break
        return m

    def edges(self, depth=None):
        """{(src, dst): [Ref, ...]} between file modules (names; merged at `depth` if given)."""
        out = collections.defaultdict(list)
        for r in self.refs:
            target = self.absolute(r.scope, r.segs, r.in_use)
            if target is None:
                continue
            src, dst = r.scope.owner.path, self.module_of(target).owner.path
            if depth is not None:
                src, dst = src[:depth], dst[:depth]
            if src[: len(dst)] == dst or dst[: len(src)] == src:
                continue  # itself, an ancestor or a descendant
            out[(src, dst)].append(r)
        return out


# ---------------------------------------------------------------------------------------------
# The workspace.


class Package:
    def __init__(self, dir_, manifest):
        self.dir, self.manifest = dir_, manifest
        self.name = manifest["package"]["name"]
        self.ident = self.name.replace("-", "_")


def load_workspace(root):
    root = pathlib.Path(root)
    with open(root / "Cargo.toml", "rb") as f:
        top = tomllib.load(f)
    packages = []
    if "package" in top:
        packages.append(Package(root, top))
    ws = top.get("workspace", {})
    excluded = {(root / e).resolve() for e in ws.get("exclude", [])}
    for pattern in ws.get("members", []):
        for d in sorted(glob.glob(str(root / pattern))):
            d = pathlib.Path(d)
            if d.resolve() in excluded or not (d / "Cargo.toml").is_file():
                continue
            if d.resolve() == root.resolve():
                continue
            with open(d / "Cargo.toml", "rb") as f:
                packages.append(Package(d, tomllib.load(f)))
    return root, top, packages


def crate_deps(root, top, packages):
    """{package name: [(dependency's package name, the table it is in)]}, workspace crates only."""
    by_name = {p.name: p for p in packages}
    by_dir = {p.dir.resolve(): p for p in packages}
    ws_deps = top.get("workspace", {}).get("dependencies", {})

    def target_of(pkg, key, spec):
        if isinstance(spec, dict) and spec.get("workspace"):
            ws_spec = ws_deps.get(key, {})
            spec = dict(ws_spec) if isinstance(ws_spec, dict) else {}
            base = root
        else:
            base = pkg.dir
        if not isinstance(spec, dict):
            spec = {}
        if "path" in spec:
            p = by_dir.get((base / spec["path"]).resolve())
            if p is not None:
                return p.name
        name = spec.get("package", key)
        return name if name in by_name else None

    out = {}
    for p in packages:
        tables = [("dependencies", p.manifest.get("dependencies", {}))]
        tables.append(("build-dependencies", p.manifest.get("build-dependencies", {})))
        for cfg, t in p.manifest.get("target", {}).items():
            tables.append((f"target.{cfg}.dependencies", t.get("dependencies", {})))
            tables.append((f"target.{cfg}.build-dependencies", t.get("build-dependencies", {})))
        deps = []
        for table, entries in tables:
            for key, spec in entries.items():
                name = target_of(p, key, spec)
                if name is not None and name != p.name:
                    deps.append((name, table))
        out[p.name] = deps
    return out


def crates_of(packages):
    crates = []
    for p in packages:
        src = p.dir / "src"
        lib = p.manifest.get("lib", {}).get("path")
        lib_file = p.dir / lib if lib else src / "lib.rs"
        if lib_file.is_file():
            crates.append(Crate(p, p.name, lib_file, src))
        bins = list(p.manifest.get("bin", []))
        bin_files = {(p.dir / b["path"]).resolve(): b.get("name", p.name) for b in bins if "path" in b}
        if (src / "main.rs").is_file() and (src / "main.rs").resolve() not in bin_files:
            bin_files[(src / "main.rs").resolve()] = p.name
        for b in bins:
            if "path" not in b and (src / "bin" / f"{b['name']}.rs").is_file():
                bin_files[(src / "bin" / f"{b['name']}.rs").resolve()] = b["name"]
        for f, name in sorted(bin_files.items()):
            if f.is_file():
                crates.append(Crate(p, f"{p.name} (bin {name})", f, src))
    return crates


# ---------------------------------------------------------------------------------------------
# Graphs.


def sccs(nodes, edges):
    """Tarjan's strongly connected components (iterative), each a sorted list."""
    succ = collections.defaultdict(list)
    for a, b in edges:
        succ[a].append(b)
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for start in sorted(nodes):
        if start in index:
            continue
        work = [(start, iter(sorted(succ[start])))]
        index[start] = low[start] = counter[0]
        counter[0] += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(succ[w]))))
                    advanced = True
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                out.append(sorted(comp))
    return out


def shortest_path(succ, src, dst, allowed):
    prev, queue = {src: None}, collections.deque([src])
    while queue:
        v = queue.popleft()
        if v == dst:
            path = []
            while v is not None:
                path.append(v)
                v = prev[v]
            return path[::-1]
        for w in sorted(succ[v]):
            if w in allowed and w not in prev:
                prev[w] = v
                queue.append(w)
    return None


def circles(comp, edges):
    """The shortest circle through each edge of the component, deduplicated, shortest first."""
    members = set(comp)
    inner = sorted((a, b) for a, b in edges if a in members and b in members)
    succ = collections.defaultdict(list)
    for a, b in inner:
        succ[a].append(b)
    found = {}
    for a, b in inner:
        back = shortest_path(succ, b, a, members)
        if back is None:
            continue
        cyc = [a] + back  # a -> b -> ... -> a
        ring = cyc[:-1]
        k = ring.index(min(ring))
        key = tuple(ring[k:] + ring[:k])
        found[key] = key + (key[0],)
    return sorted(found.values(), key=lambda c: (len(c), c)), inner


# ---------------------------------------------------------------------------------------------
# The check.


class Result:
    def __init__(self):
        self.crates = []  # Crate
        self.graphs = {}  # crate label -> (nodes, {(a, b): [Ref]})
        self.module_sccs = []  # (crate label, [node, ...])
        self.crate_edges = {}  # (a, b) -> table
        self.crate_sccs = []
        self.warnings = []


def analyse(root, depth=None):
    root, top, packages = load_workspace(root)
    res = Result()
    res.crates = crates_of(packages)
    for c in res.crates:
        res.warnings += c.warnings
        nodes = sorted({m.path[:depth] if depth else m.path for m in c.file_modules()})
        edges = c.edges(depth)
        res.graphs[c.label] = (nodes, edges)
        for comp in sccs(nodes, edges):
            if len(comp) > 1:
                res.module_sccs.append((c.label, comp))
    deps = crate_deps(root, top, packages)
    for a, lst in deps.items():
        for b, table in lst:
            res.crate_edges.setdefault((a, b), table)
    res.crate_sccs = [c for c in sccs([p.name for p in packages], res.crate_edges) if len(c) > 1]
    return root, res


def name(path):
    return "::".join(path) or "crate"


def rel(root, file):
    try:
        return str(pathlib.Path(file).resolve().relative_to(pathlib.Path(root).resolve()))
    except ValueError:
        return str(file)


def report(root, res, all_refs=False):
    lines = []
    for label, comp in res.module_sccs:
        _, edges = res.graphs[label]
        cycs, inner = circles(comp, edges)
        lines.append(f"crate {label}: {len(comp)} modules in a circle: " + ", ".join(map(name, comp)))
        for cyc in cycs:
            lines.append(f"crate {label}: " + " -> ".join(map(name, cyc)))
        lines.append("  where (edge: file:line `path as written`):")
        for a, b in inner:
            refs = sorted(edges[(a, b)], key=lambda r: (str(r.file), r.line))
            shown = refs if all_refs else refs[:1]
            places = [f"{rel(root, r.file)}:{r.line} `{r.text}`" for r in shown]
            more = f" (+{len(refs) - 1} more)" if not all_refs and len(refs) > 1 else ""
            lines.append(f"    {name(a)} -> {name(b)}: {places[0]}{more}")
            lines += [f"      {p}" for p in places[1:]]
    for comp in res.crate_sccs:
        lines.append("crates in a circle: " + " -> ".join(comp + [comp[0]]))
        members = set(comp)
        for (a, b), table in sorted(res.crate_edges.items()):
            if a in members and b in members:
                lines.append(f"    {a} -> {b}: [{table}] of {a}'s Cargo.toml")
    return lines


def write_dot(path, res):
    red = set()
    for label, comp in res.module_sccs:
        members = set(comp)
        for a, b in res.graphs[label][1]:
            if a in members and b in members:
                red.add((label, a, b))
    out = ["digraph imports {", "  rankdir=LR;", "  node [shape=box, fontsize=10];"]
    for k, c in enumerate(res.crates):
        nodes, edges = res.graphs[c.label]
        out.append(f'  subgraph cluster_{k} {{ label="{c.label}";')
        for n in nodes:
            out.append(f'    "{c.label}/{name(n)}" [label="{name(n)}"];')
        out.append("  }")
        for a, b in sorted(edges):
            colour = ' [color=red, penwidth=2]' if (c.label, a, b) in red else ""
            out.append(f'  "{c.label}/{name(a)}" -> "{c.label}/{name(b)}"{colour};')
    out.append("}")
    pathlib.Path(path).write_text("\n".join(out) + "\n")


def run(argv):
    ap = argparse.ArgumentParser(
        description="Circles in the import graph of the workspace's crates (issue 35)."
    )
    ap.add_argument("root", nargs="?", default=str(pathlib.Path(__file__).resolve().parent.parent))
    ap.add_argument("--dot", metavar="FILE", help="write the module graph in Graphviz dot")
    ap.add_argument("--depth", type=int, help="merge modules into their ancestor at this depth")
    ap.add_argument("--all-refs", action="store_true", help="every reference of a circle's edges")
    ap.add_argument("--quiet", action="store_true", help="print circles only, no summary line")
    ap.add_argument("--self-test", action="store_true", help="check the script on made-up crates")
    args = ap.parse_args(argv)
    if args.self_test:
        return self_test()
    if not (pathlib.Path(args.root) / "Cargo.toml").is_file():
        print(f"import-cycles: no Cargo.toml in {args.root}", file=sys.stderr)
        return 2
    root, res = analyse(args.root, args.depth)
    for w in res.warnings:
        print(f"import-cycles: warning: {w}", file=sys.stderr)
    if args.dot:
        write_dot(args.dot, res)
    lines = report(root, res, args.all_refs)
    for line in lines:
        print(line)
    n_modules = sum(len(g[0]) for g in res.graphs.values())
    n_edges = sum(len(g[1]) for g in res.graphs.values())
    n_packages = len({c.package.name for c in res.crates})
    if lines:
        if not args.quiet:
            n = len(res.module_sccs) + len(res.crate_sccs)
            print(f"import-cycles: {n} circle(s) in {n_packages} crates, {n_modules} modules, {n_edges} edges")
        return 1
    if not args.quiet:
        print(f"import-cycles: no circle in {n_packages} crates, {n_modules} modules, {n_edges} edges")
    return 0


# ---------------------------------------------------------------------------------------------
# Self-test: made-up crates with known circles.

FAKE = {
    "Cargo.toml": """
        [workspace]
        members = ["plugins/*"]
        [workspace.dependencies]
        t-c1 = { path = "plugins/c1" }
        t-c2 = { path = "plugins/c2" }
        [package]
        name = "t-root"
        version = "0.1.0"
        [dependencies]
        t-c1.workspace = true
        """,
    "src/lib.rs": "pub mod alone;\n",
    "src/alone.rs": "pub fn f() {}\n",
    "src/main.rs": "fn main() { t_root::alone::f() }\n",
    # A circle through a `use` in one file and a bare path in code in the other.
    "plugins/basic/Cargo.toml": '[package]\nname = "t-basic"\nversion = "0.1.0"\n',
    "plugins/basic/src/lib.rs": "mod a;\nmod b;\npub use a::X;\n",
    "plugins/basic/src/a.rs": """
        pub struct X;
        pub fn f() {
            let _ = crate::b::g();
        }
        """,
    "plugins/basic/src/b.rs": """
        use crate::a::X;
        pub fn g() -> X { X }
        """,
    # `super::` between siblings, one through the parent's re-export; a #[path] module;
    # an inline module whose `super::super::` is the crate root.
    "plugins/sup/Cargo.toml": '[package]\nname = "t-sup"\nversion = "0.1.0"\n',
    "plugins/sup/src/lib.rs": """
        pub mod p;
        #[path = "elsewhere/placed.rs"]
        mod placed;
        mod quiet {
            mod deeper {
                use super::super::p::Q;
            }
        }
        """,
    "plugins/sup/src/p/mod.rs": "mod q;\nmod r;\npub use q::Q;\n",
    "plugins/sup/src/p/q.rs": """
        use super::r::R;
        pub struct Q(R);
        pub fn h() { crate::placed::k() }
        """,
    "plugins/sup/src/p/r.rs": """
        use super::Q;
        pub struct R;
        """,
    "plugins/sup/src/elsewhere/placed.rs": "pub fn k() { let _ = crate::p::Q; }\n",
    # Brace groups over several lines, `self` in a group, an alias, a glob.
    "plugins/brace/Cargo.toml": '[package]\nname = "t-brace"\nversion = "0.1.0"\n',
    "plugins/brace/src/lib.rs": "mod x;\nmod y;\nmod z;\nmod w;\n",
    "plugins/brace/src/x.rs": """
        use crate::{
            y::{Y1,
                Y2},
            z::{self, Z as Zed},
        };
        pub fn k() {}
        """,
    "plugins/brace/src/y.rs": "pub struct Y1;\npub struct Y2;\npub fn h() { crate::x::k() }\n",
    "plugins/brace/src/z.rs": "pub struct Z;\n",
    "plugins/brace/src/w.rs": """
        use crate::z::*;
        mod inner {
            pub fn f() {
                super::super::y::h()
            }
        }
        """,
    # Paths in comments, doc comments, strings and raw strings do not count.
    "plugins/doc/Cargo.toml": '[package]\nname = "t-doc"\nversion = "0.1.0"\n',
    "plugins/doc/src/lib.rs": "mod m;\nmod n;\n",
    "plugins/doc/src/m.rs": '''
        //! Module docs naming [`crate::n::N`].
        /// See [`crate::n::N`] and `use crate::n::N;`.
        pub struct M<'a>(&'a str);
        /* a block comment: crate::n::N /* nested: crate::n::N */ still: crate::n::N */
        pub fn s() -> (&'static str, &'static str, char, char) {
            ("crate::n::N \\" use crate::n::N;", r#"crate::n::N "quoted""#, '"', '\\'')
        }
        ''',
    "plugins/doc/src/n.rs": "use crate::m::M;\npub struct N;\npub fn t(_: M) {}\n",
    # Test code does not count: `mod tests`, #[cfg(test)] items, a #[cfg(test)] module file.
    "plugins/tst/Cargo.toml": """
        [package]
        name = "t-tst"
        version = "0.1.0"
        [dependencies]
        t-doc = { path = "../doc" }
        """,
    "plugins/tst/src/lib.rs": "mod u;\nmod v;\n#[cfg(test)]\nmod testutil;\n",
    "plugins/tst/src/u.rs": """
        pub fn u() {}
        #[cfg(test)]
        use crate::testutil::helper;
        #[cfg(all(test, feature = "x"))]
        fn only_in_tests() { crate::v::V; }
        #[cfg(test)]
        mod tests {
            use crate::v::V;
        }
        """,
    "plugins/tst/src/v.rs": """
        use crate::u::u;
        pub struct V;
        #[cfg(test)]
        mod more {
            use crate::u::u;
        }
        """,
    "plugins/tst/src/testutil.rs": "use crate::v::V;\npub fn helper() {}\n",
    # A crate circle through [dependencies]; a [dev-dependencies] back edge does not count.
    "plugins/c1/Cargo.toml": """
        [package]
        name = "t-c1"
        version = "0.1.0"
        [dependencies]
        t-c2.workspace = true
        """,
    "plugins/c1/src/lib.rs": "",
    "plugins/c2/Cargo.toml": """
        [package]
        name = "t-c2"
        version = "0.1.0"
        [target.'cfg(unix)'.dependencies]
        t-c1 = { path = "../c1" }
        """,
    "plugins/c2/src/lib.rs": "",
}


def self_test():
    failures = []

    def check(what, got, want):
        if got != want:
            failures.append(f"{what}: got {got!r}, want {want!r}")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for path, text in FAKE.items():
            f = tmp / path
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(textwrap.dedent(text).lstrip("\n"))
        # t-doc dev-depends on t-tst, which depends on t-doc: no crate circle.
        doc = tmp / "plugins/doc/Cargo.toml"
        doc.write_text(doc.read_text() + '[dev-dependencies]\nt-tst = { path = "../tst" }\n')

        _, res = analyse(tmp)
        check("warnings", res.warnings, [])
        got = sorted((label, tuple(map(name, comp))) for label, comp in res.module_sccs)
        want = [
            ("t-basic", ("a", "b")),
            ("t-brace", ("x", "y")),
            ("t-sup", ("p::q", "p::r", "placed")),
        ]
        check("module circles", got, want)
        check("crate circles", res.crate_sccs, [["t-c1", "t-c2"]])

        def edge_set(label):
            return sorted((name(a), name(b)) for a, b in res.graphs[label][1])

        check("t-basic edges", edge_set("t-basic"), [("a", "b"), ("b", "a")])
        where = [(r.file.name, r.line, r.text) for r in res.graphs["t-basic"][1][(("a",), ("b",))]]
        check("t-basic a -> b evidence", where, [("a.rs", 3, "crate::b::g")])
        check(
            "t-sup edges",
            edge_set("t-sup"),
            [("p::q", "p::r"), ("p::q", "placed"), ("p::r", "p::q"), ("placed", "p::q")],
        )
        check(
            "t-brace edges",
            edge_set("t-brace"),
            [("w", "y"), ("w", "z"), ("x", "y"), ("x", "z"), ("y", "x")],
        )
        lines = sorted({r.line for r in res.graphs["t-brace"][1][(("x",), ("y",))]})
        check("t-brace x -> y lines", lines, [2, 3])
        check("t-doc edges", edge_set("t-doc"), [("n", "m")])
        check("t-tst edges", edge_set("t-tst"), [("v", "u")])
        check("t-tst modules", res.graphs["t-tst"][0], [(), ("u",), ("v",)])
        check("t-root edges", edge_set("t-root"), [])
        check("t-root bin", "t-root (bin t-root)" in res.graphs, True)

        out = report(tmp, res)
        check("report line", "crate t-basic: a -> b -> a" in out, True)
        check("report t-sup 1", "crate t-sup: p::q -> p::r -> p::q" in out, True)
        check("report t-sup 2", "crate t-sup: p::q -> placed -> p::q" in out, True)
        check("report evidence", any("a -> b: plugins/basic/src/a.rs:3" in x for x in out), True)
        with contextlib.redirect_stdout(io.StringIO()):
            check("exit status with circles", run([str(tmp), "--quiet"]), 1)
        check("crate circle line", "crates in a circle: t-c1 -> t-c2 -> t-c1" in out, True)

        # Cut every circle and the check passes.
        (tmp / "plugins/basic/src/a.rs").write_text("pub struct X;\n")
        (tmp / "plugins/brace/src/y.rs").write_text("pub struct Y1;\npub struct Y2;\n")
        (tmp / "plugins/sup/src/p/r.rs").write_text("pub struct R;\n")
        (tmp / "plugins/sup/src/elsewhere/placed.rs").write_text("pub fn k() {}\n")
        (tmp / "plugins/c2/Cargo.toml").write_text('[package]\nname = "t-c2"\nversion = "0.1.0"\n')
        _, res = analyse(tmp)
        check("after the cuts", (res.module_sccs, res.crate_sccs), ([], []))
        dot = tmp / "g.dot"
        with contextlib.redirect_stdout(io.StringIO()) as quiet:
            check("exit status without circles", run([str(tmp), "--quiet", "--dot", str(dot)]), 0)
        check("--quiet prints nothing", quiet.getvalue(), "")
        check("dot file", dot.read_text().startswith("digraph imports {"), True)

    # The lexer on its own.
    toks = [t.val for t in lex("'a' 'b '\\n' b'x' r\"crate::q\" x // crate::y\n'static")]
    check("lexer", toks, ["a", "'b", "\\n", "x", "crate::q", "x", "'static"])

    for f in failures:
        print(f"import-cycles self-test: FAIL {f}", file=sys.stderr)
    if failures:
        return 1
    print("import-cycles self-test: ok")
    return 0


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
