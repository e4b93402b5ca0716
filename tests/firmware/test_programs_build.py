"""`kilostation programs build`: images built from firmware/ and registered with their programs."""

from __future__ import annotations

import json

from ohc_protocol.program import load_hex
from sim_backend.programs import builtin_registry
from sim_backend.programs.builds import BUILD_ENV, build_dir
from sim_backend.programs.registry import program_sources
from station.apps.cli import main
from tests.firmware.helpers import kilolib_double, needs_avr


@needs_avr
def test_build_registers_every_image_and_the_registry_uses_them(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(BUILD_ENV, str(tmp_path / "build"))
    before = {bundle.name: bundle.sha256 for bundle in builtin_registry()}
    assert main(["programs", "build", "--kilolib", str(kilolib_double(tmp_path / "kilolib"))]) == 0
    out = capsys.readouterr().out
    assert f"9 images registered in {build_dir()}" in out
    manifest = json.loads((build_dir() / "programs.json").read_text())["programs"]
    assert set(manifest) == set(program_sources())
    registry = builtin_registry()
    for bundle in registry:
        entry = manifest[bundle.name]
        assert bundle.image_kind == "built"
        assert bundle.hex_path == build_dir() / entry["hex"]
        assert bundle.sha256 == entry["sha256"] == load_hex(bundle.hex_path).sha256
        assert bundle.sha256 != before[bundle.name], "the build replaced the stand-in"
        assert registry.by_hash(bundle.sha256) is bundle
        assert bundle.c_source.name == entry["source"]
    assert main(["programs", "show", "cs-cpvm"]) == 0
    facts = capsys.readouterr().out
    assert "image kind" in facts and "built" in facts and "cs_cpvm.c" in facts


@needs_avr
def test_an_image_changed_after_registration_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv(BUILD_ENV, str(tmp_path / "build"))
    assert main(["programs", "build", "--kilolib", str(kilolib_double(tmp_path / "kilolib"))]) == 0
    capsys.readouterr()
    (build_dir() / "hello.hex").write_text((build_dir() / "pvm.hex").read_text())
    assert main(["programs", "show", "hello"]) == 2
    assert "changed since `kilostation programs build` registered it" in capsys.readouterr().err


def test_build_without_kilolib_says_how(monkeypatch, capsys):
    monkeypatch.delenv("KILOLIB", raising=False)
    assert main(["programs", "build"]) == 2
    err = capsys.readouterr().err
    assert "needs a kilolib checkout: --kilolib PATH" in err and "make -C firmware check" in err


def test_a_folder_that_is_not_kilolib_is_named(tmp_path, capsys):
    assert main(["programs", "build", "--kilolib", str(tmp_path)]) == 2
    assert f"--kilolib {tmp_path}: not a kilolib checkout" in capsys.readouterr().err
