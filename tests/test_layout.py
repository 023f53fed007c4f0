"""The one-way layering: the algorithm (sb3_core) imports neither the training tools (sb3_core.zoo) nor the
environments; the environments import neither; no module of the packages imports itself through others; the result
checks are tools (sb3_core.zoo.checks) and benchmarks/ is only stand-alone throughput scripts that nothing imports;
and a model saved before the tools moved still loads."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch as th

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
#: The result checks and probes, each run as ``python -m sb3_core.zoo.checks.NAME``.
CHECKS = ("action_check", "floors", "latent_probe", "loss_check", "split_check")


def _modules_after(code: str) -> set[str]:
    """Top-level module names imported by ``code`` in a fresh interpreter."""
    script = f"import sys, json\n{code}\nprint(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} | "
    script += "{m for m in sys.modules if m.startswith('sb3_core')})))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_the_algorithm_imports_torch_gymnasium_and_sb3_only() -> None:
    loaded = _modules_after("import sb3_core\nfrom sb3_core import CoReSAC, PAPER_EQUATIONS")
    assert {"torch", "gymnasium", "stable_baselines3"} <= loaded
    forbidden = {"rl_zoo3", "optuna", "matplotlib", "pandas", "ray", "distracting_envs", "dm_control", "robosuite"}
    assert not forbidden & loaded, forbidden & loaded
    assert not any(name.startswith("sb3_core.zoo") for name in loaded)


def test_the_environments_import_no_algorithm_or_tool() -> None:
    loaded = _modules_after("import distracting_envs, gymnasium as gym\ngym.make('DCS/cartpole-swingup-clean-v0')")
    assert not {"sb3_core", "stable_baselines3", "rl_zoo3", "torch"} & loaded


def _imported_top_level_names(path: Path) -> set[str]:
    """The first component of every absolute import in ``path`` (``import a.b`` and ``from a.b import c`` give a)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _package_modules() -> dict[str, Path]:
    """Every module of the two packages by its dotted name (a package by its ``__init__.py``)."""
    modules = {}
    for package in ("sb3_core", "distracting_envs"):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere in its file: at the top, inside a function or under
    ``TYPE_CHECKING`` (each is a dependency a reader follows). ``from a import b`` is an import of ``a.b`` where that
    is a module, else of ``a``."""
    modules = _package_modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        imported = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                imported |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([node.module] if node.module else []))
                names = [f"{base}.{alias.name}" for alias in node.names]
                imported |= {module if module in modules else base for module in names}
        graph[name] = {target for target in imported if target in modules and target != name}
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan): each holds an import circle."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_no_module_of_the_packages_imports_itself_through_others() -> None:
    # A circle makes a reader hold both modules at once and breaks when one's top-level import moves; a lazy import
    # or one under TYPE_CHECKING hides it from Python, not from the reader, so those count as well.
    graph = _import_graph()
    assert {"sb3_core.core_sac", "sb3_core.update", "sb3_core.zoo.plot"} <= set(graph)
    assert "sb3_core.update" in graph["sb3_core.core_sac"] and "sb3_core.losses" in graph["sb3_core.update"]
    assert _circles(graph) == []
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_nothing_imports_a_benchmark_script() -> None:
    # benchmarks/ holds throughput scripts, each one file read and run alone: neither a test, a package module nor
    # another benchmark imports one (by a sys.path edit or from beside it). What is imported lives in a package.
    scripts = {path.stem for path in (ROOT / "benchmarks").glob("*.py")}
    assert scripts and not scripts & set(CHECKS)
    for folder in ("tests", "sb3_core", "distracting_envs", "zoo_configs", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            assert not _imported_top_level_names(path) & scripts, path.relative_to(ROOT)
    for path in sorted((ROOT / "tests").glob("*.py")):
        lines = path.read_text(encoding="utf-8").splitlines()
        edits = [line for line in lines if ("sys.path.insert(" in line or "sys.path.append(" in line)]
        assert not [line for line in edits if "benchmarks" in line], path.name


def test_the_result_checks_import_as_tools_and_parse_their_flags() -> None:
    # Each check imports as a module of the tools layer (no sys.path edit, no script beside it) and its
    # ``python -m`` entry point parses its flags: ``--help`` exits 0 through argparse.
    modules = [f"sb3_core.zoo.checks.{name}" for name in CHECKS] + ["sb3_core.zoo.carry_cells"]
    code = f"""
import contextlib, importlib, io
for name in {modules!r}:
    module = importlib.import_module(name)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            module.main(["--help"])
    except SystemExit as exit:
        assert exit.code == 0, (name, exit.code)
    else:
        raise AssertionError(name + " --help did not exit")
"""
    loaded = _modules_after(code)
    assert set(modules) | {"sb3_core.zoo.checks.appended_csv"} <= loaded
    assert not {path.stem for path in (ROOT / "benchmarks").glob("*.py")} & loaded


def test_a_model_saved_before_the_tools_moved_loads_and_acts_the_same() -> None:
    from sb3_core import CoReSAC

    model = CoReSAC.load(DATA / "coresac_tiny_before_layout.zip", device="cpu")
    saved = np.load(DATA / "coresac_tiny_before_layout_predict.npz")
    th.manual_seed(0)
    action, state = model.predict(saved["obs"], deterministic=True)
    # fp32 kernels differ in the last bit between CPU kinds (AVX2 against AVX-512: one ulp, 2.4e-7, in the
    # stochastic state). 1e-5 absolute holds that; a different sample (another torch seed) moves the same state by
    # about 2.6, and different weights move the action, so a real regression still fails.
    np.testing.assert_allclose(action, saved["action"], rtol=0, atol=1e-5)
    for i, part in enumerate(state):
        np.testing.assert_allclose(part, saved[f"state{i}"], rtol=0, atol=1e-5, err_msg=f"state part {i}")


def test_license_and_citation_files_match_the_package_metadata():
    import configparser

    import yaml

    root = Path(__file__).resolve().parents[1]
    metadata = configparser.ConfigParser()
    metadata.read(root / "setup.cfg")
    assert metadata["metadata"]["license"] == "MIT"
    assert (root / "LICENSE").read_text().startswith("MIT License")
    citation = yaml.safe_load((root / "CITATION.cff").read_text())
    assert citation["version"] == metadata["metadata"]["version"] and citation["license"] == "MIT"
    paper = citation["preferred-citation"]
    assert (
        paper["title"].startswith("Robust Robotic Control from Pixels")
        and paper["authors"][0]["family-names"] == "Srivastava"
    )
