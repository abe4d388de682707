"""The rooms keep their contract (feed_axis_sim/rooms.py): every import of every module, the
function-level ones too, goes to a room on a lower floor; no circle between modules; no name
private to a room used in another; the launch path holds nothing offline. And the check
itself fails where an arrow runs up, a circle closes or a private name crosses (a copy of the
package with one such import added)."""
from __future__ import annotations

import ast
import functools
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from feed_axis_sim import rooms

PACKAGE_DIR = Path(rooms.__file__).resolve().parent


@dataclass
class Graph:
    """The package's modules, their imports and the private names each room defines."""

    package: str
    files: dict[str, Path] = field(default_factory=dict)           # module -> file
    imports: dict[str, list[tuple[str, int, tuple[str, ...]]]] = field(default_factory=dict)
    defined: dict[str, set[str]] = field(default_factory=dict)     # room -> its private names
    private_uses: list[tuple[str, str, int]] = field(default_factory=list)   # module, name, line

    def room(self, module: str) -> str:
        parts = module.split(".")
        return parts[1] if len(parts) > 1 else ""


def _module_name(package: str, rel: str) -> str:
    parts = [package, *rel[:-3].split("/")]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


@functools.lru_cache(maxsize=None)
def _analyse(m: str, is_pkg: bool, text: str, package: str
             ) -> tuple[tuple[tuple[str, int, str], ...], frozenset[str], tuple[tuple[str, int], ...]]:
    """One module's imports (base module, line, imported name or ''), the names it defines and
    its uses of private attributes of other objects (cached by its text)."""
    imports: list[tuple[str, int, str]] = []
    names: set[str] = set()
    uses: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(text, m)):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = m.split(".") if is_pkg else m.split(".")[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base == package or base.startswith(package + "."):
                imports.extend((base, node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.Import):
            imports.extend((a.name, node.lineno, "") for a in node.names
                           if a.name == package or a.name.startswith(package + "."))
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.arg):
            names.add(node.arg)
        if (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load) and _private(node.attr)
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            uses.append((node.attr, node.lineno))
    return tuple(imports), frozenset(names), tuple(uses)


def build_graph(root: Path, package: str, added: dict[str, str] | None = None) -> Graph:
    """Every module under ``root`` (the package ``package``); ``added``: text appended to the
    files at these relative paths (a new path: a new file)."""
    g = Graph(package)
    texts = {f.relative_to(root).as_posix(): f.read_text() for f in sorted(root.rglob("*.py"))}
    for rel, extra in (added or {}).items():
        texts[rel] = texts.get(rel, "") + "\n" + extra + "\n"
    for rel in texts:
        g.files[_module_name(package, rel)] = root / rel
    for rel, text in texts.items():
        m = _module_name(package, rel)
        imports, names, uses = _analyse(m, rel.endswith("__init__.py"), text, package)
        g.defined.setdefault(g.room(m), set()).update(names)
        g.private_uses.extend((m, n, line) for n, line in uses)
        out = []
        for base, line, name in imports:
            sub = f"{base}.{name}" if name else base
            out.append((sub, line, ()) if sub in g.files else (base, line, (name,) if name else ()))
        g.imports[m] = out
    return g


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def violations(g: Graph, floors: tuple[tuple[str, ...], ...], launch_root: str,
               offline: tuple[str, ...], debts: tuple[tuple[str, str, str], ...] = ()) -> list[str]:
    """Every break of the contract, one line each (empty: the contract holds); the imports of
    ``debts`` are accepted, and one that no longer occurs is reported (stale)."""
    floor = {r: i for i, rs in enumerate(floors) for r in rs}
    owed = {(a, b) for a, b, _ in debts}
    seen_debts = {(m, t) for m, imps in g.imports.items() for t, _, _ in imps} & owed
    bad: list[str] = [f"stale debt (the import is gone): {a} -> {b}" for a, b in sorted(owed - seen_debts)]
    g.imports = {m: [i for i in imps if (m, i[0]) not in owed] for m, imps in g.imports.items()}
    for room in sorted({g.room(m) for m in g.files} - set(floor)):
        bad.append(f"room '{room}' stands on no floor of the contract")
    for m, imps in g.imports.items():
        src = g.room(m)
        for target, line, names in imps:
            dst = g.room(target)
            if dst not in floor:
                bad.append(f"{g.files[m]}:{line}: {m} imports {target}: room '{dst}' stands on no floor")
            elif dst != src and floor[dst] >= floor.get(src, -1):
                bad.append(f"{g.files[m]}:{line}: {m} imports {target}: room '{src}' (floor {floor.get(src)}) "
                           f"may not import '{dst}' (floor {floor.get(dst)})")
            for n in names:
                if _private(n) and dst != src:
                    bad.append(f"{g.files[m]}:{line}: {m} imports {n}, private to room '{dst}'")
    for m, name, line in g.private_uses:
        room = g.room(m)
        owners = sorted(r for r, names in g.defined.items() if r != room and name in names)
        if owners and name not in g.defined.get(room, set()):
            bad.append(f"{g.files[m]}:{line}: {m} uses .{name}, private to room {owners[0]!r}")
    bad.extend(f"circle: {' -> '.join(c)}" for c in _circles(g))
    seen, todo = set(), [f"{g.package}.{launch_root}"]
    while todo:
        m = todo.pop()
        if m in seen or m not in g.files:
            continue
        seen.add(m)
        todo.extend(t for t, _, _ in g.imports[m])
    bad.extend(f"the launch path reaches {m} (room '{g.room(m)}')" for m in sorted(seen) if g.room(m) in offline)
    return bad


def _circles(g: Graph) -> list[list[str]]:
    """The module circles (strongly connected components of more than one module, or a
    module importing itself), Tarjan's algorithm."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in {t for t, _, _ in g.imports.get(v, ()) if t in g.files}:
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
            if len(comp) > 1 or v in {t for t, _, _ in g.imports.get(v, ())}:
                out.append(sorted(comp))
    for v in sorted(g.files):
        if v not in index:
            visit(v)
    return out


def _check(added: dict[str, str] | None = None) -> list[str]:
    return violations(build_graph(PACKAGE_DIR, rooms.PACKAGE, added), rooms.FLOORS, rooms.LAUNCH_PATH_ROOT,
                      rooms.OFFLINE_ROOMS, rooms.DEBTS)


def test_the_package_keeps_its_import_contract():
    bad = _check()
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("where, line, expect", [
    ("bag/errors.py", "from feed_axis_sim.analysis.metrics import run_metrics", "may not import 'analysis'"),
    ("models/friction.py", "def f():\n    from feed_axis_sim.control.cascade import CascadeGains", "may not import 'control'"),
    ("basics/timebase.py", "import feed_axis_sim.sim.schedule", "may not import 'sim'"),
    ("sim/machine.py", "from feed_axis_sim.sim.schedule import run_batch", "circle"),
    ("analysis/metrics.py", "from feed_axis_sim.sim.servo_loop import _loop", "private to room 'sim'"),
    ("analysis/metrics.py", "def f(plant):\n    return plant._fill", "private to room 'models'"),
    ("sim/servo_margin.py", "from feed_axis_sim.analysis import servo_studies", "may not import 'analysis'"),
    ("graph.py", "from feed_axis_sim.analysis import metrics", "the launch path reaches"),
    ("newroom/__init__.py", "", "stands on no floor"),
])
def test_the_check_fails_where_the_contract_breaks(where, line, expect):
    bad = _check({where: line})
    assert any(expect in b for b in bad), bad


def test_a_debt_whose_import_is_gone_is_reported():
    debts = rooms.DEBTS + (("feed_axis_sim.cli", "feed_axis_sim.analysis.no_such_module", "gone"),)
    bad = violations(build_graph(PACKAGE_DIR, rooms.PACKAGE), rooms.FLOORS, rooms.LAUNCH_PATH_ROOT,
                     rooms.OFFLINE_ROOMS, debts)
    assert bad == ["stale debt (the import is gone): feed_axis_sim.cli -> feed_axis_sim.analysis.no_such_module"]
