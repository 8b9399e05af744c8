"""How the package imports: the plugin registers without optional SDKs, the policy and env import none, no cycles.

The first two tests run Python in a subprocess, so that what they block or observe in ``sys.modules`` does not
depend on what other tests imported before. The graph tests read the source with ``ast`` and import nothing.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import lerobot_emma

PACKAGE_DIR = Path(lerobot_emma.__file__).parent
# The optional SDKs (extras ``hardware`` and ``aria``, and the Aria Client SDK) and scikit-learn (phase labelling).
OPTIONAL_SDKS = ("can", "dynamixel_sdk", "projectaria_tools", "aria")
NOT_IMPORTED_BY_POLICY_OR_ENV = ("can", "dynamixel_sdk", "projectaria_tools", "sklearn")


RunCommand = Callable[..., subprocess.CompletedProcess[str]]


def python_command(code: str) -> list[str]:
    """The command running ``code`` (indented as in a test) in a fresh interpreter."""
    return [sys.executable, "-c", textwrap.dedent(code)]


def test_plugin_registers_every_type_without_optional_sdks(tmp_path: Path, run_command: RunCommand) -> None:
    """LeRobot's own discovery registers every EMMA type with the SDKs unimportable; using hardware names the extra."""
    code = f"""
        import sys
        from pathlib import Path

        for name in {OPTIONAL_SDKS!r}:
            sys.modules[name] = None  # "import name" now raises ImportError, as on a plain install

        from lerobot.cameras import CameraConfig
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.envs.configs import EnvConfig
        from lerobot.envs.factory import make_env_config
        from lerobot.policies.factory import make_policy_config
        from lerobot.robots import RobotConfig, make_robot_from_config
        from lerobot.teleoperators import TeleoperatorConfig
        from lerobot.utils.import_utils import register_third_party_plugins

        register_third_party_plugins()  # what every LeRobot CLI does; it only logs a plugin's import error
        assert "lerobot_policy_emma" in sys.modules, "LeRobot's discovery did not import lerobot_policy_emma"
        assert "emma" in PreTrainedConfig.get_known_choices()
        assert "emma" in EnvConfig.get_known_choices()
        assert {{"emma", "emma_sim"}} <= set(RobotConfig.get_known_choices())
        assert "emma_expert" in TeleoperatorConfig.get_known_choices()
        assert "aria" in CameraConfig.get_known_choices()

        assert make_policy_config("emma").type == "emma"
        assert make_env_config("emma").type == "emma"
        assert RobotConfig.get_choice_class("emma_sim")().type == "emma_sim"
        assert TeleoperatorConfig.get_choice_class("emma_expert")().type == "emma_expert"
        robot_config = RobotConfig.get_choice_class("emma")(calibration_dir=Path({str(tmp_path)!r}))
        assert robot_config.type == "emma"

        def fails_naming_extra(make, extra):
            try:
                make()
            except Exception as e:  # LeRobot's make_robot_from_config re-raises as ValueError with the message
                assert isinstance(e, ImportError) or isinstance(e.__cause__, ImportError), repr(e)
                assert f"pip install 'lerobot_policy_emma[{{extra}}]'" in str(e), str(e)
            else:
                raise AssertionError(f"{{make}} did not raise ImportError without the {{extra}} extra")

        from lerobot_emma.datasets.frames import VrsFrames
        from lerobot_emma.robots.emma import sim_devices
        from lerobot_emma.robots.emma.viperx_bus import ViperXArm
        from lerobot_emma.robots.tracer import TracerBase

        fails_naming_extra(lambda: make_robot_from_config(robot_config), "hardware")
        fails_naming_extra(lambda: ViperXArm("/dev/null"), "hardware")
        fails_naming_extra(TracerBase, "hardware")
        fails_naming_extra(lambda: sim_devices.TracerSim("emma_test"), "hardware")
        fails_naming_extra(lambda: VrsFrames(Path("recording.vrs")), "aria")
        """
    run_command(python_command(code), timeout=600)


# Prepended to the subprocess: a meta-path finder that records the stack first importing each watched module.
WATCH_IMPORTS = """
import sys
import traceback

WATCHED = {watched!r}
first_import = {{}}


class Recorder:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name in WATCHED and name not in first_import:
            first_import[name] = "".join(traceback.format_stack(limit=25))
        return None  # the regular finders import it


sys.meta_path.insert(0, Recorder)
"""


@pytest.mark.parametrize(
    "modules",
    [
        ("lerobot_emma.policies.emma.modeling_emma", "lerobot_emma.policies.emma.processor_emma"),
        ("lerobot_emma.envs.env",),
    ],
    ids=["policy", "env"],
)
def test_policy_and_env_import_no_optional_sdk_nor_sklearn(modules: tuple[str, ...], run_command: RunCommand) -> None:
    """Loading a policy or the env imports no hardware/Aria SDK and no scikit-learn (phase *labelling* only)."""
    code = (
        WATCH_IMPORTS.format(watched=NOT_IMPORTED_BY_POLICY_OR_ENV)
        + f"""
import importlib

for module in {modules!r}:
    importlib.import_module(module)
for name in WATCHED:
    if name in sys.modules:
        print(f"=== {{name}} imported from:\\n{{first_import.get(name, '(no stack recorded)')}}")
"""
    )
    proc = run_command(python_command(code), timeout=600)
    assert "===" not in proc.stdout, proc.stdout


# --- the import graph, read with ast -------------------------------------------------------------------------
# Every import statement counts, at module level, inside functions (lazy imports) and under TYPE_CHECKING: a lazy
# import defers a dependency but does not remove it, so a cycle through one is still a cycle. An edge goes to the
# module named (``from pkg import mod`` to ``pkg.mod``, ``from pkg import name`` to ``pkg``); the implicit import
# of a module's parent packages is not an edge. Packages are the names right under ``lerobot_emma`` (subpackages
# such as ``robots``, ``envs`` and top-level modules such as ``schema``).


def module_files() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (source file, is a package ``__init__``) for every module of ``lerobot_emma``."""
    out = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def imported_names(module: str, is_package: bool, tree: ast.AST) -> Iterator[tuple[str, int]]:
    """(absolute dotted name, line) of everything ``tree`` imports, ``from x import y`` as ``x.y``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")[: len(module.split(".")) - node.level + is_package]
                prefix = ".".join([*base, node.module] if node.module else base)
            else:
                prefix = node.module or ""
            for alias in node.names:
                yield f"{prefix}.{alias.name}", node.lineno


def import_graph() -> dict[str, dict[str, str]]:
    """Module -> {imported lerobot_emma module: "file:line" of the import}."""
    modules = module_files()
    graph: dict[str, dict[str, str]] = {}
    for module, (path, is_package) in modules.items():
        edges = graph.setdefault(module, {})
        for name, line in imported_names(module, is_package, ast.parse(path.read_text(), str(path))):
            while name and name not in modules:  # ``pkg.function`` -> ``pkg``; outside modules -> ""
                name = name.rpartition(".")[0]
            if name and name != module:
                edges.setdefault(name, f"{path.relative_to(PACKAGE_DIR.parent)}:{line}")
    return graph


def package_of(module: str) -> str:
    """``lerobot_emma.robots.emma.emma`` -> ``robots``; the root package itself -> ``lerobot_emma``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def package_graph(graph: dict[str, dict[str, str]]) -> dict[str, dict[str, str]]:
    """Package -> {imported package: one "file:line" where it is imported}."""
    out: dict[str, dict[str, str]] = {}
    for module, edges in graph.items():
        for target, where in edges.items():
            if package_of(target) != package_of(module):
                out.setdefault(package_of(module), {}).setdefault(package_of(target), where)
    return out


def find_cycles(graph: dict[str, dict[str, str]]) -> list[list[str]]:
    """One cycle (as a closed path) through each strongly connected component with more than one node."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(node: str) -> None:  # Tarjan
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, {}):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    cycles = []
    for component in components:
        if len(component) < 2:
            continue
        start = min(component)
        path, seen = [start], {start}
        while True:  # walk inside the component until a node repeats
            succ = min(s for s in graph[path[-1]] if s in component)
            if succ in seen:
                cycles.append([*path[path.index(succ) :], succ])
                break
            path.append(succ)
            seen.add(succ)
    return cycles


def describe(cycle: list[str], graph: dict[str, dict[str, str]]) -> str:
    """The cycle and where each of its imports is written."""
    steps = (f"  {a} -> {b} at {graph[a][b]}" for a, b in zip(cycle, cycle[1:], strict=False))
    return " -> ".join(cycle) + "\n" + "\n".join(steps)


def test_import_graph_reader_sees_lazy_and_relative_imports():
    """The reader finds function-level and relative imports (otherwise the graph tests below prove nothing)."""
    graph = import_graph()
    # function-level: the simulated robot imports the env lazily
    assert "lerobot_emma.envs.env" in graph["lerobot_emma.robots.emma_sim.emma_sim"]
    # relative: ``from .configuration_emma import EmmaConfig`` in the policy package
    assert "lerobot_emma.policies.emma.configuration_emma" in graph["lerobot_emma.policies.emma"]
    assert find_cycles({"a": {"b": ""}, "b": {"c": ""}, "c": {"a": ""}, "d": {"a": ""}}) == [["a", "b", "c", "a"]]


def test_no_import_cycles_between_modules():
    graph = import_graph()
    cycles = find_cycles(graph)
    assert not cycles, "import cycles between modules:\n" + "\n".join(describe(c, graph) for c in cycles)


def test_no_import_cycles_between_packages():
    graph = package_graph(import_graph())
    cycles = find_cycles(graph)
    assert not cycles, "import cycles between packages:\n" + "\n".join(describe(c, graph) for c in cycles)


@pytest.mark.parametrize("package", ["schema", "embodiment", "policies", "datasets", "envs"])
def test_library_layers_do_not_import_the_robot_drivers(package):
    """``robots/`` holds LeRobot drivers only: the dataset contract, converters, policy and sim never need them."""
    imports = package_graph(import_graph()).get(package, {})
    assert "robots" not in imports, f"{package} imports lerobot_emma.robots at {imports.get('robots')}"


def test_embodiment_is_the_bottom_layer():
    """The robot description imports nothing of the package but the geometry helpers."""
    imports = package_graph(import_graph()).get("embodiment", {})
    assert set(imports) <= {"geometry"}, imports
