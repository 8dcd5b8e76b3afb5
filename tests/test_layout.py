"""The package layout's promises: the simulator package knows no learning library."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tempfile
from pathlib import Path


def test_import_heli_mj_loads_no_learning_library() -> None:
    """`import heli_mj` (and its batched environment) leaves torch, tensordict and torchrl unloaded."""
    code = (
        "import sys, heli_mj, heli_mj.batched_env, heli_mj.flight; "
        "heli_mj.load('track').reset(); "
        "print(','.join(m for m in ('torch', 'tensordict', 'torchrl') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"heli_mj imported {out.stdout.strip()}"
    # and the check itself can see such an import:
    code_torch = code.replace("import sys, heli_mj", "import sys, torch, heli_mj")
    out = subprocess.run([sys.executable, "-c", code_torch], capture_output=True, text=True, check=True)
    assert "torch" in out.stdout


def test_eval_lqr_and_record_load_no_torch(tmp_path) -> None:
    """`heli eval --controller lqr` and `heli record` fly without torch: it is imported only where a policy
    is loaded (the CLI names its errors from the torch-free agents.errors)."""
    rrd = tmp_path / "f.rrd"
    code = (
        "import sys; from heli.cli import main; "
        "assert main(['eval', '--controller', 'lqr', '--duration', '0.3', '--no-progress']) == 0; "
        f"assert main(['record', '--controller', 'lqr', '--start', '0,0,1', '--duration', '0.3', '--out', {str(rrd)!r}]) == 0; "
        "print('LOADED:' + ','.join(m for m in ('torch', 'tensordict', 'torchrl') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines()[-1] == "LOADED:", out.stdout[-500:]


ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("aero", "heli_mj", "viz", "agents", "agents.sac", "heli", "benchmarks", "tools")
"""The first-party packages, lowest layer first (docs/DESIGN.md's layout table; `agents/sac/` is a row of its
own: `agents` imports no torch, `agents.sac` does)."""
TORCH_LAYER = "agents.sac"
LEARNING_LIBRARIES = {"torch", "tensordict", "torchrl", "optuna", "onnx"}
"""What the torch line keeps out of every package below `agents.sac`."""
LAZY_UPWARD = {("agents", "agents.sac")}
"""The one import that points up the table: `agents` opens a SAC policy file through `agents.sac.policy`,
imported inside the function that loads it (agents.controllers.load_policy_file), never at a module's top."""


def folder(package: str) -> Path:
    return ROOT / Path(*package.split("."))


def package_of(module: str) -> str | None:
    """The first-party package (the longest of PACKAGES) a dotted module name belongs to, or None."""
    owners = [p for p in PACKAGES if module == p or module.startswith(p + ".")]
    return max(owners, key=len) if owners else None


def allowed_imports() -> dict[str, tuple[set[str], dict[str, set[str]]]]:
    """docs/DESIGN.md's "may import" cell of each package: (what every module may import, what one module
    may import besides: `(gym.py: gymnasium)`)."""
    table = {}
    for line in (ROOT / "docs/DESIGN.md").read_text().splitlines():
        m = re.match(r"^\| `([\w/]+)/` \|.*\| ([^|]*) \|$", line)
        name = m.group(1).replace("/", ".") if m else None
        if name in PACKAGES:
            cell = m.group(2)
            extra = {
                f: {n.strip() for n in names.split(",")}
                for f, names in re.findall(r"\((\S+\.py): ([^)]*)\)", cell)
            }
            common = {n.strip() for n in re.sub(r"\([^)]*\)", "", cell).split(",") if n.strip()}
            table[name] = (common, extra)
    assert set(table) == set(PACKAGES), f"docs/DESIGN.md's table lacks {set(PACKAGES) - set(table)}"
    return table


def _names(node: ast.AST) -> set[str]:
    """The modules one import statement names (absolute imports; `from a import b` gives a.b where that is
    a module of ours, else a)."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    found = set()
    if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
        for a in node.names:
            sub = f"{node.module}.{a.name}"
            is_module = (ROOT / Path(*sub.split("."))).with_suffix(".py").is_file()
            found.add(sub if is_module else node.module)
    return found


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, at its top or inside a function."""
    return set().union(*(_names(node) for node in ast.walk(ast.parse(path.read_text()))))


def top_level_imports(path: Path) -> set[str]:
    """The modules a file imports when it is imported: every import outside a function body."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if not isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                found.update(_names(child))
                visit(child)

    visit(ast.parse(path.read_text()))
    return found


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_every_import_follows_the_layering_table() -> None:
    """A module imports the standard library, its own package and what its package's row of docs/DESIGN.md
    names, nothing else: so `viz` never imports `agents`, and no learning library sits below `agents.sac`."""
    table = allowed_imports()
    wrong = []
    for package in PACKAGES:
        common, extra = table[package]
        for path in sorted(folder(package).glob("*.py")):
            may = common | extra.get(path.name, set()) | {package.split(".")[0]}
            assert PACKAGES.index(package) >= PACKAGES.index(TORCH_LAYER) or not may & LEARNING_LIBRARIES, (
                f"docs/DESIGN.md lets {package}/{path.name} import {may & LEARNING_LIBRARIES}"
            )
            for name in imported_modules(path):
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "__future__" and top not in may:
                    wrong.append(f"{package}/{path.name} imports {name}")
    assert wrong == []
    # and the check sees such an import: viz importing agents, as it once did
    assert "agents.evaluate" in imported_modules_of_text("from agents.evaluate import evaluate\n")


def test_no_package_imports_one_above_it() -> None:
    """The packages are layers: each imports only those before it in PACKAGES (docs/DESIGN.md's table, lowest
    first), so no circle can run between packages. The one exception, LAZY_UPWARD, is an import inside a
    function: `agents` loads a SAC policy file from `agents.sac` without importing torch at its top."""
    wrong = []
    for package in PACKAGES:
        below = set(PACKAGES[: PACKAGES.index(package) + 1])
        for path in sorted(folder(package).glob("*.py")):
            eager = top_level_imports(path)
            for name in imported_modules(path):
                owner = package_of(name)
                if owner is None or owner in below:
                    continue
                if (package, owner) in LAZY_UPWARD and name not in eager:
                    continue
                wrong.append(f"{package}/{path.name} imports {name}")
    assert wrong == []
    # and the check sees the exception's abuse: agents.sac imported at a module's top
    assert "agents.sac.policy" in top_level_imports_of_text("from agents.sac.policy import load_policy\n")
    assert "agents.sac.policy" not in top_level_imports_of_text(
        "def f():\n    from agents.sac.policy import load_policy\n"
    )


def top_level_imports_of_text(text: str) -> set[str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.py"
        path.write_text(text)
        return top_level_imports(path)


def imported_modules_of_text(text: str) -> set[str]:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "m.py"
        path.write_text(text)
        return imported_modules(path)


def test_no_import_circle_among_our_modules() -> None:
    """No first-party module reaches itself through imports (top-level or inside functions): the circle
    controllers -> policy -> controllers was broken by moving task_definition into heli_mj.tasks."""
    modules = {module_name(p): p for pkg in PACKAGES for p in folder(pkg).glob("*.py")}
    graph = {m: {i for i in imported_modules(p) if i in modules and i != m} for m, p in modules.items()}
    circles = []
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                circles.append(" -> ".join([*path[path.index(n) :], n]))
            elif n not in state:
                visit(n, [*path, n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert circles == []


def test_the_command_modules_import_nothing_heavy_at_their_top() -> None:
    """`import heli.cli` (every subcommand module) loads neither MuJoCo, dm_control nor torch: each command
    imports its work when it runs, so `heli --help` and a typo stay quick (heli.demo's top-level import of
    agents.evaluate cost every start-up 0.9 s)."""
    heavy = ("mujoco", "dm_control", "torch", "heli_mj.helicopter", "scipy")
    code = f"import sys, heli.cli; print(','.join(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import heli.cli loaded {out.stdout.strip()}"


def test_the_docs_list_the_packages_of_the_layering_table() -> None:
    """docs/index.md's package list and docs/DESIGN.md's layout table name the first-party packages of
    PACKAGES, no more and no fewer, in its order (lowest layer first)."""
    index = re.findall(r"^- `([\w.]+)`: ", (ROOT / "docs/index.md").read_text(), flags=re.M)
    assert tuple(index) == PACKAGES, index
    rows = re.findall(r"^\| `([\w/]+)/` \|", (ROOT / "docs/DESIGN.md").read_text(), flags=re.M)
    design = [r.replace("/", ".") for r in rows if r.replace("/", ".") in PACKAGES or "." not in r]
    assert tuple(p for p in design if p in PACKAGES) == PACKAGES, design
    packaged = re.search(r"^packages = \[(.*)\]$", (ROOT / "pyproject.toml").read_text(), flags=re.M)[1]
    wheel = {p.strip().strip('"') for p in packaged.split(",")}
    assert wheel >= set(PACKAGES) - {"benchmarks", "tools"} and not wheel & {"benchmarks", "tools"}
