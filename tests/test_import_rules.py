"""The packages' import rules (DESIGN.md, kept acyclic): who may import whom.

Packages: ohc_protocol is the lowest (the protocol and kilolib's facts); vision_tracker may
import it; sim_backend (the simulator) both; calibration (data and models) those three and no
station module. The station in three layers, each importing only those below it:
``station.backend`` (the interface, its backends, the opener), ``station.procedures`` (what
drives a Backend) and ``station.apps`` (commands, panel); ``station.errors`` and
``station.outputs`` are shared by all. The interface module itself imports no other station
module, and no command imports another command.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = ("station", "ohc_protocol", "vision_tracker", "sim_backend", "calibration")
ALLOWED = {
    "ohc_protocol": {"ohc_protocol"},
    "vision_tracker": {"vision_tracker", "ohc_protocol"},
    "sim_backend": {"sim_backend", "ohc_protocol", "vision_tracker"},
    "calibration": {"calibration", "ohc_protocol", "vision_tracker", "sim_backend"},
    "station": set(OURS),
}
SHARED = {"station.errors", "station.outputs"}
STATION_LAYERS = {
    "station.errors": set(),
    "station.outputs": {"station.errors"},
    "station.backend": {"station.backend"} | SHARED,
    "station.procedures": {"station.backend", "station.procedures"} | SHARED,
    "station.apps": {"station.backend", "station.procedures", "station.apps"} | SHARED,
}


def imported_modules(path: Path) -> set[str]:
    """Dotted names of every module ``path`` imports absolutely (at any depth)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def station_layer(module: str) -> str | None:
    """The layer (a key of STATION_LAYERS) a station module belongs to."""
    parts = module.split(".")
    if parts[0] != "station" or len(parts) < 2:
        return None
    layer = ".".join(parts[:2])
    return layer if layer in STATION_LAYERS else None


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


@pytest.mark.parametrize("package", OURS)
def test_a_package_imports_only_what_its_rule_allows(package):
    wrong = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        tops = {m.split(".")[0] for m in imported_modules(path)} & set(OURS)
        extra = tops - ALLOWED[package]
        if extra:
            wrong[str(path.relative_to(ROOT))] = sorted(extra)
    assert not wrong, f"imports against the rules: {wrong}"


def test_every_station_module_is_in_a_layer():
    loose = [
        module_name(p)
        for p in sorted((ROOT / "station").rglob("*.py"))
        if module_name(p) != "station" and station_layer(module_name(p)) is None
    ]
    assert not loose, f"station modules outside the layers: {loose}"


@pytest.mark.parametrize("layer", sorted(STATION_LAYERS))
def test_a_station_layer_imports_only_the_layers_below(layer):
    wrong = {}
    for path in sorted((ROOT / "station").rglob("*.py")):
        if station_layer(module_name(path)) != layer:
            continue
        used = {station_layer(m) for m in imported_modules(path)} - {None}
        extra = used - STATION_LAYERS[layer] - {layer}
        if extra:
            wrong[str(path.relative_to(ROOT))] = sorted(extra)
    assert not wrong, f"imports against the layers: {wrong}"


def test_the_controller_interface_imports_no_other_station_module():
    modules = imported_modules(ROOT / "station" / "backend" / "interface.py")
    assert not {m for m in modules if m.split(".")[0] == "station"}


def test_no_command_imports_another_command():
    commands = ROOT / "station" / "apps" / "commands"
    wrong = {}
    for path in sorted(commands.glob("*.py")):
        own = module_name(path)
        others = {
            m
            for m in imported_modules(path)
            if m.startswith("station.apps.commands.") and not own.startswith(m)
        }
        others = {m for m in others if m.count(".") == 3}  # modules, not their names
        if others:
            wrong[path.name] = sorted(others)
    assert not wrong, f"commands importing commands: {wrong}"


def test_the_rules_see_imports_inside_functions(tmp_path):
    module = tmp_path / "late.py"
    module.write_text("def f():\n    from station.apps.cli import main\n")
    assert "station.apps.cli" in imported_modules(module)


def test_the_benchmarks_import_nothing_from_the_tests():
    """``make bench`` runs them outside the test suite, where ``tests`` may be another
    project's package (pyswarms installs one): what they share with the tests is library code."""
    wrong = {}
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        from_tests = {m for m in imported_modules(path) if m.split(".")[0] == "tests"}
        if from_tests:
            wrong[path.name] = sorted(from_tests)
    assert not wrong, f"benchmarks importing from the tests: {wrong}"


# The one opener: every backend is opened through station.backend.opening, whose rules say
# which option goes with which backend; the names of the backends are registered once.
OPENED_ONLY_BY_THE_OPENER = {"backend_class", "SimBackend", "RealBackend", "VirtualBackend"}
OPENER_PARTS = {"lab_connection", "_start_lab"}  # how the opener builds the real backend's link
THE_NAMES = {"sim", "virtual", "real"}


def opened_outside_the_opener(path: Path) -> list[str]:
    """Where ``path`` constructs a backend, looks one up by name or builds its link itself."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", None)
            if name in OPENED_ONLY_BY_THE_OPENER | OPENER_PARTS:
                found.append(f"line {node.lineno}: {name}(...)")
    return found


def backend_names_spelled_out(path: Path) -> list[str]:
    """Where ``path`` lists the backends' names itself instead of reading the registry."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Tuple | ast.List | ast.Set):
            words = {e.value for e in node.elts if isinstance(e, ast.Constant)}
            if words >= THE_NAMES:
                found.append(f"line {node.lineno}: a list of the backends' names")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if set(node.value.split("|")) == THE_NAMES:
                found.append(f"line {node.lineno}: {node.value!r}")
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(getattr(t, "id", None) == "BACKEND_NAMES" for t in targets):
                found.append(f"line {node.lineno}: BACKEND_NAMES defined again")
    return found


def test_every_caller_opens_its_backend_through_the_one_opener():
    backend = ROOT / "station" / "backend"
    wrong = {
        str(path.relative_to(ROOT)): found
        for path in sorted((ROOT / "station").rglob("*.py"))
        if backend not in path.parents and (found := opened_outside_the_opener(path))
    }
    assert not wrong, f"backends opened outside station.backend.opening: {wrong}"


def test_the_backends_names_are_registered_once():
    names = ROOT / "station" / "backend" / "names.py"
    wrong = {
        str(path.relative_to(ROOT)): found
        for path in sorted((ROOT / "station").rglob("*.py"))
        if path != names and (found := backend_names_spelled_out(path))
    }
    assert not wrong, f"the backends' names spelled out beside station.backend.names: {wrong}"


def test_the_opener_rules_see_a_backend_built_by_hand(tmp_path):
    module = tmp_path / "by_hand.py"
    module.write_text(
        "def f(lab):\n"
        "    from station.backend.real import VirtualBackend\n"
        "    NAMES = ('sim', 'virtual', 'real')\n"
        "    return VirtualBackend(lab), 'sim|virtual|real'\n"
    )
    assert opened_outside_the_opener(module) == ["line 4: VirtualBackend(...)"]
    assert len(backend_names_spelled_out(module)) == 2
