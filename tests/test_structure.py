"""The package's architecture, checked: one door to the C core, no private names
across modules, and layers that import only downwards (docs/architecture.md).

The checker works on the source (``ast``), so lazy imports inside functions count as
well; it is itself tested on small made-up packages, so that it is known to fail when
a rule is broken."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "cstsim"

# rank of each layer: a module may import from a lower rank, or from its own layer
# (its own subpackage); layers of equal rank (analysis, export) may not import each
# other. The foundation is the top-level modules: the binding, errors, text, files.
LAYERS = {"": 0, "model": 1, "io": 2, "analysis": 3, "export": 3, "observe": 4, "cli": 5}
BINDING = "cstsim.core"
TOP = {"cstsim", "cstsim.__main__"}  # the package's front: may import any layer


@dataclass(frozen=True)
class Violation:
    module: str
    line: int
    rule: str
    detail: str

    def __str__(self) -> str:
        return f"{self.module}:{self.line}: {self.rule}: {self.detail}"


def module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute name a ``from ... import`` refers to."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) >= 2 and parts[1] in LAYERS else ""


def imported(module: str, is_package: bool, tree: ast.AST):
    """(line, imported module, imported names) for every import in ``tree``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            target = resolve(module, is_package, node)
            names = [a.name for a in node.names]
            yield node.lineno, target, names


def check_source(module: str, is_package: bool, source: str, known: set[str]) -> list[Violation]:
    """Every rule the module at ``module`` breaks; ``known`` are the package's modules."""
    out: list[Violation] = []
    tree = ast.parse(source)
    own = layer(module)
    for line, target, names in imported(module, is_package, tree):
        # from a package, a name may be a submodule: check those as modules
        submodules = [n for n in names if f"{target}.{n}" in known]
        plain = [n for n in names if n not in submodules]
        modules = [target] + [f"{target}.{n}" for n in submodules]
        for mod in modules:
            if mod.endswith("._core") or mod == "cstsim._core":
                if module != BINDING:
                    out.append(Violation(module, line, "binding", f"imports {mod}"))
            if not mod.startswith("cstsim") or module in TOP:
                continue
            theirs = layer(mod)
            if mod not in TOP and theirs != own and LAYERS[theirs] >= LAYERS[own]:
                out.append(
                    Violation(module, line, "layers", f"{own or 'foundation'} imports {mod}")
                )
            if mod in TOP and module not in TOP and set(plain) - {"__version__"}:
                out.append(Violation(module, line, "layers", f"imports {plain} from {mod}"))
        if target.startswith("cstsim") and target != module:
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            private = [n for n in private if f"{target}.{n}" not in known]
            if private:
                out.append(Violation(module, line, "private", f"imports {private} from {target}"))
    return out


def package_modules(root: Path) -> dict[str, tuple[Path, bool]]:
    return {
        module_name(p, root): (p, p.name == "__init__.py")
        for p in sorted(root.rglob("*.py"))
        if p.name != "_build_core.py"  # the build script, run by pip, not imported
    }


def check_package(root: Path) -> list[Violation]:
    mods = package_modules(root)
    known = set(mods) | {"cstsim._core"}
    out = []
    for name, (path, is_pkg) in mods.items():
        out += check_source(name, is_pkg, path.read_text(), known)
    return out


def test_the_package_keeps_its_architecture():
    found = check_package(PACKAGE)
    assert not found, "architecture rules broken:\n" + "\n".join(map(str, found))


def test_every_module_sits_in_a_known_layer():
    for name in package_modules(PACKAGE):
        parts = name.split(".")
        if len(parts) > 2:
            assert parts[1] in LAYERS, f"{name}: subpackage {parts[1]!r} has no layer"


# --- the checker itself, on made-up modules --------------------------------------------

KNOWN = {
    "cstsim",
    "cstsim._core",
    "cstsim.core",
    "cstsim.text",
    "cstsim.model",
    "cstsim.model.params",
    "cstsim.io.logs",
    "cstsim.analysis",
    "cstsim.analysis.replay",
    "cstsim.export.fmu",
    "cstsim.cli",
    "cstsim.cli.run",
}


def rules(module: str, source: str, is_package: bool = False) -> set[str]:
    return {v.rule for v in check_source(module, is_package, source, KNOWN)}


@pytest.mark.parametrize(
    "module, source, expected",
    [
        ("cstsim.model.params", "from .._core import lib\n", {"binding"}),
        ("cstsim.analysis.replay", "def f():\n    from cstsim._core import ffi\n", {"binding"}),
        ("cstsim.analysis.replay", "from .. import _core\n", {"binding"}),
        ("cstsim.core", "from ._core import ffi, lib\n", set()),
        ("cstsim.analysis.replay", "from ..io.logs import _span\n", {"private"}),
        ("cstsim.analysis.replay", "from ..io.logs import span\n", set()),
        ("cstsim.model.params", "from ..analysis.replay import replay\n", {"layers"}),
        ("cstsim.model.params", "def f():\n    from ..analysis import replay\n", {"layers"}),
        ("cstsim.analysis.replay", "from ..cli.run import cmd_run\n", {"layers"}),
        ("cstsim.analysis.replay", "from ..export.fmu import export\n", {"layers"}),
        ("cstsim.io.logs", "from ..analysis.replay import kinematics\n", {"layers"}),
        ("cstsim.text", "from .model.params import ParameterSet\n", {"layers"}),
        ("cstsim.analysis.replay", "from ..model.params import ParameterSet\n", set()),
        ("cstsim.cli.run", "from ..analysis import replay\n", set()),
        ("cstsim.model.params", "from .. import __version__\n", set()),
        ("cstsim.model.params", "from .. import simulate\n", {"layers"}),
        ("cstsim", "from .analysis import replay\n", set()),
    ],
)
def test_the_checker_catches_each_broken_rule(module, source, expected):
    is_package = module.count(".") == 0
    assert rules(module, source, is_package) == expected
