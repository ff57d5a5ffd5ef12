"""The package's layers run one way (docs/architecture.md; the table LAYERS below): no module imports a higher layer.

Every `import` in src/hetswarm is read with `ast`, function-level ones included, so an import moved
into a function to dodge a cycle is still a dependency. The same parse gives the package-level
import graph (it must have no cycle) and the `try: import ... except ImportError` blocks (none may
guard hetswarm's own modules: they are always installed, so a guard only hides a broken import).
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "hetswarm"

# The layers, lowest first. A module may import modules of its own layer or lower ones only.
# "name.*" is a package: the package itself and everything in it; a name without ".*" is that
# module only. `hetswarm` alone is src/hetswarm/__init__.py, the public facade: it re-exports
# the model and `run_batch`, so it sits with the simulator (layer 3), and `from hetswarm import
# UserError` is an import of the facade (below the sim layer, import hetswarm.errors instead).
# `from hetswarm import limits` is an import of the module hetswarm.limits (layer 0).
# A new module or package needs a line here: the test names any module it cannot place.
LAYERS = {
    "hetswarm.errors": 0,
    "hetswarm.limits": 0,
    "hetswarm.seeds": 0,
    "hetswarm.interrupt": 0,
    "hetswarm.schema": 0,
    "hetswarm.jit_cache": 0,  # numba's cache stamps, with the sources compiled into every function
    "hetswarm.simd": 0,  # the SIMD vector type: below the model, whose reservoir has a laned step
    "hetswarm.fmath": 0,  # sin, cos, tanh, exp, log of our own: below everything that computes
    "hetswarm.model.*": 1,
    "hetswarm.io": 2,
    "hetswarm.integrity": 2,
    "hetswarm.machine": 2,  # where a directory was made: written through integrity, read by evolve and experiments
    "hetswarm.locks": 2,  # who writes a directory: evolve, validate and report take them
    "hetswarm.sim.*": 3,
    "hetswarm": 3,
    "hetswarm.config": 4,
    "hetswarm.controller": 4,
    # the optimiser kinds and their options: the config's [optimiser] union is made of them, the loop runs them
    "hetswarm.evolve.keys": 4,
    "hetswarm.evolve.measures": 4,
    "hetswarm.evolve.optimisers.*": 4,
    "hetswarm.evolve.*": 5,
    "hetswarm.experiments.*": 6,
    "hetswarm.report.*": 7,
    # the Gymnasium and PettingZoo environments: adapters of the step API (sim) that draw their
    # `render` with the video's painter (report), and that nothing of the package imports
    "hetswarm.envs.*": 7,
    # the pipelines that span layers (evolve, select, validate, draw, report), below the commands
    "hetswarm.studies.*": 8,
    "hetswarm.commands.*": 9,
    "hetswarm.cli": 9,
    "hetswarm.__main__": 9,
}
LAYER_NAMES = ("base", "model", "files", "sim", "setup", "evolve", "experiments", "report", "studies", "commands")
GUARDS = {"ImportError", "ModuleNotFoundError"}


def module_name(path: Path, root: Path = PACKAGE) -> str:
    """Dotted name of a file under `root` (the hetswarm folder): .../model/__init__.py → hetswarm.model."""
    parts = ("hetswarm",) + path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_sources(root: Path = PACKAGE) -> dict[str, tuple[str, str]]:
    """{module name: (path relative to the repository, source)} of every .py file in the package."""
    return {
        module_name(p, root): (p.relative_to(root.parents[1]).as_posix(), p.read_text(encoding="utf-8"))
        for p in sorted(root.rglob("*.py"))
    }


def layer_of(name: str) -> int | None:
    """The layer of a dotted module name by the table above, or None if the table does not place it."""
    if name in LAYERS:
        return LAYERS[name]
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n]) + ".*"
        if key in LAYERS:
            return LAYERS[key]
    return None


def _is_package(module: str, modules) -> bool:
    return any(m.startswith(module + ".") for m in modules)


def imports(source: str, module: str, modules) -> list[tuple[int, str, ast.AST]]:
    """(line, imported hetswarm module, node) for every import anywhere in `source`.

    `module` is the importing module's dotted name and `modules` the names of all the package's
    modules: `from hetswarm.x import y` is an import of hetswarm.x.y when that is a module, else of
    hetswarm.x; relative imports are resolved against `module`; `importlib.import_module("...")`
    with a literal name counts too.
    """
    found = []
    is_pkg = _is_package(module, modules) or module == "hetswarm"
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, node) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_pkg else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.append((node.lineno, sub if sub in modules else target, node))
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, (ast.Name, ast.Attribute))
            and getattr(node.func, "id", getattr(node.func, "attr", None)) in ("import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.append((node.lineno, node.args[0].value, node))
    return [(line, name, node) for line, name, node in found if name == "hetswarm" or name.startswith("hetswarm.")]


def layer_problems(sources: dict[str, tuple[str, str]]) -> list[str]:
    """One line per import of a higher layer, or of a module the table does not place."""
    problems = []
    for module, (path, source) in sources.items():
        own = layer_of(module)
        if own is None:
            problems.append(f"{path}: module {module} has no layer: add it to LAYERS in tests/test_layers.py")
            continue
        for line, name, _ in imports(source, module, sources):
            theirs = layer_of(name)
            if theirs is None:
                problems.append(
                    f"{path}:{line} imports {name}, which has no layer: add it to LAYERS in tests/test_layers.py"
                )
            elif theirs > own:
                problems.append(
                    f"{path}:{line} imports {name} (layer {theirs} {LAYER_NAMES[theirs]} > "
                    f"layer {own} {LAYER_NAMES[own]})"
                )
    return problems


def component(name: str) -> str:
    """The node of the package-level graph a module belongs to: hetswarm.model.arenas → hetswarm.model;
    a deeper entry of LAYERS is a node of its own (hetswarm.evolve.optimisers.cma_es → hetswarm.evolve.optimisers)."""
    parts = name.split(".")
    for n in range(len(parts), 2, -1):
        prefix = ".".join(parts[:n])
        if prefix in LAYERS or prefix + ".*" in LAYERS:
            return prefix
    return ".".join(parts[:2])


def import_graph(sources: dict[str, tuple[str, str]]) -> dict[str, set[str]]:
    """{component: components it imports}, self-imports left out (hetswarm = the facade __init__.py)."""
    graph: dict[str, set[str]] = {}
    for module, (_, source) in sources.items():
        node = component(module)
        graph.setdefault(node, set()).update(
            component(name) for _, name, _ in imports(source, module, sources) if component(name) != node
        )
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle a depth-first search meets, each as [a, b, ..., a]; [] when the graph is acyclic."""
    found, state = [], {}  # state: 1 on the current path, 2 finished

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                found.append(path[path.index(nxt) :] + [node, nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, path + [node])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    return found


def module_graph(sources: dict[str, tuple[str, str]]) -> dict[str, set[str]]:
    """{module: the package's modules it imports}, function-level imports included, self-imports left out.

    An import of a package is an edge to its __init__.py only (hetswarm.evolve, not the modules it loads).
    """
    return {
        module: {name for _, name, _ in imports(source, module, sources) if name != module}
        for module, (_, source) in sources.items()
    }


def sibling_command_imports(sources: dict[str, tuple[str, str]]) -> list[str]:
    """One line per import, in a module of hetswarm.commands, of another module of hetswarm.commands."""
    return [
        f"{path}:{line} imports {name}"
        for module, (path, source) in sources.items()
        if module.startswith("hetswarm.commands.")
        for line, name, _ in imports(source, module, sources)
        if name.startswith("hetswarm.commands.") and name != module
    ]


def _is_import_call(node: ast.AST) -> bool:
    """`importlib.import_module(name)` or `__import__(name)`: an import, whatever its argument (a literal
    hetswarm name among them is caught by `imports`)."""
    return (
        isinstance(node, ast.Call)
        and isinstance(node.func, (ast.Name, ast.Attribute))
        and getattr(node.func, "id", getattr(node.func, "attr", None)) in ("import_module", "__import__")
    )


def import_guards(source: str, module: str, modules) -> list[tuple[int, str]]:
    """(line, why) for each try block that catches ImportError around hetswarm's own modules.

    A guard is allowed only around imports of third-party modules: one whose body imports a
    hetswarm module, or imports nothing at all (it then catches the ImportError of a function
    called in it: an optional module hidden behind a call), is reported.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Try):
            continue
        caught = set()
        for handler in node.handlers:
            types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
            caught |= {t.id for t in types if isinstance(t, ast.Name)} if handler.type else {"ImportError"}
        if not caught & GUARDS:
            continue
        body = ast.Module(body=node.body, type_ignores=[])
        own = [name for _, name, _ in imports(ast.unparse(body), module, modules)]
        anything = any(isinstance(n, (ast.Import, ast.ImportFrom)) or _is_import_call(n) for n in ast.walk(body))
        if own:
            found.append((node.lineno, f"guards an import of {', '.join(own)}"))
        elif not anything:
            found.append(
                (node.lineno, "catches ImportError around calls, not around an import of a third-party module")
            )
    return found


# ---- the package ----------------------------------------------------------------------------


def test_every_module_imports_only_its_own_layer_or_lower():
    """docs/architecture.md: a module imports its own layer or lower ones, at the top of a file or inside a function."""
    problems = layer_problems(package_sources())
    assert not problems, (
        "imports against the layers (lowest first: " + ", ".join(LAYER_NAMES) + "):\n" + "\n".join(problems)
    )


def test_package_import_graph_has_no_cycle():
    """The graph of packages and top-level modules is acyclic (it follows from the layers, checked apart)."""
    found = cycles(import_graph(package_sources()))
    assert not found, "import cycles:\n" + "\n".join(" → ".join(c) for c in found)


def test_no_import_cycle_between_modules():
    """No module imports, even inside a function, a module that imports it back, however far round:
    a circle means neither module can be read, tested or moved without the other."""
    found = cycles(module_graph(package_sources()))
    assert not found, "import cycles between modules:\n" + "\n".join(" → ".join(c) for c in found)


def test_no_command_module_imports_another():
    """A command module parses options and prints (docs/architecture.md): what two commands share lives
    in a lower layer (hetswarm.studies for the pipelines), not in one command module imported by another."""
    found = sibling_command_imports(package_sources())
    assert not found, "command modules importing one another:\n" + "\n".join(found)


def test_no_import_error_guard_around_own_modules():
    """hetswarm's own modules are always there; `except ImportError` is for third-party ones only."""
    sources = package_sources()
    problems = [
        f"{path}:{line} {why}"
        for module, (path, source) in sources.items()
        for line, why in import_guards(source, module, sources)
    ]
    assert not problems, "ImportError guards around hetswarm's own modules:\n" + "\n".join(problems)


def test_every_module_of_the_package_is_found():
    """The scan sees the whole package (a wrong path would make the tests above pass on nothing)."""
    sources = package_sources()
    assert {
        "hetswarm",
        "hetswarm.errors",
        "hetswarm.model.arenas",
        "hetswarm.experiments.validate",
        "hetswarm.studies.reproduction",
        "hetswarm.commands.studies",
        "hetswarm.cli",
    } <= set(sources)
    assert sum(len(imports(src, m, sources)) for m, (_, src) in sources.items()) > 100


# the sizes a module stays under (docs/architecture.md, "Small modules"): a command module parses
# options and prints, so it is short; the numba kernel, one compiled loop, is the one exception
COMMAND_LINES, MODULE_LINES = 250, 450
LONG_MODULES = {"hetswarm.sim.kernel"}


def oversized(sources: dict[str, tuple[str, str]]) -> list[str]:
    """One line per module at or over its limit: COMMAND_LINES for hetswarm.commands, MODULE_LINES else."""
    found = []
    for module, (path, source) in sources.items():
        limit = COMMAND_LINES if module.startswith("hetswarm.commands.") else MODULE_LINES
        lines = len(source.splitlines())
        if module not in LONG_MODULES and lines >= limit:
            found.append(f"{path}: {lines} lines, the limit is under {limit}")
    return found


def test_every_module_is_small():
    """A command module is under 250 lines, every other module under 450 (sim/kernel.py aside): a module
    that grows past it is split along a seam of what it does."""
    found = oversized(package_sources())
    assert not found, "modules too long:\n" + "\n".join(found)


# ---- the checks themselves fail on a violation ---------------------------------------------

MODULES = {
    "hetswarm",
    "hetswarm.errors",
    "hetswarm.io",
    "hetswarm.model",
    "hetswarm.model.arenas",
    "hetswarm.sim",
    "hetswarm.sim.batch",
    "hetswarm.experiments",
    "hetswarm.experiments.validate",
    "hetswarm.report",
    "hetswarm.report.viewer",
}


def fake(module: str, source: str) -> dict[str, tuple[str, str]]:
    """A package of MODULES, all empty but `module`, which holds `source`."""
    sources = {m: (m.replace(".", "/") + ".py", "") for m in MODULES}
    sources[module] = (module.replace(".", "/") + ".py", textwrap.dedent(source))
    return sources


@pytest.mark.parametrize(
    "module, source, expected",
    [
        (
            "hetswarm.experiments.validate",
            "def f():\n    from hetswarm.report.viewer import write_replay\n",
            "hetswarm/experiments/validate.py:2 imports hetswarm.report.viewer (layer 7 report > layer 6 experiments)",
        ),
        (
            "hetswarm.model.arenas",
            "import hetswarm.io\n",
            "hetswarm/model/arenas.py:1 imports hetswarm.io (layer 2 files > layer 1 model)",
        ),
        (
            "hetswarm.model.arenas",
            "from hetswarm import io\n",
            "hetswarm/model/arenas.py:1 imports hetswarm.io (layer 2 files > layer 1 model)",
        ),
        (
            "hetswarm.model.arenas",
            "from hetswarm import UserError\n",
            "hetswarm/model/arenas.py:1 imports hetswarm (layer 3 sim > layer 1 model)",
        ),
        (
            "hetswarm.model.arenas",
            "from ..sim import batch\n",
            "hetswarm/model/arenas.py:1 imports hetswarm.sim.batch (layer 3 sim > layer 1 model)",
        ),
        (
            "hetswarm.model",
            "from .. import io\n",
            "hetswarm/model.py:1 imports hetswarm.io (layer 2 files > layer 1 model)",
        ),
        (
            "hetswarm.sim.batch",
            "import importlib\nimportlib.import_module('hetswarm.report.viewer')\n",
            "hetswarm/sim/batch.py:2 imports hetswarm.report.viewer (layer 7 report > layer 3 sim)",
        ),
        (
            "hetswarm.model.arenas",
            "class A:\n    def f(self):\n        try:\n            from hetswarm.sim import batch\n"
            "        except ImportError:\n            pass\n",
            "hetswarm/model/arenas.py:4 imports hetswarm.sim.batch (layer 3 sim > layer 1 model)",
        ),
        (
            "hetswarm.sim.batch",
            "from hetswarm.plugins import extra\n",
            "hetswarm/sim/batch.py:1 imports hetswarm.plugins, which has no layer: add it to LAYERS in tests/test_layers.py",
        ),
    ],
)
def test_an_import_of_a_higher_layer_is_reported(module, source, expected):
    """Top-level, function-level, relative and importlib imports of a higher layer are each caught."""
    assert layer_problems(fake(module, source)) == [expected]


@pytest.mark.parametrize(
    "module, source",
    [
        (
            "hetswarm.report.viewer",
            "from hetswarm.experiments import validate\nfrom hetswarm.sim.batch import run_batch\n",
        ),
        ("hetswarm.sim.batch", "from .. import errors\nfrom hetswarm.model.arenas import Arena\nimport numpy\n"),
        ("hetswarm.experiments.validate", "from hetswarm import UserError\n"),
    ],
)
def test_an_import_of_the_same_or_a_lower_layer_passes(module, source):
    assert layer_problems(fake(module, source)) == []


def test_a_module_without_a_layer_is_reported():
    sources = fake("hetswarm.errors", "")
    sources["hetswarm.plugins.extra"] = ("hetswarm/plugins/extra.py", "")
    assert layer_problems(sources) == [
        "hetswarm/plugins/extra.py: module hetswarm.plugins.extra has no layer: add it to LAYERS in tests/test_layers.py"
    ]


def test_a_cycle_between_packages_is_reported():
    sources = fake("hetswarm.experiments.validate", "def f():\n    from hetswarm.report import viewer\n")
    sources["hetswarm.report.viewer"] = ("", "from hetswarm.experiments.validate import MANIFEST\n")
    assert cycles(import_graph(sources)) == [["hetswarm.experiments", "hetswarm.report", "hetswarm.experiments"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]


def test_a_cycle_between_modules_is_reported():
    """A cycle of function-level imports inside one package is a cycle too (the package graph misses it)."""
    sources = fake("hetswarm.experiments.validate", "def f():\n    from hetswarm.experiments import ablation\n")
    sources["hetswarm.experiments.ablation"] = ("", "from hetswarm.experiments.validate import MANIFEST\n")
    assert cycles(import_graph(sources)) == []
    assert cycles(module_graph(sources)) == [
        ["hetswarm.experiments.ablation", "hetswarm.experiments.validate", "hetswarm.experiments.ablation"]
    ]


def test_a_long_module_is_reported():
    """The size check counts lines per module, with the command modules' own, lower limit."""
    sources = fake("hetswarm.experiments.validate", "x = 1\n" * 450)
    sources["hetswarm.commands.studies"] = ("hetswarm/commands/studies.py", "x = 1\n" * 250)
    sources["hetswarm.commands.check"] = ("hetswarm/commands/check.py", "x = 1\n" * 249)
    sources["hetswarm.sim.kernel"] = ("hetswarm/sim/kernel.py", "x = 1\n" * 900)
    assert oversized(sources) == [
        "hetswarm/experiments/validate.py: 450 lines, the limit is under 450",
        "hetswarm/commands/studies.py: 250 lines, the limit is under 250",
    ]


def test_a_command_module_importing_another_is_reported():
    sources = fake("hetswarm.commands.studies", "def f():\n    from hetswarm.commands.validate import report\n")
    sources["hetswarm.commands.validate"] = ("hetswarm/commands/validate.py", "from hetswarm.studies import x\n")
    assert sibling_command_imports(sources) == ["hetswarm/commands/studies.py:2 imports hetswarm.commands.validate"]


@pytest.mark.parametrize(
    "source, line",
    [
        (
            "try:\n    from hetswarm.report.viewer import write_replay\nexcept ImportError:\n    write_replay = None\n",
            1,
        ),
        (
            "def f():\n    try:\n        from .. import io\n    except (ValueError, ModuleNotFoundError):\n        pass\n",
            2,
        ),
        ("try:\n    import hetswarm.io\nexcept:\n    pass\n", 1),
        ("try:\n    paths += snapshot_strip(trace)\nexcept ImportError:\n    pass\n", 1),
    ],
)
def test_an_import_error_guard_around_own_modules_is_reported(source, line):
    assert [found[0] for found in import_guards(source, "hetswarm.model.arenas", MODULES)] == [line]


@pytest.mark.parametrize(
    "source",
    [
        "try:\n    from typer._click.exceptions import ClickException\nexcept ImportError:\n    ClickException = None\n",
        "try:\n    from hetswarm import io\nexcept ValueError:\n    pass\n",
        "try:\n    x = int('1')\nexcept ValueError:\n    pass\n",
        "for name in MODULES:\n    try:\n        importlib.import_module(name)\n    except ImportError:\n        continue\n",
    ],
)
def test_other_try_blocks_pass(source):
    assert import_guards(source, "hetswarm.model.arenas", MODULES) == []
