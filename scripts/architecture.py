#!/usr/bin/env python3
"""The house's map, from the code's real imports.

Reads every Rust file of the core (crates/swayfit-core/src), the service
(src/) and the Python binding (python/src), resolves each `crate::`,
`super::` and `swayfit::` path to the file that defines it, and checks:

- every import between rooms runs downward (FLOORS below);
- at most MAX_CIRCLES circles of files that import each other;
- no file over MAX_FILE_LINES lines (the simulation kernel excepted).

`--write docs/architecture.md` regenerates the map between its markers;
`--check docs/architecture.md` (CI) fails when a rule is broken or the
committed map is not the code's.
"""

import collections
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Each room's floor: a room imports only rooms on lower floors.
FLOORS = {
    "model": 0, "measures": 0,
    "spectral": 1, "recording": 1,
    "fit": 2,
    "norms": 3,
    "report": 4,
    "request": 5,
    "jobs": 6,
    "api": 7,
    "cli": 8,
}
# What each room is, for the map.
ROOMS = {
    "model": "§1–5: the body, the controller's parameters, the noise, the simulation kernel",
    "measures": "§6–7: the sway measures, the protocols and their pipeline, the lab's low-pass",
    "spectral": "§10, §12: the closed-form spectrum, stability, expected measures",
    "recording": "a lab's file → COP in mm at 100 Hz: types, text stages, C3D, boards, finishing steps",
    "fit": "§8, §11, §13: the checked fit and run_fit; fit/spectral/ and fit/measures/, one folder per method",
    "norms": "the reference table, the repeat study, a result placed in its group (FitResult)",
    "report": "the HTML report, its figures, the session table and page, a session's files",
    "request": "what was asked: options, limits, flat spelling, stored plans, the fit, measures and batch doors, the one refusal table",
    "jobs": "the durable queue: stored plans, the SQLite and PostgreSQL stores, the worker pool",
    "api": "the HTTP API: routes, extractors, budgets, problems, the OpenAPI document",
    "cli": "the command line: one file per command group, spelling flags as the request's options",
}
MAX_CIRCLES = 2
MAX_FILE_LINES = 800
KERNEL = {"crates/swayfit-core/src/model/simulate.rs"}
TREES = [
    ("core", "crates/swayfit-core/src", "crate"),
    ("service", "src", "crate"),
    ("python", "python/src", "crate"),
]
BEGIN, END = "<!-- map: begin (scripts/architecture.py --write) -->", "<!-- map: end -->"


def module_path(root, path):
    parts = os.path.relpath(path, root)[:-3].split("/")
    if parts[-1] in ("mod", "lib"):
        parts = parts[:-1]
    return tuple(parts)


def code_of(path):
    """The file's code: its unit tests and comments left out."""
    text = open(path, encoding="utf-8").read()
    cut = text.find("#[cfg(test)]\nmod tests")
    if cut >= 0:
        text = text[:cut]
    return re.sub(r"//[^\n]*", "", text)


def split_group(body):
    parts, depth, cur = [], 0, ""
    for ch in body:
        depth += ch == "{"
        depth -= ch == "}"
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        parts.append(cur.strip())
    return parts


def expand(path):
    """`a::{b, c::{d}}` → [`a::b`, `a::c::d`]."""
    m = re.match(r"^(.*?)::\{(.*)\}$", path)
    if not m:
        return [path]
    return [f"{m.group(1)}::{e}" for part in split_group(m.group(2)) for e in expand(part)]


class Tree:
    def __init__(self, root, external):
        self.files = {}
        for d, _, names in os.walk(root):
            for n in names:
                if n.endswith(".rs"):
                    p = os.path.join(d, n)
                    self.files[module_path(root, p)] = p
        self.code = {m: code_of(p) for m, p in self.files.items()}
        self.external = external  # name of the core's or the library's crate as seen here
        self.exports = collections.defaultdict(dict)
        for _ in range(3):
            for m, text in self.code.items():
                for u in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]+);", text, re.S):
                    for p in expand(re.sub(r"\s+", "", u.group(1))):
                        target = self.resolve(m, p)
                        if target is not None:
                            self.exports[m][p.split("::")[-1]] = target

    def resolve(self, here, path):
        segs = [s.split(" as ")[0] for s in path.split("::")]
        if segs[0] == "crate":
            base, segs = (), segs[1:]
        elif segs[0] == "super":
            base, segs = here[:-1], segs[1:]
            while segs and segs[0] == "super":
                base, segs = base[:-1], segs[1:]
        elif segs[0] == "self":
            base, segs = here, segs[1:]
        else:
            return None
        mod = base
        for s in segs:
            if mod + (s,) in self.files:
                mod = mod + (s,)
            else:
                mod = self.exports.get(mod, {}).get(s, mod)
                break
        return mod

    def edges(self):
        """File → files it imports, and file → rooms it names outside the tree."""
        files, outside = collections.defaultdict(set), collections.defaultdict(set)
        for m, text in self.code.items():
            paths = []
            for u in re.finditer(r"\buse\s+([^;]+);", text, re.S):
                paths += expand(re.sub(r"\s+", "", u.group(1)))
            paths += re.findall(r"\b(?:crate|super)(?:::\w+)+", text)
            for p in paths:
                target = self.resolve(m, p)
                if target is not None and target != m and target in self.files:
                    if not (len(target) < len(m) and m[: len(target)] == target):
                        files[m].add(target)
            for ext in self.external:
                for room in re.findall(rf"\b{ext}::(\w+)", text):
                    outside[m].add(room)
        return files, outside


def room_of(tree_name, module):
    if tree_name == "service" and module and module[0] == "cli":
        return "cli"
    return module[0] if module else None


def circles(nodes, edges):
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

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def survey():
    room_imports = collections.defaultdict(set)
    problems, all_circles, long_files = [], [], []
    for name, rel, _ in TREES:
        root = os.path.join(ROOT, rel)
        # The service's library names the core's rooms as its own (`crate::fit`,
        # re-exported); its binary names the library's (`swayfit::fit`).
        external = {"core": [], "service": ["crate", "swayfit"], "python": ["swayfit_core"]}[name]
        tree = Tree(root, external)
        files, outside = tree.edges()
        for m in tree.files:
            here = room_of(name, m)
            targets = {room_of(name, t) for t in files.get(m, ())} | outside.get(m, set())
            for t in targets:
                if name == "python" or here is None or t is None or t == here or t not in FLOORS:
                    continue
                if here not in FLOORS:
                    continue
                room_imports[here].add(t)
                if FLOORS[t] >= FLOORS[here]:
                    problems.append(f"{rel}/{'/'.join(m)}: {here} (floor {FLOORS[here]}) imports {t} (floor {FLOORS[t]})")
        for c in circles(tree.files, files):
            all_circles.append([f"{rel}/{'/'.join(x)}" for x in c])
        for m, p in tree.files.items():
            n = open(p, encoding="utf-8").read().count("\n")
            relp = os.path.relpath(p, ROOT)
            if n > MAX_FILE_LINES and relp not in KERNEL:
                long_files.append(f"{relp}: {n} lines (at most {MAX_FILE_LINES})")
    if len(all_circles) > MAX_CIRCLES:
        problems.append(f"{len(all_circles)} circles (at most {MAX_CIRCLES})")
    return room_imports, all_circles, problems + long_files


def render(room_imports, all_circles):
    lines = [BEGIN, "", "| floor | room | what it holds | imports |", "|---|---|---|---|"]
    for room, floor in sorted(FLOORS.items(), key=lambda kv: (kv[1], kv[0])):
        imports = ", ".join(sorted(room_imports.get(room, ()), key=lambda r: (FLOORS[r], r))) or "—"
        lines.append(f"| {floor} | `{room}` | {ROOMS[room]} | {imports} |")
    lines.append("")
    if all_circles:
        lines.append(f"Files that import each other ({len(all_circles)}, at most {MAX_CIRCLES}):")
        lines += [f"- {', '.join(c)}" for c in all_circles]
    else:
        lines.append("No two files import each other.")
    lines += ["", END]
    return "\n".join(lines)


def main(argv):
    if len(argv) != 3 or argv[1] not in ("--write", "--check"):
        print(__doc__)
        return 2
    doc_path = os.path.join(ROOT, argv[2])
    room_imports, all_circles, problems = survey()
    block = render(room_imports, all_circles)
    doc = open(doc_path, encoding="utf-8").read()
    if BEGIN not in doc or END not in doc:
        print(f"{argv[2]} has no map markers ({BEGIN} … {END})")
        return 1
    start, end = doc.index(BEGIN), doc.index(END) + len(END)
    updated = doc[:start] + block + doc[end:]
    if argv[1] == "--write":
        open(doc_path, "w", encoding="utf-8").write(updated)
    elif updated != doc:
        problems.append(f"{argv[2]}'s map is not the code's: run python3 scripts/architecture.py --write {argv[2]}")
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
