"""The package's shape: named layouts of packed vectors, one-way dependencies between the
concerns, no import circle, and every package folder shipped by pyproject.toml."""

import ast
from pathlib import Path

import numpy as np
import pytest
import tomllib

from hapc_drake.agents.exo_controller import EXO_MEMORY, EXO_TELEMETRY
from hapc_drake.agents.fes_controller import fes_memory_layout, fes_telemetry_layout
from hapc_drake.agents.gait_fsm import GAIT
from hapc_drake.agents.path_tracker import TRACKING
from hapc_drake.packed import VectorLayout

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hapc_drake"


def test_vector_layout_slices_sizes_and_pack():
    layout = VectorLayout("v", a=2, b=3, c=1)
    assert (layout.a, layout.b, layout.c) == (slice(0, 2), slice(2, 5), slice(5, 6))
    assert layout.size == 6 and layout.index("c") == 5
    np.testing.assert_array_equal(layout.pack(b=[1, 2, 3], c=7), [0, 0, 1, 2, 3, 7])
    with pytest.raises(AttributeError, match="has no part 'd'.*parts: a, b, c"):
        _ = layout.d
    with pytest.raises(ValueError, match="part 'b' has 3 elements"):
        layout.index("b")
    with pytest.raises(ValueError, match="negative size"):
        VectorLayout("bad", a=-1)


def test_agent_layouts_tile_their_vectors():
    """Each layout's parts are contiguous and cover the vector (sizes by hand: 4 joints, 2 legs,
    8 phase-and-joint entries, k channels)."""
    k = 8
    expected = {TRACKING: 15, GAIT: 8, EXO_TELEMETRY: 20, EXO_MEMORY: 26,
                fes_telemetry_layout(k): 3 * k + 12, fes_memory_layout(k): k + 18}
    for layout, size in expected.items():
        assert layout.size == size, layout
        stops = [s.start for s in layout.parts.values()][1:] + [layout.size]
        assert [s.stop for s in layout.parts.values()] == stops, layout


def _modules() -> dict[str, Path]:
    return {".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
            for p in PACKAGE.rglob("*.py")}


def _imports(path: Path, module_level_only: bool) -> set[str]:
    """hapc_drake modules imported by a file (at module level, or anywhere)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                "hapc_drake"):
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("hapc_drake"))
    return found


def test_no_import_circle_between_modules():
    modules = _modules()
    graph = {m: {i for i in _imports(p, module_level_only=False) if i in modules and i != m}
             for m, p in modules.items()}
    # a package's __init__ re-exporting its own modules is not a circle
    graph = {m: {i for i in deps if not (m == i.rsplit(".", 1)[0] or i == m.rsplit(".", 1)[0])}
             for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in graph[m]:
            if state.get(n) == 1:
                raise AssertionError("import circle: " + " -> ".join(path + [m, n]))
            if n not in state:
                visit(n, path + [m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])


# What each concern may import from the package (besides itself and the shared modules).
SHARED = {"ports", "packed", "config", "laws", "ceilings"}
ALLOWED = {
    "laws": set(),
    "config": {"ports", "ceilings"},
    "agents": {"laws", "ports", "packed", "config"},
    "controller": {"agents", "body"} | SHARED,
    "body": {"config", "ports"},
    "rig": {"ports", "packed", "config", "laws", "agents", "controller", "body", "sim",
            "results", "animation", "cli", "ceilings"},
}


@pytest.mark.parametrize("concern", sorted(ALLOWED))
def test_dependencies_point_one_way(concern):
    for m, path in _modules().items():
        parts = m.split(".")
        if len(parts) < 2 or parts[1] != concern:
            continue
        for imported in _imports(path, module_level_only=False):
            top = imported.split(".")[1] if "." in imported else ""
            if top and top != concern and top != "__version__":
                assert top in ALLOWED[concern], f"{m} imports {imported}"


# The rooms, lowest first: a module may import its own room and the rooms on the levels below
# its own, never one on its level or above (so rooms on one level do not know each other). A
# room is a concern (the package's folder: hapc_drake.sim, ...) or a top-level module
# (hapc_drake.ports, ...), with three rules:
# - `cli helpers` (cli.common, cli.numbers: the errors, output folders and number arguments every
#   concern reports through) sit just above config, however low the concern using them;
# - `edge` is the command line: cli (main, __main__) and every concern's command.py, which turn
#   arguments into calls of whatever rooms they need (hapc simulate draws its live view with
#   animation, hapc plot's folder kinds come from comparison and sweeping) — nothing below them
#   imports one;
# - run_folder (a run's results folder: results' tables and figures, animation's page) and
#   station (sim's or rig's station) are façades over the rooms below them.
# The package's own __init__ only names its entry points (lazily) and is in no room.
LEVELS = (
    ("ports", "packed", "ceilings", "laws"),
    ("config",),
    ("agents", "body", "cli helpers"),
    ("controller", "identification", "model_import"),
    ("sim",),
    ("results",),
    ("animation",),
    ("run_folder", "rig"),
    ("comparison", "station"),
    ("sweeping",),
    ("bench",),
    ("edge",),
    ("api",),
)
LEVEL = {room: i for i, rooms in enumerate(LEVELS) for room in rooms}


def _room(module: str) -> str | None:
    """The room of a hapc_drake module (None: the package itself)."""
    parts = module.split(".")
    if len(parts) == 1:
        return None
    if parts[1] == "cli":
        return "cli helpers" if parts[2:3] in (["common"], ["numbers"]) else "edge"
    return "edge" if parts[-1] == "command" else parts[1]


def _imported_module(name: str, modules: dict[str, Path]) -> str:
    """The module an imported name is (or is in): `hapc_drake.cli.common.CommandError` is in
    hapc_drake.cli.common; `hapc_drake.__version__` in the package itself."""
    while name not in modules:
        name = name.rsplit(".", 1)[0]
    return name


def test_every_room_has_its_place():
    rooms = {_room(m) for m in _modules()} - {None}
    assert rooms <= set(LEVEL), f"rooms not in LEVELS: {sorted(rooms - set(LEVEL))}"


def test_no_room_imports_its_level_or_above():
    """Module-level and deferred imports alike."""
    modules = _modules()
    wrong = []
    for m, path in sorted(modules.items()):
        room = _room(m)
        if room is None:
            continue
        for imported in sorted({_imported_module(i, modules)
                                for i in _imports(path, module_level_only=False)}):
            other = _room(imported)
            if other not in (None, room) and LEVEL[other] >= LEVEL[room]:
                wrong.append(f"{m} ({room}) imports {imported} ({other})")
    assert not wrong, "imports of a room on the same level or above:\n" + "\n".join(wrong)


def test_laws_and_rig_codecs_do_not_import_drake():
    for folder in (PACKAGE / "laws", PACKAGE / "rig" / "codecs"):
        for path in folder.rglob("*.py"):
            assert "pydrake" not in path.read_text(), path


def _numeric_slices(path: Path) -> list[int]:
    """Lines with a slice bound that is an integer literal other than 0, 1 or -1."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Slice):
            for bound in (node.lower, node.upper):
                for sub in ast.walk(bound) if bound is not None else ():
                    if (isinstance(sub, ast.Constant) and type(sub.value) is int
                            and sub.value not in (0, 1)):
                        lines.append(node.lineno)
    return lines


def test_no_packed_vector_is_sliced_by_numeric_offsets():
    """Everywhere a Drake vector is read; the rig's codecs, devices and emulators slice wire
    frames (bytes laid out by the vendors), not packed vectors, and are left out."""
    wire = {PACKAGE / "rig" / part for part in ("codecs", "devices", "emulators", "transports")}
    for concern in ("agents", "controller", "sim", "results", "rig"):
        for path in (PACKAGE / concern).rglob("*.py"):
            if wire & set(path.parents):
                continue
            assert not _numeric_slices(path), f"{path}: numeric slice at {_numeric_slices(path)}"


def test_every_package_folder_is_shipped():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    listed = set(config["tool"]["setuptools"]["packages"])
    folders = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")}
    assert folders <= listed, f"not in pyproject.toml packages: {sorted(folders - listed)}"


def test_the_python_api_is_the_top_room():
    """`hapc_drake.api` imports the concerns; none of them imports it back (the package's
    __init__ only names its entry points, lazily)."""
    for m, path in _modules().items():
        if m in ("hapc_drake.api", "hapc_drake"):
            continue
        imported = _imports(path, module_level_only=False)
        assert not any(i == "hapc_drake.api" or i.startswith("hapc_drake.api.")
                       for i in imported), f"{m} imports the API"
