"""``kilostation programs list`` and ``programs show``: the registry as a user sees it."""

from __future__ import annotations

import re

from sim_backend.programs import builtin_registry
from sim_backend.programs.stand_in import write_stand_in
from station.apps.cli import main


def user_program(tmp_path):
    write_stand_in("wander", tmp_path / "wander.hex")
    path = tmp_path / "wander.toml"
    path.write_text(
        'name = "wander"\nhex = "wander.hex"\n'
        'controller = "sim_backend.controllers.pvm:pvm_controller"\n'
        'description = "a user\'s program"\n[options]\nalgorithm = "pvm"\n'
    )
    return path


def test_list_shows_every_program_with_its_image_and_controller(tmp_path, capsys):
    assert main(["programs", "list", "--programs", str(user_program(tmp_path))]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:4] == ["NAME", "PAGES", "IMAGE", "SHA-256"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert list(rows) == [*builtin_registry().names(), "wander"]
    for bundle in builtin_registry():
        name, pages, digest, controller = rows[bundle.name][:4]
        assert pages == "2" and bundle.sha256.startswith(digest) and len(digest) == 16
        assert controller == bundle.controller
    assert lines[-1].endswith("a user's program")


def test_show_gives_every_fact_of_one_program(tmp_path, capsys):
    path = user_program(tmp_path)
    assert main(["programs", "show", "wander", "--programs", str(path)]) == 0
    facts = dict(
        re.split(r"\s{2,}", line, maxsplit=1) for line in capsys.readouterr().out.splitlines()
    )
    bundle = builtin_registry().get("pvm")
    assert facts["name"] == "wander" and facts["description"] == "a user's program"
    assert facts["source"] == str(path) and facts["image"] == str(tmp_path / "wander.hex")
    assert facts["pages"] == "2" and facts["bytes"] == "256"
    assert len(facts["image sha-256"]) == 64 and facts["image sha-256"] != bundle.sha256
    assert facts["controller"] == "sim_backend.controllers.pvm:pvm_controller"
    assert facts["options"] == "algorithm = 'pvm'"


def test_an_unknown_program_says_which_was_meant(capsys):
    assert main(["programs", "show", "s-cpv"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == "kilostation programs show: error: unknown program 's-cpv'; did you mean 's-cpvm'?"
    )
