"""The program registry: built-in bundles, users' program files, lookups by name and by hash."""

from pathlib import Path

import numpy as np
import pytest

from ohc_protocol.program import load_hex
from sim_backend.controllers.interface import Controller
from sim_backend.programs import builtin_registry, load_registry
from sim_backend.programs.registry import ENV_VAR, ProgramRegistryError
from sim_backend.programs.stand_in import stand_in_hex, stand_in_image


def test_the_stations_programs_are_registered_with_distinct_images():
    registry = builtin_registry()
    assert registry.names() == [
        "pvm", "cpvm", "s-cpvm", "cs-cpvm", "rw-pvm", "calibration", "survey", "placement",
        "hello",
    ]  # fmt: skip
    hashes = {bundle.sha256 for bundle in registry}
    assert len(hashes) == 9
    for bundle in registry:
        assert registry.by_hash(bundle.sha256) is bundle
        assert bundle.image_kind == "stand-in" and bundle.c_source.is_file()
        for controller in (bundle.make_controller(), bundle.make_c_controller()):
            assert isinstance(controller, Controller) and controller.name == bundle.name


def test_a_thesis_program_runs_as_python_or_as_its_c_source():
    from sim_backend.controllers.pvm import PVMController
    from sim_backend.native import NativeController

    bundle = builtin_registry().get("cs-cpvm")
    assert isinstance(bundle.make_controller(), PVMController)
    native = bundle.make_c_controller(transmitters="uid0")
    assert isinstance(native, NativeController) and native.source == bundle.c_source
    assert native.options["PVM_UID0_ONLY"] == 1


def test_a_user_program_in_c_runs_its_source(tmp_path):
    from sim_backend.native import NativeController

    (tmp_path / "mine.hex").write_text(stand_in_hex("mine"))
    (tmp_path / "mine.c").write_text("int main(void) { return 0; }\n")
    (tmp_path / "mine.toml").write_text(
        'name = "mine"\nhex = "mine.hex"\nc_source = "mine.c"\n[options]\nSPEED = 3\n'
    )
    bundle = load_registry([tmp_path], environ={}).get("mine")
    controller = bundle.make_controller()
    assert isinstance(controller, NativeController)
    assert controller.source == tmp_path / "mine.c" and controller.options == {"SPEED": 3}


def test_a_program_file_needs_a_controller_or_a_c_source(tmp_path):
    (tmp_path / "none.toml").write_text('name = "none"\nhex = "none.hex"\n')
    with pytest.raises(ProgramRegistryError, match="give controller .* or c_source"):
        load_registry([tmp_path], environ={})


def test_committed_stand_in_images_are_the_generated_ones():
    for bundle in builtin_registry():
        assert bundle.hex_path.read_text() == stand_in_hex(bundle.name)
        assert load_hex(bundle.hex_path).image == stand_in_image(bundle.name)


def test_an_unknown_name_suggests_the_closest_and_an_unknown_hash_is_none():
    registry = builtin_registry()
    with pytest.raises(ProgramRegistryError, match="did you mean 'cs-cpvm'"):
        registry.get("cs_cpvm")
    assert registry.by_hash("0" * 64) is None


def write_program(
    folder: Path, name="walk", controller="sim_backend.controllers.pvm:pvm_controller"
):
    (folder / f"{name}.hex").write_text(stand_in_hex(name))
    toml = folder / f"{name}.toml"
    toml.write_text(
        f'name = "{name}"\nhex = "{name}.hex"\ncontroller = "{controller}"\n'
        'description = "a test program"\n[options]\nalgorithm = "cpvm"\n'
    )
    return toml


def test_a_user_program_file_registers_its_image_and_controller(tmp_path):
    write_program(tmp_path)
    registry = load_registry([tmp_path], environ={})
    bundle = registry.get("walk")
    assert bundle.source.endswith("walk.toml")
    assert registry.by_hash(bundle.sha256) is bundle
    assert bundle.make_controller().name == "cpvm"


def test_program_folders_come_from_the_environment_too(tmp_path):
    write_program(tmp_path, "envprog")
    registry = load_registry(environ={ENV_VAR: str(tmp_path)})
    assert "envprog" in registry


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"name = 'x'\nhex = 'x.hex'\n", "controller"),
        (b"name = 'x'\nhex = 'x.hex'\ncontroller = 'a:b'\ncolour = 3\n", "colour"),
        (b"name = = 'x'", "not valid TOML"),
        (b"\xff\xfe name", r"line 1: not UTF-8 text \(byte 0xff\)"),
    ],
)
def test_a_bad_program_file_is_one_error_naming_it(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_bytes(text)
    with pytest.raises(ProgramRegistryError, match=message) as caught:
        load_registry([path], environ={})
    assert "bad.toml" in str(caught.value)


def test_a_program_name_registered_twice_is_refused(tmp_path):
    write_program(tmp_path, "cpvm")
    with pytest.raises(ProgramRegistryError, match="already registered"):
        load_registry([tmp_path], environ={})


def test_a_controller_that_cannot_be_imported_is_named_when_the_file_is_read(tmp_path):
    write_program(tmp_path, controller="no_such_module:Thing")
    with pytest.raises(
        ProgramRegistryError, match=r"program file .*walk.toml: controller: cannot import no_such"
    ):
        load_registry([tmp_path], environ={})


def test_a_missing_image_is_named_and_does_not_break_hash_lookups(tmp_path):
    write_program(tmp_path)
    (tmp_path / "walk.hex").unlink()
    registry = load_registry([tmp_path], environ={})
    with pytest.raises(ProgramRegistryError, match=r"walk.toml\): cannot read .*walk.hex"):
        _ = registry.get("walk").program
    assert registry.by_hash(builtin_registry().get("pvm").sha256).name == "pvm"


def test_stand_in_images_are_unique_and_start_with_a_halt():
    images = {stand_in_image(name) for name in ("a", "b", "pvm", "cpvm")}
    assert len(images) == 4
    assert all(len(image) == 256 and image[:2] == b"\xff\xcf" for image in images)
    assert np.frombuffer(stand_in_image("a"), np.uint8).std() > 30  # not a constant fill


def with_led_states(toml: Path, table: str) -> Path:
    """The program file with an ``[led_states]`` table appended."""
    toml.write_text(toml.read_text() + f"[led_states]\n{table}\n")
    return toml


def test_led_states_name_the_states_a_program_shows_by_colour(tmp_path):
    with_led_states(write_program(tmp_path), '"RGB(0,1,0)" = "forward"\n"RGB(1,1,1)" = "success"')
    bundle = load_registry([tmp_path], environ={}).get("walk")
    assert bundle.led_states == {"RGB(0,1,0)": "forward", "RGB(1,1,1)": "success"}
    registry = builtin_registry()
    thesis = registry.get("cs-cpvm")
    assert thesis.led_states["RGB(1,1,1)"] == "success"
    _, from_source = registry.with_c_program(str(thesis.c_source))  # its C file, run as such
    assert from_source.led_states == thesis.led_states
    assert from_source.state_names() == thesis.state_names()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('"RGB(0,4,0)" = "forward"', r"led_states.*'RGB\(0,4,0\)' is not a kilolib colour"),
        ('"green" = "forward"', "'green' is not a kilolib colour"),
        ('"RGB(0,1,0)" = "dancing"', "led_states: state 'dancing' is not one of the program's"),
        ('"RGB(0,1,0)" = "forward"\n"RGB( 0,1,0)" = "turn"', "given twice"),
    ],
)
def test_bad_led_states_are_one_error_naming_the_file_and_key(tmp_path, table, message):
    toml = with_led_states(write_program(tmp_path), table)
    with pytest.raises(ProgramRegistryError, match=message) as caught:
        load_registry([toml], environ={})
    assert "walk.toml" in str(caught.value) and "\n" not in str(caught.value)


def test_a_c_program_s_led_states_are_the_states_its_simulator_names(tmp_path):
    (tmp_path / "mine.hex").write_text(stand_in_hex("mine"))
    (tmp_path / "mine.c").write_text("int main(void) { return 0; }\n")
    (tmp_path / "mine.toml").write_text(
        'name = "mine"\nhex = "mine.hex"\nc_source = "mine.c"\n'
        '[led_states]\n"RGB(0,0,3)" = "waiting"\n"RGB(3,0,0)" = "moving"\n"RGB(0,3,0)" = "waiting"\n'
    )
    controller = load_registry([tmp_path], environ={}).get("mine").make_controller()
    assert controller.state_names == ("waiting", "moving")
    assert controller.colour_state[[48, 3, 12, 0]].tolist() == [0, 1, 0, -1]
