"""The package's layers, read from the code's own imports (issue 12).

The folders of ``rig/`` are layers, and imports only go down: a module may
import from its own layer and the layers below it, never above. No private
name (``_x``) is imported from another module, and no two modules import each
other, directly or through others (function-level imports included: a cycle
hidden in a function is still a cycle).
"""

from __future__ import annotations

import ast
from pathlib import Path


RIG = Path(__file__).resolve().parents[1] / "rig"

#: Bottom to top. ``rig`` itself (the public API) sits above everything.
LAYERS = ["errors", "version", "model", "analysis", "theory", "io", "engines", "identify", "protocols",
          "workflows", "output", "cli"]


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(RIG.rglob("*.py")):
        if "models" in p.relative_to(RIG).parts[:1]:
            continue
        parts = ["rig", *p.relative_to(RIG).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(mod: str, node: ast.ImportFrom, is_pkg: bool) -> str:
    if not node.level:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(mod: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every rig import in ``mod``."""
    path = MODULES[mod]
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(mod, node, path.name == "__init__.py")
            if target != "rig" and not target.startswith("rig."):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:                 # "from rig.x import module"
                    out.append((sub, None, node.lineno))
                else:
                    out.append((target, a.name, node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names
                    if a.name == "rig" or a.name.startswith("rig.")]
    return out


def _layer(mod: str) -> int:
    parts = mod.split(".")
    if len(parts) == 1:
        return len(LAYERS)                         # the public API, on top
    return LAYERS.index(parts[1])


def test_every_module_belongs_to_a_layer():
    unknown = sorted(m for m in MODULES if m != "rig" and m.split(".")[1] not in LAYERS)
    assert not unknown, f"modules outside the layers {LAYERS}: {unknown}"


def test_imports_only_go_down():
    bad = []
    for mod in MODULES:
        for target, _, line in _imports(mod):
            if target in MODULES and _layer(target) > _layer(mod):
                bad.append(f"{MODULES[mod].relative_to(RIG.parent)}:{line} {mod} -> {target}")
    assert not bad, "imports that go up a layer:\n" + "\n".join(bad)


def test_no_private_name_imported_from_another_module():
    bad = []
    for mod in MODULES:
        for target, name, line in _imports(mod):
            if name and name.startswith("_") and not name.startswith("__") and target != mod:
                bad.append(f"{MODULES[mod].relative_to(RIG.parent)}:{line} {name} from {target}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_no_import_cycles():
    graph = {m: {t for t, _, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}
    # a package's __init__ re-exporting its own submodules is not a cycle by itself:
    # only edges from a submodule back to its package (or around) close one
    index, low, stack, on, cycles = {}, {}, [], set(), []
    counter = [0]

    def strongconnect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strongconnect(w)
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
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    assert not cycles, f"import cycles: {cycles}"


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node, ast.unparse(node.func)


def test_no_process_wide_side_effect_in_the_code():
    """Importing or calling the rig leaves the user's session as it was.

    No ``matplotlib.use`` and no ``jax.config.update`` anywhere (figures are drawn
    on a Figure with the Agg canvas; x64 is a context inside the mjx engine's
    call); MuJoCo's warning callback is never installed at import (only around
    runs, see rig.engines.mujoco); ``MUJOCO_GL`` is set only by the command line.
    """
    bad = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text())
        where = path.relative_to(RIG.parent)
        for node, func in _calls(tree):
            if func in ("matplotlib.use", "jax.config.update"):
                bad.append(f"{where}:{node.lineno} {func}")
        for node in tree.body:                     # module level: runs at import
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue                           # a function body runs when called
            for call, func in _calls(node):
                if func.endswith("set_mju_user_warning"):
                    bad.append(f"{where}:{call.lineno} {func} at import")
        if not mod.startswith("rig.cli"):
            for node in ast.walk(tree):            # a write, not a read such as environ.get
                targets = (node.targets if isinstance(node, ast.Assign) else
                           [node.target] if isinstance(node, ast.AugAssign) else [])
                writes = [ast.unparse(t) for t in targets]
                if isinstance(node, ast.Call) and ast.unparse(node.func).endswith(
                        ("environ.update", "environ.setdefault", "putenv")):
                    writes.append(ast.unparse(node))
                if any("MUJOCO_GL" in w and ("environ" in w or "putenv" in w) for w in writes):
                    bad.append(f"{where}:{node.lineno} sets MUJOCO_GL")
    assert not bad, "process-wide side effects:\n" + "\n".join(bad)
