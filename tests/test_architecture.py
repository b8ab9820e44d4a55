"""The architecture as rules over the source: which layer may import which, sizes, no cycles.

Read off the AST of every module (no imports are run): one package per layer, dependencies one
way (core <- sim; core <- station -> link; station -> record; replay -> link, core, record;
mission and the entry points build each layer's configuration), rerun only in record, pymavlink
only in link and replay, the fakes independent of fleet but for its field models.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = {"errors", "records", "angles"}  # the vocabulary every layer may use
# layer -> the fleet layers its modules may import (besides itself and SHARED)
ALLOWED = {
    "core": set(),
    "sim": {"core"},
    "link": set(),
    "record": set(),
    "mission": {"core", "link", "record"},
    "playback": {"core", "link", "record", "mission"},
    "station": {"core", "link", "record", "mission"},
    "study": {"core", "sim", "mission", "api"},
}
THIRD_PARTY_ONLY_IN = {"rerun": {"record"}, "pyarrow": {"record", "study"},
                       "pymavlink": {"link", "playback"}}


def modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


FLEET_MODULES = {module_name(p) for p in modules("fleet")}


def imports(path: Path) -> set[str]:
    """Every module `path` imports, anywhere in it (top level or inside a function), by an
    import statement or by name (importlib.import_module("fleet...."), which hides a cycle
    from the statements)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute | ast.Name) and \
                getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module" \
                and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            found.add(node.args[0].value)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            # `from fleet.core import seeking` imports the module fleet.core.seeking
            found |= {f"{node.module}.{alias.name}" for alias in node.names
                      if f"{node.module}.{alias.name}" in FLEET_MODULES}
    return found


def within(name: str, *prefixes: str) -> bool:
    """Whether module `name` is one of `prefixes` or inside one of them."""
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def layer(name: str) -> str | None:
    """The layer of a fleet module ("core", "link", ...), "cli"/"commands" for the entry
    points, the module's own name for the shared top-level modules."""
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def fleet_graph() -> dict[str, set[str]]:
    """fleet module -> the fleet modules it imports (package re-exports resolved to modules)."""
    graph = {}
    for path in modules("fleet"):
        targets = {i for i in imports(path) if i in FLEET_MODULES and i != module_name(path)}
        graph[module_name(path)] = targets
    return graph


@pytest.mark.parametrize("path", modules("fleet"), ids=module_name)
def test_each_layer_imports_only_the_layers_below_it(path):
    own = layer(module_name(path))
    if own not in ALLOWED:
        return  # cli, commands and the shared modules are checked elsewhere
    for target in imports(path):
        if not target.startswith("fleet.") or target not in FLEET_MODULES:
            continue
        other = layer(target)
        if other in SHARED or other == own:
            continue
        assert other in ALLOWED[own], f"{module_name(path)} imports {target} ({own} -> {other})"


@pytest.mark.parametrize("path", modules("fleet"), ids=module_name)
def test_third_party_io_libraries_stay_in_their_layer(path):
    own = layer(module_name(path))
    for target in imports(path):
        top = target.split(".")[0]
        if top in THIRD_PARTY_ONLY_IN:
            assert own in THIRD_PARTY_ONLY_IN[top], f"{module_name(path)} imports {target}"


def test_the_shared_vocabulary_imports_nothing_of_fleet():
    for name in SHARED:
        found = {i for i in imports(ROOT / "fleet" / f"{name}.py") if within(i, "fleet")}
        assert not found, f"fleet.{name} imports {found}"


def test_the_core_knows_no_io_layer_and_no_io_library():
    forbidden = ("fleet.link", "fleet.record", "fleet.playback", "fleet.station", "fleet.mission",
                 "pymavlink", "rerun", "socket", "pyarrow")
    for path in modules("fleet/core"):
        for target in imports(path):
            assert not within(target, *forbidden), f"{module_name(path)} imports {target}"


def test_the_fakes_use_nothing_of_fleet_but_its_field_models():
    for path in modules("fakes"):
        used = {i for i in imports(path) if within(i, "fleet")}
        assert used <= {"fleet.core.fields"}, (path, used)


def test_no_import_cycles():
    graph = fleet_graph()
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            assert state.get(nxt) != 1, "import cycle: " + " -> ".join(trail + [node, nxt])
            if nxt not in state:
                visit(nxt, trail + [node])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])


def test_at_most_three_modules_directly_in_fleet_besides_init_and_cli():
    top = {p.name for p in (ROOT / "fleet").glob("*.py")} - {"__init__.py", "cli.py"}
    assert len(top) <= 3, top


@pytest.mark.parametrize("path", modules("fleet") + modules("fakes"), ids=module_name)
def test_modules_and_functions_are_short(path):
    text = path.read_text()
    assert len(text.splitlines()) <= 400, f"{path.relative_to(ROOT)} has over 400 lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = node.end_lineno - node.lineno + 1
            why = "long because" in (ast.get_docstring(node) or "")
            assert length <= 60 or why, f"{path.relative_to(ROOT)}:{node.lineno} {node.name} " \
                                        f"has {length} lines and no docstring saying why"
