"""The map of the code (docs/architecture.md), checked from the source: every module of
``sdp_drake/``, ``systems/`` and ``models/`` sits in one layer, imports only its own layer and
the ones below, and the import graph has no cycle. An import inside a function says why."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FOLDERS = {"sdp_drake": "sdp_drake", "systems": "sdp_drake.systems", "models": "sdp_drake.models"}

# Bottom to top. A module may import its own layer and the layers below it, never one above.
LAYERS: list[tuple[str, list[str]]] = [
    ("base: no Drake, no torch", [
        "errors", "skills", "actions", "stats", "typed_config", "parallel", "job_journal", "models",
        "checkpoint_names", "chain_tasks", "demo_layout", "state_files", "demos", "data_recipe", "analysis",
        "comparison", "targets", "browser", "diagrams", "gym", "skill_motion"]),
    ("policy: torch, no Drake", [
        "policy", "policy.config", "policy.text", "policy.vlm", "policy.router", "policy.dit", "policy.diffusion",
        "policy.image_cache", "policy.data", "policy.prompts", "policy.model", "policy.checkpoint",
        "policy.train_config", "policy.skill_probe", "policy.skill_gain", "provenance"]),
    ("world: the station in Drake", [
        "systems", "systems.arm", "systems.kinematics", "systems.controller", "systems.scenario", "systems.renderer",
        "systems.tasks", "systems.frame_hold", "systems.station"]),
    ("systems in the loop: policies and the expert", [
        "systems.policy_system", "systems.sdp_policy", "systems.expert_plans",
        "systems.excursions", "systems.expert"]),
    ("the closed loop", ["systems.rollout"]),
    ("scenes and episodes", ["systems.scene", "systems.policy_loop"]),
    ("episode kinds", ["systems.chains", "systems.steer", "systems.skill_plan", "systems.expert_episode"]),
    ("commands", [
        "systems.collect", "systems.recipe_run", "systems.collect_cli", "systems.render", "systems.eval_job",
        "systems.evaluate",
        "systems.sim_cli", "systems.tasks_cli", "systems.diagnose", "systems.skill_report", "gym.env", "gym.policies",
        "lerobot_export", "policy.train", "policy.plot_log"]),
    ("the command line", ["cli"]),
]
# Why an import may sit inside a function (its `# lazy:` comment says which).
LAZY_REASONS = ("optional dependency", "free of Drake", "keeps torch out")


def module_files() -> dict[str, Path]:
    """Dotted module name (without the leading ``sdp_drake.``) -> its file."""
    out = {}
    for folder, package in FOLDERS.items():
        for path in (REPO / folder).rglob("*.py"):
            parts = [package, *path.relative_to(REPO / folder).with_suffix("").parts]
            name = ".".join(p for p in parts if p != "__init__")
            out[name.removeprefix("sdp_drake").lstrip(".") or "sdp_drake"] = path
    return out


def _type_checking_only(tree: ast.Module) -> set[int]:
    """Line numbers of the imports under ``if TYPE_CHECKING:`` (annotations only: no import at run time)."""
    return {n.lineno for node in tree.body if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
            for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))}


def imports(path: Path, known: set[str]) -> list[tuple[str, int, bool]]:
    """(imported project module, line, inside a function) for each import of ``path``."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_only(tree)
    inner = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
             for n in ast.walk(f)}
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Import, ast.ImportFrom)) or node.lineno in skip:
            continue
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names])
        for full in names:
            short = full.removeprefix("sdp_drake").lstrip(".") if full.startswith("sdp_drake") else None
            if short in known:
                out.append((short, node.lineno, id(node) in inner))
    return out


def import_graph(files: dict[str, Path]) -> dict[str, set[str]]:
    known = set(files) | {"sdp_drake"}
    return {m: {t for t, _, _ in imports(p, known) if t != m} for m, p in files.items()}


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path (its first node repeated at the end), or None."""
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt] if nxt in path else [node, nxt]
            if nxt not in state and (found := visit(nxt, path + [nxt])):
                return found
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start, [start])):
            return found
    return None


def layer_of() -> dict[str, int]:
    return {m: i for i, (_, mods) in enumerate(LAYERS) for m in mods}


def test_every_module_has_one_layer() -> None:
    files = module_files()
    listed = [m for _, mods in LAYERS for m in mods]
    assert len(listed) == len(set(listed)), "a module listed twice"
    assert sorted(set(files) - {"sdp_drake"} - set(listed)) == [], "modules missing from LAYERS"
    assert sorted(set(listed) - set(files)) == [], "LAYERS names modules that do not exist"


def test_no_import_goes_up_a_layer_and_none_goes_round() -> None:
    files = module_files()
    layer = layer_of()
    up = [f"{m} ({LAYERS[layer[m]][0]}) imports {t} ({LAYERS[layer[t]][0]})"
          for m, targets in import_graph(files).items() if m in layer for t in targets
          if t in layer and layer[t] > layer[m]]
    assert up == []
    assert cycle(import_graph(files)) is None


def test_an_import_inside_a_function_says_why() -> None:
    unexplained = []
    for name, path in module_files().items():
        lines = path.read_text().splitlines()
        tree = ast.parse(path.read_text())
        for f in ast.walk(tree):
            if not isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(f):
                if not isinstance(node, (ast.Import, ast.ImportFrom)):
                    continue
                module = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                if not module or module.split(".")[0] not in ("sdp_drake", "pydrake", "torch"):
                    continue
                said = " ".join(lines[max(0, node.lineno - 2):node.end_lineno])
                reason = re.search(r"# lazy: (.*)", said)
                if not (reason and any(r in reason.group(1) for r in LAZY_REASONS)):
                    unexplained.append(f"{path.relative_to(REPO)}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    assert unexplained == []


@pytest.mark.parametrize("graph, found", [
    ({"a": {"b"}, "b": {"c"}, "c": set()}, False),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, True),
    ({"a": {"a"}}, True),
])
def test_the_cycle_finder_finds_cycles(graph: dict[str, set[str]], found: bool) -> None:
    assert (cycle(graph) is not None) == found


def test_the_checks_see_an_upward_import(tmp_path: Path) -> None:
    """The scanner reads a module that imports a command: the edge it reports goes up."""
    low = tmp_path / "low.py"
    low.write_text("from sdp_drake.systems.evaluate import evaluate\n\ndef f():\n    from sdp_drake.cli import main\n")
    found = imports(low, {"systems.evaluate", "cli"})
    assert [(t, inner) for t, _, inner in found] == [("systems.evaluate", False), ("cli", True)]
    layer = layer_of()
    assert layer["systems.evaluate"] > layer["systems.rollout"] and layer["cli"] == len(LAYERS) - 1


def large_functions(source: str) -> list[str]:
    """``name: N lines, M parameters`` of each function of ``source`` over 80 lines or 10
    parameters (self and cls not counted)."""
    large = []
    for f in ast.walk(ast.parse(source)):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
            params = [*f.args.posonlyargs, *f.args.args, *f.args.kwonlyargs]
            count = len(params) - (params[:1] != [] and params[0].arg in ("self", "cls"))
            lines = f.end_lineno - f.lineno + 1
            if lines > 80 or count > 10:
                large.append(f"{f.name}: {lines} lines, {count} parameters")
    return large


def test_functions_stay_small() -> None:
    found = [f"{path.relative_to(REPO)}: {line}" for path in module_files().values()
             for line in large_functions(path.read_text())]
    assert found == []


def test_the_size_check_counts_lines_and_parameters() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(79))
    assert large_functions(f"def f():\n{body}") == []  # 80 lines
    assert large_functions(f"def f():\n{body}    x = 0\n") == ["f: 81 lines, 0 parameters"]
    ten = ", ".join(f"a{i}" for i in range(10))
    assert large_functions(f"class C:\n    def m(self, {ten}):\n        pass\n") == []
    assert large_functions(f"def g({ten}, *, b=1):\n    pass\n") == ["g: 2 lines, 11 parameters"]
