"""`calibrate roster`: every robot's uid read by the camera at once, duplicates reported."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.errors import Interrupted
from station.backend.real import VirtualBackend
from station.procedures.calibration.roster import ROSTER_FILE, RosterOptions, read_roster
from station.procedures.calibration.session import Session
from tests.calibration.rigs import broken, counting_cancel, tag_backend
from vision_tracker.roster import Roster


def quiet(tmp_path, **options) -> Session:
    return Session(tmp_path / "lab", notify=lambda text: None, **options)


def test_every_uid_is_recovered_and_duplicates_are_reported_not_written(tmp_path):
    rng = np.random.default_rng(7)
    uids = rng.choice(np.arange(1, 0xFFFF), 12, replace=False)
    uids[4] = uids[9]  # two robots with one uid
    tags = rng.choice(np.arange(0, 500), 12, replace=False)
    offsets = rng.uniform(-180, 180, 12)
    session = quiet(tmp_path)
    with tag_backend(uids, tags, tag_offsets_deg=offsets) as backend:
        result = read_roster(backend, tags, session)
    for tag, uid in zip(tags, uids, strict=True):
        assert result.uid_of(int(tag)) == uid
    assert result.duplicates == {int(uids[4]): tuple(sorted((int(tags[4]), int(tags[9]))))}
    assert any(f"uid {uids[4]} is on 2 robots" in p for p in result.problems)
    written = Roster.load(tmp_path / "lab" / ROSTER_FILE)
    expected = {int(t): int(u) for t, u in zip(tags, uids, strict=True) if u != uids[4]}
    assert dict(zip(written.tags.tolist(), written.uids.tolist(), strict=True)) == expected
    by_tag = {e.tag: e.heading_offset_deg for e in written.entries}
    for tag, offset in zip(tags, offsets, strict=True):
        if int(tag) in by_tag:
            error = (by_tag[int(tag)] - offset + 180) % 360 - 180
            assert abs(error) < 2.0, (tag, by_tag[int(tag)], offset)
    assert result.lab_s < 120.0  # the goal: the roster in under 2 lab minutes


def test_a_robot_that_never_moves_and_one_that_never_turns_are_reported(tmp_path):
    uids, tags = [0, 5, 9, 300], [10, 11, 12, 13]
    with tag_backend(uids, tags) as backend:
        broken(backend, 2)
        result = read_roster(backend, tags, quiet(tmp_path), RosterOptions(bits=10))
    assert result.uid_of(11) == 5 and result.uid_of(13) == 300
    assert result.uid_of(10) is None and result.uid_of(12) is None
    assert any(p.startswith("tag 10: never turned") for p in result.problems)
    assert any(p.startswith("tag 12: never moved") for p in result.problems)
    assert sorted(result.roster.tags.tolist()) == [11, 13]


def test_an_interrupted_reading_resumes_where_it_stopped(tmp_path):
    uids, tags = [3, 77, 1024], [1, 2, 3]
    options = RosterOptions(bits=11)
    with tag_backend(uids, tags) as backend:
        with pytest.raises(Interrupted):
            read_roster(backend, tags, quiet(tmp_path, cancel=counting_cancel(6)), options)
        steps: list[str] = []
        progress = lambda lab_s, what: steps.append(what)  # noqa: E731
        result = read_roster(backend, tags, quiet(tmp_path, progress=progress), options)
    assert [result.uid_of(t) for t in tags] == uids
    # The look, the drive and bits 0..2 were kept; only bits 3..10 were read again.
    assert result.lab_s < 8 * (options.command_s + options.bit_s) + 1.0
    assert steps[0] == "looking" and steps[-1] == "reset"


def test_a_reading_run_again_with_the_same_folder_redoes_only_the_tags_that_failed(tmp_path):
    import json

    from sim_backend.world.motion import OFF_L, OFF_R

    uids, tags = [5, 9, 33], [11, 12, 13]
    options = RosterOptions(bits=6)
    record = tmp_path / "lab" / "roster.json"
    with tag_backend(uids, tags) as backend:
        motors = backend.live.world.profiles[0, 1, [OFF_L, OFF_R]].copy()
        broken(backend, 1)
        first = read_roster(backend, tags, quiet(tmp_path), options)
        assert first.uid_of(12) is None and sorted(first.roster.tags.tolist()) == [11, 13]
        kept = json.loads(record.read_text())
        backend.live.world.profiles[0, 1, [OFF_L, OFF_R]] = motors  # mended
        notes: list[str] = []
        session = Session(tmp_path / "lab", notify=notes.append)
        second = read_roster(backend, tags, session, options)
        again = read_roster(backend, tags, Session(tmp_path / "lab", notify=notes.append), options)
    assert [second.uid_of(t) for t in tags] == uids
    assert "redoing only the 1 tags that failed: 12" in notes
    redone = json.loads(record.read_text())
    for tag in ("11", "13"):  # what was read of the others is kept, not read again
        assert redone["straight"][tag] == kept["straight"][tag]
        assert all(redone["bits"][b][tag] == kept["bits"][b][tag] for b in kept["bits"])
    assert redone["straight"]["12"] != kept["straight"]["12"]
    assert sorted(Roster.load(tmp_path / "lab" / ROSTER_FILE).tags.tolist()) == tags
    # a third run has nothing left to redo and drives nobody
    assert any("nothing to redo" in n for n in notes) and again.lab_s < 1.0


def test_through_the_virtual_labs_pty_and_camera_stream(tmp_path):
    lab = {"robots": 5, "seed": 4, "time_scale": 5.0, "ir_loss": 0.05}
    lab["world"] = {"formation": {"kind": "grid", "spacing_mm": 150.0}}
    tags = [1, 2, 3, 4, 5]  # the lab tags its robots with their uids, 1..5
    roster = Roster.from_tags(tags)  # track them by tag alone
    with VirtualBackend(lab_options=lab, roster=roster, notify=lambda text: None) as backend:
        result = read_roster(backend, tags, quiet(tmp_path), RosterOptions(bits=4))
    assert [result.uid_of(t) for t in tags] == tags


def test_the_command_reads_a_rehearsal_swarm_and_writes_the_roster(tmp_path, capsys):
    from station.apps.cli import main

    lab = tmp_path / "lab"
    status = main(["calibrate", "roster", str(lab), "--backend", "sim", "--robots", "4"]
                  + ["--bits", "3"])  # fmt: skip
    assert status == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["tag", "uid", "offset_deg", "bits", "(0", "first)", "result"]
    assert [line.split()[:2] for line in out[1:]] == [[str(u), str(u)] for u in range(1, 5)]
    assert Roster.load(lab / ROSTER_FILE).uids.tolist() == [1, 2, 3, 4]


def test_a_bad_tag_list_is_one_error_naming_the_option(tmp_path, capsys):
    from station.apps.cli import main

    status = main(["calibrate", "roster", str(tmp_path), "--backend", "sim", "--tags", "3-1"])
    assert status == 2
    assert "--tags: the range '3-1' runs backwards" in capsys.readouterr().err


def test_a_lab_folder_that_is_a_file_is_refused_before_any_work(tmp_path, capsys):
    from station.apps.cli import main

    taken = tmp_path / "taken"
    taken.write_text("a file")
    assert main(["calibrate", "roster", str(taken), "--backend", "sim", "--robots", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"LAB {taken}: is a file, not a folder" in err
