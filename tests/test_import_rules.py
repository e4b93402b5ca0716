"""The packages' import rules (DESIGN.md, kept acyclic): who may import whom.

ohc_protocol is the lowest package (the protocol and kilolib's facts); vision_tracker may import
it; sim_backend may import both; calibration may import the leaves, sim_backend and
station.backend; the controller interface station/backend.py imports no other station module.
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
    "calibration": {"calibration", "ohc_protocol", "vision_tracker", "sim_backend", "station"},
    "station": set(OURS),
}


def imported_packages(path: Path) -> set[str]:
    """Top-level names of our packages that a module imports (absolute imports)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found.update(name.split(".")[0] for name in names if name.split(".")[0] in OURS)
    return found


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
    return found


@pytest.mark.parametrize("package", OURS)
def test_a_package_imports_only_what_its_rule_allows(package):
    wrong = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        extra = imported_packages(path) - ALLOWED[package]
        if extra:
            wrong[str(path.relative_to(ROOT))] = sorted(extra)
    assert not wrong, f"imports against the rules: {wrong}"


def test_the_controller_interface_imports_no_other_station_module():
    modules = imported_modules(ROOT / "station" / "backend.py")
    station_modules = {m for m in modules if m.split(".")[0] == "station"}
    assert not station_modules, station_modules


def test_calibration_uses_only_the_interface_of_the_station():
    for path in sorted((ROOT / "calibration").rglob("*.py")):
        station_modules = {m for m in imported_modules(path) if m.split(".")[0] == "station"}
        assert station_modules <= {"station.backend"}, (path, station_modules)


def test_the_benchmarks_import_nothing_from_the_tests():
    """``make bench`` runs them outside the test suite, where ``tests`` may be another
    project's package (pyswarms installs one): what they share with the tests is library code."""
    wrong = {}
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        from_tests = {m for m in imported_modules(path) if m.split(".")[0] == "tests"}
        if from_tests:
            wrong[path.name] = sorted(from_tests)
    assert not wrong, f"benchmarks importing from the tests: {wrong}"
