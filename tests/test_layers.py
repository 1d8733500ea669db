"""The four parts and their one direction of dependence: truckbus <- plant_sim, ecu_diag
<- bench. The ECU's run time (``ecu-diag run`` and ``replay``) loads neither the plant,
nor the bench (its live view among it), nor their libraries; measured in a fresh
interpreter, not by grep."""

from __future__ import annotations

import ast
import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
OURS = {"truckbus", "plant_sim", "ecu_diag", "bench"}
MAY_IMPORT = {"truckbus": set(), "plant_sim": {"truckbus"}, "ecu_diag": {"truckbus"},
              "bench": {"truckbus", "plant_sim", "ecu_diag"}}
# the one arrow upwards: ecu-diag's off-board sub-commands load the bench when asked for
LAZY = {("ecu_diag/cli.py", "bench")}
NOT_AT_RUN_TIME = ("plant_sim", "bench", "faultdiagnosistoolbox", "sympy", "matplotlib",
                   "scipy", "numpy", "numba", "bokeh", "tornado", "j1939", "markdown")


def _imports(path: Path) -> list[tuple[str, bool]]:
    """(top-level package, imported at module level) for every import in ``path``."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for node in tree.body:                    # module-level if/try blocks count as top level
        if isinstance(node, (ast.If, ast.Try)):
            top |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name.split(".")[0], id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.module.split(".")[0], id(node) in top))
    return out


# the source modules (not the compiled vehicles' copies numba keeps under __pycache__)
@pytest.mark.parametrize("path", sorted(p for part in OURS for p in (ROOT / part).rglob("*.py")
                                        if "__pycache__" not in p.parts),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_a_higher_part(path):
    part = path.relative_to(ROOT).parts[0]
    for mod, at_top in _imports(path):
        if mod not in OURS or mod == part:
            continue
        if (str(path.relative_to(ROOT)), mod) in LAZY:
            assert not at_top, f"{path.name} may load {mod} only inside the command that needs it"
            continue
        assert mod in MAY_IMPORT[part], f"{path.relative_to(ROOT)} imports {mod}"


def _module_graph() -> dict[str, set[str]]:
    """Each of our modules -> the modules of ours it imports, anywhere in it: at the top,
    in a function (a lazy import) or under TYPE_CHECKING."""
    files = {}
    for p in (p for part in OURS for p in (ROOT / part).rglob("*.py")):
        if "__pycache__" not in p.parts:
            rel = p.relative_to(ROOT).with_suffix("").parts
            files[".".join(rel[:-1] if rel[-1] == "__init__" else rel)] = p
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(up + [base] if base else up)
                out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                        for a in node.names}
        graph[name] = {m for m in out if m in files and m != name}
    return graph


def test_no_import_cycles_not_even_lazy_ones():
    """A cycle hidden by an import inside a function is still a cycle: the modules cannot
    be read, tested or moved one without the other."""
    graph, done, path = _module_graph(), set(), []

    def visit(m: str) -> None:
        if m in path:
            raise AssertionError("import cycle: " + " -> ".join(path[path.index(m):] + [m]))
        if m in done:
            return
        path.append(m)
        for n in sorted(graph[m]):
            visit(n)
        path.pop()
        done.add(m)
    for m in sorted(graph):
        visit(m)


_PROBE = textwrap.dedent("""
    import atexit, json, sys
    out = sys.argv.pop(1)
    atexit.register(lambda: open(out, "w").write(json.dumps(sorted(sys.modules))))
    from ecu_diag.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def _loaded_by(tmp_path: Path, *args: str, stop_after_s: float | None = None) -> set[str]:
    """The top-level modules ``ecu-diag ARGS`` has loaded when it exits (stopped with
    SIGTERM after ``stop_after_s``, if given)."""
    out = tmp_path / "modules.json"
    p = subprocess.Popen([sys.executable, "-c", _PROBE, str(out), *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        if stop_after_s is not None:
            time.sleep(stop_after_s)
            p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        p.kill()
    assert p.returncode == 0, err
    return {m.split(".")[0] for m in json.loads(out.read_text())}


@pytest.fixture(scope="module")
def plant_log(tmp_path_factory):
    log = tmp_path_factory.mktemp("log") / "plant.log"
    subprocess.run([sys.executable, "-m", "plant_sim", "run", "--cycle", "eudc", "--duration", "3",
                    "--log", str(log), "--quiet"], check=True, timeout=120, cwd=ROOT)
    return log


@pytest.mark.slow
@pytest.mark.parametrize("system", [1, 2, 3])
def test_ecu_replay_loads_neither_plant_nor_bench_nor_their_libraries(tmp_path, plant_log, system):
    loaded = _loaded_by(tmp_path, "replay", str(plant_log), "--system", str(system))
    assert {"ecu_diag", "truckbus", "cantools", "can"} <= loaded       # the probe saw the run
    assert not loaded & set(NOT_AT_RUN_TIME)


@pytest.mark.slow
def test_ecu_run_loads_neither_plant_nor_bench_nor_their_libraries(tmp_path):
    loaded = _loaded_by(tmp_path, "run", "--system", "3", "-i", "virtual", "-c", "layers",
                        stop_after_s=3.0)
    assert {"ecu_diag", "truckbus", "can"} <= loaded
    assert not loaded & set(NOT_AT_RUN_TIME)


@pytest.mark.slow
def test_off_board_commands_still_answer_under_ecu_diag():
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "calibrate", "--help"], capture_output=True,
                       text=True, timeout=60, cwd=ROOT)
    assert p.returncode == 0 and "usage: ecu-diag calibrate" in p.stdout and "--shipped" in p.stdout


@pytest.mark.slow
def test_the_live_view_is_off_board():
    """bench.view is the bench's: no module of the on-board packages, nor of the plant or
    the bus contract, imports it, at module level or inside a function."""
    for part in ("truckbus", "plant_sim", "ecu_diag"):
        for path in (ROOT / part).rglob("*.py"):
            if "__pycache__" in path.parts:
                continue
            tree = ast.parse(path.read_text())
            names = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
            names += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            assert not [m for m in names if m.startswith("bench.view")], path
