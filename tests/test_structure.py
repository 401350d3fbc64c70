"""The workspace's import structure: dependencies point one way, no module imports itself round.

Layers, bottom to top (docs/structure.md):

    paced5g_msgs      messages and their plain-Python conventions: imports no other package
    paced5g_control   edge control                  -> msgs
    paced5g_tunnel    the UDP tunnel                -> msgs
    paced5g_sim       test bench (simulator, closed loop, mission, report) -> msgs, control, tunnel

Every import is counted, function-local and ``importorskip``/``import_module`` ones too (a lazy
import is still a dependency), in the
packages' modules, nodes, benchmarks and tests. A cross-package import outside the tests must be
declared in the importing package's package.xml (a test may use a <test_depend>).
"""
import ast
import os
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ALLOWED = {
    "paced5g_msgs": set(),
    "paced5g_control": {"paced5g_msgs"},
    "paced5g_tunnel": {"paced5g_msgs"},
    "paced5g_sim": {"paced5g_msgs", "paced5g_control", "paced5g_tunnel"},
}
RUN_DEPS = ("depend", "exec_depend")
TEST_DEPS = RUN_DEPS + ("test_depend",)


def _python_files(pkg):
    """(path, is_test) of every Python source of a package: src/, nodes/, bench/, test/."""
    base = os.path.join(ROOT, "src", pkg)
    for top in ("src", "nodes", "bench", "test"):
        for d, _, names in os.walk(os.path.join(base, top)):
            for n in sorted(names):
                p = os.path.join(d, n)
                if n.endswith(".py") or (top == "nodes" and "." not in n):
                    yield p, top == "test"


def _imports(path):
    """Absolute module names imported anywhere in a file (``from a.b import c`` gives a.b and a.b.c)."""
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read(), path)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update("%s.%s" % (node.module, a.name) for a in node.names)
        elif isinstance(node, ast.Call) and _dynamic_import(node):
            out.add(node.args[0].value)
    return out


def _dynamic_import(call):
    """pytest.importorskip("m"), importlib.import_module("m"), __import__("m") with a literal name."""
    f = call.func
    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
    return (name in ("importorskip", "import_module", "__import__") and call.args
            and isinstance(call.args[0], ast.Constant) and isinstance(call.args[0].value, str))


def _module_of(path):
    """paced5g_x.mod for a file under src/<pkg>/src/, else None (nodes, benches and tests are leaves)."""
    rel = os.path.relpath(path, os.path.join(ROOT, "src"))
    parts = rel.split(os.sep)
    if len(parts) < 4 or parts[1] != "src" or not parts[-1].endswith(".py"):
        return None
    mod = parts[2:-1] + ([] if parts[-1] == "__init__.py" else [parts[-1][:-3]])
    return ".".join(mod)


def _declared(pkg, kinds):
    root = ET.parse(os.path.join(ROOT, "src", pkg, "package.xml")).getroot()
    return {e.text.strip() for k in kinds for e in root.findall(k)}


def _all_files():
    return [(pkg, p, t) for pkg in ALLOWED for p, t in _python_files(pkg)]


def test_there_is_code_to_check():
    files = _all_files()
    assert len(files) > 100
    assert sum(1 for _, _, t in files if not t) > 50


@pytest.mark.parametrize("pkg", sorted(ALLOWED))
def test_imports_point_down_and_are_declared(pkg):
    bad, undeclared = [], []
    run_deps, test_deps = _declared(pkg, RUN_DEPS), _declared(pkg, TEST_DEPS)
    for path, is_test in _python_files(pkg):
        for mod in _imports(path):
            top = mod.split(".")[0]
            if top == pkg or top not in ALLOWED:
                continue
            where = os.path.relpath(path, ROOT)
            if top not in ALLOWED[pkg]:
                bad.append("%s imports %s" % (where, mod))
            elif top not in (test_deps if is_test else run_deps):
                undeclared.append("%s imports %s, not declared in package.xml" % (where, top))
    assert not bad, "imports against the one-way direction:\n" + "\n".join(sorted(set(bad)))
    assert not undeclared, "\n".join(sorted(set(undeclared)))


def _graph():
    """Module -> workspace modules it imports (submodule names resolved to files that exist)."""
    modules = {}
    for _pkg, path, _ in _all_files():
        mod = _module_of(path)
        if mod:
            modules[mod] = path
    graph = {}
    for mod, path in modules.items():
        graph[mod] = sorted({m for m in _imports(path) if m in modules and m != mod})
    return graph


def find_cycle(graph):
    """One import circle as a list of modules [a, b, ..., a], or None."""
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in graph.get(n, ()):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_find_cycle_finds_a_planted_circle():
    assert find_cycle({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": ["b"], "b": [], "c": ["a", "b"]}) is None


def test_no_import_circle_between_modules():
    graph = _graph()
    assert len(graph) > 40
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_mpc_and_optimizer_meet_only_in_the_contract():
    """The MPC pod's core and the optimizer pod's guard share nothing but paced5g_control.contract."""
    graph = _graph()
    assert "paced5g_control.contract" in graph
    assert "paced5g_control.solver_guard" not in graph["paced5g_control.mpc_core"]
    assert "paced5g_control.mpc_core" not in graph["paced5g_control.solver_guard"]
    assert "paced5g_control.contract" in graph["paced5g_control.mpc_core"]
    assert "paced5g_control.contract" in graph["paced5g_control.solver_guard"]
