"""Facts several packages share are written once, in their home (DESIGN.md): no package spells
kilolib's tick rate or message length as a bare number, or names them again."""

import ast
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("station", "ohc_protocol", "vision_tracker", "sim_backend", "calibration")
SOURCES = sorted(path for package in PACKAGES for path in (ROOT / package).rglob("*.py"))
MESSAGE_LENGTH_HOME = ROOT / "ohc_protocol" / "messages.py"
TICK_RATE_HOME = ROOT / "ohc_protocol" / "kilolib.py"


def where(path: Path, node: ast.AST) -> str:
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    return f"{shown}:{node.lineno}"


@cache
def parsed(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def module_constants(path: Path) -> list[ast.Assign]:
    """The module-level assignments of a source file."""
    return [node for node in parsed(path).body if isinstance(node, ast.Assign)]


def names_of(node: ast.Assign) -> list[str]:
    return [target.id for target in node.targets if isinstance(target, ast.Name)]


def test_the_message_length_has_one_name_in_one_home():
    copies = []
    for path in SOURCES:
        if path == MESSAGE_LENGTH_HOME:
            continue
        for node in module_constants(path):
            value = node.value
            nine = isinstance(value, ast.Constant) and value.value == 9
            alias = isinstance(value, ast.Name) and value.id in ("DATA_BYTES", "MESSAGE_BYTES")
            named = any(name.endswith(("MSG_BYTES", "MESSAGE_SIZE")) for name in names_of(node))
            if alias or named or (nine and any(n.endswith("_BYTES") for n in names_of(node))):
                copies.append(where(path, node))
    assert not copies, f"copies of ohc_protocol.messages.DATA_BYTES / MESSAGE_BYTES: {copies}"


def tick_rate_numbers(path: Path) -> list[str]:
    """Where 31 is used as a rate: a factor or divisor, or a module constant of its own."""
    found = []
    for node in ast.walk(parsed(path)):
        operands = []
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult | ast.Div | ast.FloorDiv):
            operands = [node.left, node.right]
        elif isinstance(node, ast.Assign):
            operands = [node.value]
        found += [
            where(path, operand)
            for operand in operands
            if isinstance(operand, ast.Constant)
            and type(operand.value) in (int, float)
            and operand.value == 31
        ]
    return found


def test_the_tick_rate_is_a_number_only_in_its_home():
    found = [hit for path in SOURCES if path != TICK_RATE_HOME for hit in tick_rate_numbers(path)]
    assert not found, f"31 written as a number (use kilolib.TICKS_PER_SECOND): {found}"


@pytest.mark.parametrize(
    "source, found",
    [("ticks = t_s * 31", 1), ("t = tick / 31.0", 1), ("FPS = 31.0", 1), ("c = [31, 119]", 0)],
)
def test_the_tick_rate_check_sees_a_bare_rate(tmp_path, source, found):
    module = tmp_path / "module.py"
    module.write_text(source + "\n")
    assert len(tick_rate_numbers(module)) == found


def test_the_tag_family_is_named_only_in_the_layout_and_the_family_lists():
    """Defaults take vision_tracker.layout.TAG_FAMILY; the detectors' FAMILIES list every family."""
    family = "DICT_APRILTAG_36h11"
    home = ROOT / "vision_tracker" / "layout.py"
    found = []
    for path in SOURCES:
        listed = {
            id(node)
            for assign in module_constants(path)
            if names_of(assign) == ["FAMILIES"]
            for node in ast.walk(assign.value)
        }
        found += [
            where(path, node)
            for node in ast.walk(parsed(path))
            if isinstance(node, ast.Constant) and node.value == family and id(node) not in listed
        ]
    home_name = str(home.relative_to(ROOT))
    assert [hit.split(":")[0] for hit in found] == [home_name], f"{family} written again: {found}"


def test_no_package_defines_a_strict_base_of_its_own():
    """Models take their rules from ohc_protocol.strict.StrictModel, not from a local base."""
    home = ROOT / "ohc_protocol" / "strict.py"
    bases = []
    for path in SOURCES:
        for node in parsed(path).body:
            if path == home or not isinstance(node, ast.ClassDef):
                continue
            body = [n for n in node.body if not isinstance(n, ast.Expr)]  # without a docstring
            if body and all(
                isinstance(n, ast.Assign) and names_of(n) == ["model_config"] for n in body
            ):
                bases.append(f"{where(path, node)} {node.name}")
    assert not bases, f"strict bases besides StrictModel: {bases}"
