"""The package's import graph: the core never imports the presentation package, and nothing imports in a
cycle. Every import counts, at module level or inside a function, under ``TYPE_CHECKING`` or not.

Also: importing the command line does not load the heavy optional modules (plots, replay, URDF meshes).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path as FilePath

ROOT = FilePath(__file__).resolve().parents[1]
PACKAGE = ROOT / "kinsmooth"
#: Modules above the core that may import the presentation package (and the command line's kinsmooth.cli_*).
FRONT = {"kinsmooth", "kinsmooth.api", "kinsmooth.cli"}
SHOW = "kinsmooth.show"


def _module_name(file: FilePath) -> str:
    parts = list(file.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> list[str]:
    """Absolute kinsmooth modules named by a ``from ... import ...``."""
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[:len(base) - node.level + 1]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module or ""
    return [prefix] + [f"{prefix}.{alias.name}" for alias in node.names]


def import_graph() -> dict[str, set[str]]:
    """Module -> kinsmooth modules it imports (submodules only when they exist as files)."""
    files = {_module_name(f): f for f in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, file in files.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(file.read_text(), str(file))):
            if isinstance(node, ast.ImportFrom):
                names = _resolve(name, file.name == "__init__.py", node)
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                continue
            targets |= {n for n in names if n in files and n != name}
        graph[name] = targets
    return graph


def _is_cli(module: str) -> bool:
    return module == "kinsmooth.cli" or module.startswith("kinsmooth.cli_")


def _is_show(module: str) -> bool:
    return module == SHOW or module.startswith(SHOW + ".")


def test_the_core_never_imports_the_presentation_package():
    graph = import_graph()
    assert {"kinsmooth.tracker", "kinsmooth.show.report", "kinsmooth.dae.events"} <= set(graph)
    bad = sorted(f"{m} -> {t}" for m, ts in graph.items() for t in ts
                 if _is_show(t) and not _is_show(m) and m not in FRONT and not _is_cli(m))
    assert not bad, "core modules import kinsmooth.show: " + ", ".join(bad)


def test_the_generic_solver_imports_nothing_of_the_robotics():
    graph = import_graph()
    bad = sorted(f"{m} -> {t}" for m, ts in graph.items() if m.startswith("kinsmooth.dae")
                 for t in ts if not t.startswith("kinsmooth.dae"))
    assert not bad, ", ".join(bad)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle, as the list of its modules, or None. Parent packages are not edges: importing
    ``a.b`` runs ``a/__init__`` but that is not a dependency of ``a.b`` on what ``a`` re-exports."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (found := visit(t)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycle():
    cycle = _cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_importing_the_cli_loads_no_plotting_replay_mesh_or_numerics_module():
    """``kinsmooth --help`` and ``kinsmooth robots`` start fast: the command line imports the numerics
    (NumPy, SciPy, Pinocchio) and the outputs only in the commands that use them."""
    code = ("import sys, kinsmooth.cli; heavy = ('matplotlib', 'meshcat', 'yourdfpy', 'kinsmooth.show.plots',"
            " 'kinsmooth.show.replay', 'scipy', 'pinocchio', 'numpy'); "
            "print(','.join(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert out.stdout.strip() == ""


def test_every_exception_lives_in_errors_and_is_exported_from_the_package_root():
    import kinsmooth
    from kinsmooth import errors

    defined = {name for name, obj in vars(errors).items()
               if isinstance(obj, type) and issubclass(obj, kinsmooth.KinsmoothError)}
    assert {"UnreachableStart", "ReplayError", "OptionError"} <= defined
    assert defined <= set(kinsmooth.__all__)
    elsewhere = [f"{f.relative_to(ROOT)}: {node.name}" for f in PACKAGE.rglob("*.py") if f.name != "errors.py"
                 for node in ast.walk(ast.parse(f.read_text())) if isinstance(node, ast.ClassDef)
                 and any(isinstance(b, ast.Name) and b.id.endswith(("Error", "Start", "Found", "Limits"))
                         for b in node.bases)]
    assert not elsewhere, elsewhere


def test_library_errors_name_parameters_not_command_line_flags():
    flag = re.compile(r"(?<![\w-])--[a-z]")
    found = []
    for f in PACKAGE.rglob("*.py"):
        if f.parent == PACKAGE and _is_cli(_module_name(f)):
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Raise):
                texts = [c.value for c in ast.walk(node)
                         if isinstance(c, ast.Constant) and isinstance(c.value, str)]
                found += [f"{f.relative_to(ROOT)}:{node.lineno}: {t}" for t in texts if flag.search(t)]
    assert not found, found


def test_the_package_root_exports_every_public_name_it_lists():
    import kinsmooth

    assert kinsmooth._EXPORTS.keys() | {"__version__"} == set(kinsmooth.__all__)
    for name in kinsmooth.__all__:
        assert getattr(kinsmooth, name) is not None


def _readme_layout() -> list[str]:
    """The top-level modules and subpackages in the order of the README's Layout listing."""
    text = (ROOT / "README.md").read_text()
    block = text[text.index("## Layout"):].split("```")[1]
    return [m.group(1).removesuffix(".py").removesuffix("/")
            for m in re.finditer(r"^  (\w+(?:\.py|/))", block, flags=re.M)]


def test_the_readme_layout_lists_every_module_in_import_order():
    order = _readme_layout()
    on_disk = {f.stem for f in PACKAGE.glob("*.py") if f.stem != "__init__"}
    on_disk |= {d.name for d in PACKAGE.iterdir() if (d / "__init__.py").exists()}
    assert set(order) == on_disk
    rank = {name: k for k, name in enumerate(order)}

    def top(module: str) -> str | None:
        parts = module.split(".")
        return parts[1] if len(parts) > 1 else None

    late = sorted(f"{m} -> {t}" for m, ts in import_graph().items() for t in ts
                  if top(m) and top(t) and top(m) != top(t) and rank[top(t)] > rank[top(m)])
    assert not late, "imports of modules listed later in the README: " + ", ".join(late)
