"""The package's import graph has no cycle, function-level imports included (issue 28: the constrained
scheme's formulations once imported each other through a deferred import)."""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "consph"


def _modules(root):
    """{dotted name: file} of every module of the package at ``root`` (a folder named after it)."""
    out = {}
    for f in root.rglob("*.py"):
        parts = f.relative_to(root.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _imports(name, path, known):
    """The package's modules that ``name`` imports anywhere in its file (module level or inside functions),
    with the packages above each (importing a.b.c runs a.b's __init__ first)."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        for t in targets:
            if t in known:
                parts = t.split(".")
                found.update(".".join(parts[:k]) for k in range(1, len(parts) + 1) if ".".join(parts[:k]) in known)
    # a module's own packages are imported before it: not an edge of its own
    return found - {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 2)}


def find_cycle(root):
    """An import cycle of the package at ``root`` as a list of module names (first = last), or None."""
    mods = _modules(root)
    graph = {n: sorted(_imports(n, p, mods)) for n, p in mods.items()}
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in graph[n]:
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                cycle = visit(m)
                if cycle:
                    return cycle
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            cycle = visit(n)
            if cycle:
                return cycle
    return None


def test_no_import_cycle():
    assert "consph.schemes.constrained.base" in _imports("consph.schemes.constrained.projection",
                                                         PACKAGE / "schemes" / "constrained" / "projection.py",
                                                         _modules(PACKAGE))
    cycle = find_cycle(PACKAGE)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_a_function_level_import_back_is_a_cycle(tmp_path):
    """The oracle of the check: x imports y at module level, y imports x inside a function (the pattern of the
    old Constrained.__new__ and spook.py)."""
    pkg = tmp_path / "pkg"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from pkg.a.y import f\n")
    (pkg / "a" / "y.py").write_text("def f():\n    from . import x\n")
    assert find_cycle(pkg) in (["pkg.a.x", "pkg.a.y", "pkg.a.x"], ["pkg.a.y", "pkg.a.x", "pkg.a.y"])
    (pkg / "a" / "y.py").write_text("def f():\n    return 1\n")
    assert find_cycle(pkg) is None
