"""Every numeric option and every file option of every command, against bad values and bad files.

The tables below say what each argument takes; they are checked against the real parsers, so a
new numeric or file argument without a validator and a row here fails the first two tests.
A refused value must end in exit status 2 and exactly one line on stderr naming the argument,
with no traceback; an accepted one is only parsed (nothing runs). A malformed file must end in
one line naming the file, before any work: each command is given an output (or port, or camera)
that stops it safely right after its files are read.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from station.apps.cli import build_parser
from station.apps.commands.calibrate import squares
from station.apps.commands.ohc import hex_bytes
from station.apps.commands.swarm_study import conditions, rw_weights, spreads
from station.apps.options import Number, NumberList
from tests.station.cli_walk import arguments, leaf_parsers, name_of, run_cli
from tests.station.test_outputs import OTHER_OUTPUTS

BIG = 2**63 - 1


@dataclass(frozen=True)
class Takes:
    """What an argument takes: integers or finite numbers in [low, high] (low excluded if open)."""

    integer: bool
    low: float | None
    high: float | None
    low_open: bool = False
    base: int = 10
    scale: float = 1.0

    def value(self, text: str):
        """The value the CLI must give for ``text``, or None if it must refuse it."""
        try:
            value = int(text, self.base) if self.integer else float(text)
        except ValueError:
            return None
        if not math.isfinite(value):
            return None
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return None
        if self.high is not None and value > self.high:
            return None
        return value * self.scale if self.scale != 1 else value


POSITIVE_INT = Takes(True, 1, BIG)
COUNT = Takes(True, 0, BIG)
POSITIVE = Takes(False, 0, None, low_open=True)
NON_NEGATIVE = Takes(False, 0, None)
PROBABILITY = Takes(False, 0, 1)
SECONDS = Takes(False, 0, 1e7)
POSITIVE_SECONDS = Takes(False, 0, 1e7, low_open=True)

BROADCASTS = ("bootload", "run", "pause", "wakeup", "sleep", "voltage", "reset", "charge")
CALIB_MODES = ("uid", "left", "right", "straight", "save")

NUMERIC: dict[tuple[tuple[str, ...], str], Takes] = {
    (("pso-study",), "--runs"): POSITIVE_INT,
    (("pso-study",), "--iterations"): POSITIVE_INT,
    (("pso-study",), "--particles"): Takes(True, 2, BIG),
    (("pso-study",), "--seed"): COUNT,
    (("pso-study",), "--workers"): POSITIVE_INT,
    (("swarm-study",), "--robots"): Takes(True, 1, 10_000),
    (("swarm-study",), "--runs"): POSITIVE_INT,
    (("swarm-study",), "--duration"): POSITIVE_SECONDS,
    (("swarm-study",), "--seed"): COUNT,
    (("swarm-study",), "--workers"): POSITIVE_INT,
    (("sweep",), "--workers"): POSITIVE_INT,
    (("sim", "run"), "--robots"): Takes(True, 1, 10_000),
    (("sim", "run"), "--duration"): POSITIVE_SECONDS,
    (("sim", "run"), "--seed"): COUNT,
    (("sim", "run"), "--distance-noise"): NON_NEGATIVE,
    (("sim", "run"), "--msg-success"): PROBABILITY,
    (("sim", "run"), "--sample-every"): POSITIVE_INT,
    **{(("ohc", name), "--duration"): SECONDS for name in (*BROADCASTS, "send")},
    **{(("ohc", "calib", mode), "--duration"): SECONDS for mode in CALIB_MODES},
    (("ohc", "send"), "--type"): Takes(True, 0, 127, base=0),
    (("ohc", "calib", "uid"), "uid"): Takes(True, 0, 0xFFFF, base=0),
    (("ohc", "calib", "left"), "value"): Takes(True, 0, 255, base=0),
    (("ohc", "calib", "right"), "value"): Takes(True, 0, 255, base=0),
    (("ohc", "calib", "straight"), "left"): Takes(True, 0, 255, base=0),
    (("ohc", "calib", "straight"), "right"): Takes(True, 0, 255, base=0),
    (("ohc", "upload"), "--passes"): Takes(True, 1, 100_000),
    (("ohc", "upload"), "--time"): POSITIVE_SECONDS,
    (("ohc", "upload"), "--gap-ms"): Takes(False, 0, 10_000, scale=1e-3),
    (("ohc", "upload"), "--bootload-s"): SECONDS,
    (("ohc", "debug"), "--time"): POSITIVE_SECONDS,
    (("virtual-lab",), "--robots"): Takes(True, 1, 1000),
    (("virtual-lab",), "--ir-loss"): PROBABILITY,
    (("virtual-lab",), "--seed"): COUNT,
    (("virtual-lab",), "--wake-interval"): POSITIVE_SECONDS,
    (("virtual-lab",), "--page-busy"): SECONDS,
    (("virtual-lab",), "--ir-repeat"): POSITIVE_SECONDS,
    (("virtual-lab",), "--refresh"): POSITIVE_SECONDS,
    (("virtual-lab",), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("virtual-lab",), "--camera-fps"): Takes(False, 0, 31, low_open=True),
    (("trial", "run"), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("trial", "run"), "--run"): COUNT,
    (("trial", "match"), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("trial", "match"), "--runs"): Takes(True, 2, BIG),
    (("trial", "match"), "--offset-s"): Takes(False, -1e7, 1e7),
    (("trial", "fit"), "--budget"): Takes(True, 1, BIG),
    (("trial", "fit"), "--seed"): COUNT,
    (("trial", "fit"), "--runs"): Takes(True, 2, BIG),
    (("demo",), "--robots"): Takes(True, 2, 1000),
    (("demo",), "--duration"): POSITIVE_SECONDS,
    (("demo",), "--runs"): Takes(True, 2, BIG),
    (("demo",), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("demo",), "--seed"): COUNT,
    (("panel",), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("panel",), "--robots"): Takes(True, 1, 500),
    (("panel",), "--seed"): COUNT,
    (("panel",), "--http-port"): Takes(True, 0, 65535),
    (("panel",), "--grace"): POSITIVE_SECONDS,
    (("track",), "--run"): COUNT,
    (("track",), "--fps"): POSITIVE,
    (("track",), "--max-frames"): POSITIVE_INT,
    (("track",), "--image-every"): COUNT,
    (("track",), "--full-scan-every"): POSITIVE_INT,
    (("track",), "--max-speed-mm-s"): POSITIVE,
    (("track",), "--lost-after-s"): POSITIVE_SECONDS,
    (("calibrate", "arena"), "--camera-height-mm"): POSITIVE,
    (("calibrate", "arena"), "--tag-height-mm"): NON_NEGATIVE,
    (("calibrate", "arena"), "--frame"): COUNT,
    (("calibrate", "intrinsics"), "--square-mm"): POSITIVE,
    (("calibrate", "intrinsics"), "--marker-mm"): POSITIVE,
    (("calibrate", "intrinsics"), "--max-frames"): POSITIVE_INT,
    **{
        (("calibrate", procedure), name): takes
        for procedure in ("roster", "motors", "distance")
        for name, takes in (
            ("--time-scale", Takes(False, 0, 1000, low_open=True)),
            ("--robots", Takes(True, 1, 1000)),
            ("--seed", COUNT),
            ("--spacing-mm", POSITIVE),
        )
    },
    (("calibrate", "roster"), "--bits"): Takes(True, 1, 16),
    (("calibrate", "roster"), "--bit-s"): POSITIVE_SECONDS,
    (("calibrate", "roster"), "--straight-value"): Takes(True, 1, 255),
    (("calibrate", "motors"), "--turn-deg-s"): POSITIVE,
    (("calibrate", "motors"), "--speed-mm-s"): POSITIVE,
    (("calibrate", "motors"), "--rounds"): Takes(True, 1, 10),
    (("calibrate", "distance"), "--listener"): Takes(True, 0, 0xFFFE),
    (("calibrate", "distance"), "--survey-s"): POSITIVE_SECONDS,
    (("virtual-lab",), "--listener"): Takes(True, 0, 0xFFFF),
}
NUMERIC |= {
    (("place",), "--robots"): Takes(True, 1, 1000),
    (("place",), "--seed"): COUNT,
    (("place",), "--time-scale"): Takes(False, 0, 1000, low_open=True),
    (("place",), "--spacing-mm"): POSITIVE,
    (("place",), "--tolerance-mm"): POSITIVE,
    (("place",), "--heading-tolerance-deg"): Takes(False, 0, 180, low_open=True),
    (("place",), "--max-rounds"): Takes(True, 1, 100),
    (("ohc", "upload"), "--ir-loss"): Takes(False, 0, 0.9),
    (("ohc", "upload"), "--max-passes"): Takes(True, 1, 100_000),
    (("virtual-lab",), "--spacing-mm"): POSITIVE,
}
# Numeric arguments with a structured value, each with its own property test below.
STRUCTURED = {
    (("pso-study",), "--noise"): NumberList,
    (("swarm-study",), "--conditions"): conditions,
    (("calibrate", "intrinsics"), "--squares"): squares,
    (("swarm-study",), "--rw-weights"): rw_weights,  # tests/station/test_swarm_study_robustness.py
    (("swarm-study",), "--robustness"): spreads,
}
# Arguments that name a file the command reads, and what is in it.
FILES = {
    (("pso-study",), "--config"): "study",
    (("swarm-study",), "--world"): "world",
    (("swarm-study",), "--kilombo"): "kilombo",
    (("sim", "run"), "--world"): "world",
    (("sim", "run"), "--kilombo"): "kilombo",
    (("sim", "run"), "--light-map"): "image",
    (("track",), "--calibration"): "calibration",
    (("track",), "--roster"): "roster",
    (("calibrate", "arena"), "--layout"): "layout",
    (("calibrate", "arena"), "--intrinsics"): "intrinsics",
    (("ohc", "upload"), "FILE"): "hex",
    (("ohc", "upload"), "--calibration"): "calibration",
    (("ohc", "upload"), "--roster"): "roster",
    (("virtual-lab",), "--programs"): "program",
    (("trial", "run"), "spec"): "trial spec",
    (("sweep",), "SPEC.toml"): "sweep",
    (("trial", "run"), "--lab"): "lab",
    (("trial", "run"), "--calibration"): "calibration",
    (("trial", "run"), "--roster"): "roster",
    (("trial", "run"), "--programs"): "program",
    (("trial", "match"), "spec"): "trial spec",
    (("trial", "match"), "--lab"): "lab",
    (("trial", "match"), "--calibration"): "calibration",
    (("trial", "match"), "--roster"): "roster",
    (("trial", "match"), "--programs"): "program",
    (("trial", "fit"), "spec"): "trial spec",
    (("trial", "fit"), "--programs"): "program",
    (("programs", "list"), "--programs"): "program",
    (("programs", "show"), "--programs"): "program",
    **{(("calibrate", p), "--lab"): "lab" for p in ("roster", "motors", "distance")},
    **{
        (("calibrate", p), "--calibration"): "calibration" for p in ("roster", "motors", "distance")
    },
    **{(("calibrate", p), "--roster"): "roster" for p in ("motors", "distance")},
    **{(("calibrate", p), "--programs"): "program" for p in ("motors", "distance")},
    (("panel",), "--lab"): "lab",
    (("panel",), "--calibration"): "calibration",
    (("panel",), "--roster"): "roster",
    (("panel",), "--programs"): "program",
    (("panel",), "--spec"): "trial spec",
}
FILES |= {
    (("place",), "--lab"): "lab",
    (("place",), "--calibration"): "calibration",
    (("place",), "--roster"): "roster",
    (("place",), "--programs"): "program",
    (("place",), "--poses"): "poses",
}
# The OHC's commands take a lab file for its port (a robot's debug port is not the OHC's).
OHC_POSITIONALS = {
    ("ohc", "upload"): ["cs-cpvm"],
    ("ohc", "send"): ["01"],
    ("ohc", "calib", "uid"): ["1"],
    ("ohc", "calib", "left"): ["60"],
    ("ohc", "calib", "right"): ["60"],
    ("ohc", "calib", "straight"): ["60", "60"],
}
OHC_COMMANDS = [("ohc", c) for c in ("bootload", "run", "pause", "wakeup", "sleep", "voltage")]
OHC_COMMANDS += [("ohc", c) for c in ("reset", "charge", "stop", "led", "send", "upload")]
OHC_COMMANDS += [("ohc", "calib", c) for c in ("uid", "left", "right", "straight", "save")]
FILES |= {(command, "--lab"): "lab" for command in OHC_COMMANDS}
FILES[(("ohc", "debug"), "--lab")] = "lab"  # its listener's debug port
# Arguments that name a folder the command reads (each with its own test below).
FOLDERS = {  # trial fit's: tests/station/test_trial_fit.py
    (("trial", "fit"), "--real-from"),
    (("trial", "fit"), "--profiles"),
    (("trial", "match"), "--real-from"),
    (("trial", "match"), "--profiles"),
    (("trial", "run"), "--profiles"),
}
# The panel's HTTPS certificate and key (tests/station/apps/panel/test_panel_safety.py).
CERTIFICATES = {(("panel",), "--certfile"), (("panel",), "--keyfile")}
# Files with their own tests: Kilombo's bots file (tests/sim_backend/world/
# test_kilombo_formation.py) and a virtual lab's placement poses (tests/station/test_place_cli.py).
OWN_TESTS = {(("swarm-study",), "--kilombo-bots"), (("virtual-lab",), "--poses")}
# A file, or a registered program's name: not a Path argument, but read as a file when it is one.
FILE_OR_NAME = {(("ohc", "upload"), "FILE")}
NOT_NUMERIC = (None, hex_bytes)  # names, ports, tag families, camera specs; message bytes


# -- the tables match the parsers -------------------------------------------------------
def test_every_numeric_argument_has_a_validator_and_a_row():
    found, structured, bare = {}, set(), []
    for command, parser in leaf_parsers():
        for action in arguments(parser):
            key = (command, name_of(action))
            if isinstance(action.type, Number):
                found[key] = action.type
            elif isinstance(action.type, NumberList) or action.type in STRUCTURED.values():
                structured.add(key)
            elif action.type is Path:
                continue
            elif action.type not in NOT_NUMERIC or (
                isinstance(action.default, int | float) and not isinstance(action.default, bool)
            ):
                bare.append(key)
    assert bare == [], f"numeric arguments without a station.apps.options validator: {bare}"
    assert set(found) == set(NUMERIC)
    assert structured == set(STRUCTURED)
    for key, number in found.items():
        takes = NUMERIC[key]
        assert (number.integer, number.low, number.high, number.low_open, number.base) == (
            takes.integer,
            takes.low,
            takes.high,
            takes.low_open,
            takes.base,
        ), key
        assert number.scale == takes.scale, key


def test_every_file_argument_has_a_row():
    files = set()
    for command, parser in leaf_parsers():
        for action in arguments(parser):
            written = action.dest == "out" or (command, name_of(action)) in OTHER_OUTPUTS
            if action.type is Path and not written:
                files.add((command, name_of(action)))
    assert files | FILE_OR_NAME == set(FILES) | FOLDERS | CERTIFICATES | OWN_TESTS


# -- numbers ----------------------------------------------------------------------------
REQUIRED = {
    ("pso-study",): ["--out", "o"],
    ("swarm-study",): ["--out", "o"],
    ("sweep",): ["s.toml", "--out", "o"],
    ("sim", "run"): ["--out", "o"],
    ("track",): ["--camera", "0", "--calibration", "c.json", "--roster", "r.toml", "--out", "o"],
    ("calibrate", "arena"): ["--camera", "0", "--out", "o.json"],
    ("calibrate", "intrinsics"): ["--camera", "0", "--out", "o.json"],
    ("ohc", "upload"): ["p.hex"],
    ("ohc", "send"): ["01"],
    ("ohc", "debug"): ["--port", "p"],
    ("trial", "run"): ["trial.toml", "--backend", "sim", "--out", "o"],
    ("trial", "match"): ["trial.toml", "--real", "virtual", "--out", "o"],
    ("trial", "fit"): ["trial.toml", "--real-from", "r", "--out", "o"],
    ("calibrate", "roster"): ["lab", "--backend", "sim"],
    ("calibrate", "motors"): ["lab", "--backend", "sim"],
    ("calibrate", "distance"): ["lab", "--backend", "sim", "--listener", "1"],
    ("place",): ["grid", "--backend", "sim"],
}
POSITIONALS = {
    ("ohc", "calib", "uid"): ["uid"],
    ("ohc", "calib", "left"): ["value"],
    ("ohc", "calib", "right"): ["value"],
    ("ohc", "calib", "straight"): ["left", "right"],
}


def argv_with(command: tuple[str, ...], name: str, text: str) -> list[str]:
    """A command line giving ``text`` to the argument ``name``, everything else as required."""
    argv = [*command, *REQUIRED.get(command, [])]
    positionals = POSITIONALS.get(command, [])
    if name.startswith("--"):
        return [
            *argv,
            f"{name}={text}",
            *(["--", *["60"] * len(positionals)] if positionals else []),
        ]
    return [*argv, "--", *(text if p == name else "60" for p in positionals)]


EDGES = ["-1", "0", "0.5", "1.5", "nan", "inf", "-inf", "1e400", str(BIG + 1), "0x10", "", "abc"]
texts = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-20, 20).map(lambda v: f"{v:.3g}"),
    st.sampled_from(EDGES),
)


PARSER = build_parser()  # parsing only: a value the CLI accepts is never run


def check_number(command, name, takes: Takes, text: str, capsys) -> None:
    capsys.readouterr()
    argv = argv_with(command, name, text)
    expected = takes.value(text)
    if expected is None:
        assert run_cli(argv) == 2, (argv, expected)
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert f"argument {name}:" in err and "Traceback" not in err, err
    else:
        parsed = PARSER.parse_args(argv)
        dest = name.lstrip("-").replace("-", "_")
        assert getattr(parsed, dest) == pytest.approx(expected), (argv, expected)


@pytest.mark.parametrize(
    ("command", "name"), list(NUMERIC), ids=lambda v: " ".join(v) if isinstance(v, tuple) else v
)
def test_a_numeric_argument_refuses_what_it_cannot_take_in_one_line(command, name, capsys):
    for text in EDGES:
        check_number(command, name, NUMERIC[(command, name)], text, capsys)

    @settings(
        max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
    )
    @given(texts)
    def random_values(text):
        check_number(command, name, NUMERIC[(command, name)], text, capsys)

    random_values()


def one_line_naming(capsys, status: int, name: str) -> str:
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"argument {name}:" in err, err
    return err


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.sampled_from(["0", "0.1", "2", "-1", "nan", "inf", "x", ""]), min_size=1, max_size=4
    )
)
def test_noise_levels_refuse_any_bad_level(capsys, parts):
    capsys.readouterr()
    text = ",".join(parts)
    argv = ["pso-study", "--out", "o", f"--noise={text}"]
    good = all(NON_NEGATIVE.value(part) is not None for part in parts)
    if good:
        assert PARSER.parse_args(argv).noise == tuple(float(p) for p in parts)
    else:
        one_line_naming(capsys, run_cli(argv), "--noise")


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["0", "10", "-1", "nan", "x"]),
            st.sampled_from(["1", "0.8", "1.5", "-0.1", "inf", ""]),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_conditions_refuse_any_bad_pair(capsys, pairs):
    capsys.readouterr()
    text = ",".join(f"{noise}:{success}" for noise, success in pairs)
    argv = ["swarm-study", "--out", "o", f"--conditions={text}"]
    good = all(
        NON_NEGATIVE.value(noise) is not None and PROBABILITY.value(success) is not None
        for noise, success in pairs
    )
    if good:
        assert len(PARSER.parse_args(argv).conditions) == len(pairs)
    else:
        one_line_naming(capsys, run_cli(argv), "--conditions")


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from(["7", "2", "3", "1000", "1001", "-4", "nan", "x"]),
    st.sampled_from(["5", "0", "3", "99999999999", "1.5"]),
)
def test_squares_refuse_a_side_out_of_range(capsys, across, down):
    capsys.readouterr()
    argv = [
        "calibrate",
        "intrinsics",
        "--camera",
        "0",
        "--out",
        "o.json",
        f"--squares={across}x{down}",
    ]
    side = Takes(True, 3, 1000)
    if side.value(across) is not None and side.value(down) is not None:
        assert PARSER.parse_args(argv).squares == (int(across), int(down))
    else:
        one_line_naming(capsys, run_cli(argv), "--squares")


# -- files ------------------------------------------------------------------------------
def png() -> bytes:
    ok, data = cv2.imencode(".png", np.tile(np.arange(0, 256, 8, dtype=np.uint8), (20, 1)))
    assert ok
    return data.tobytes()


def calibration_json() -> str:
    from vision_tracker.arena import ArenaCalibration, ArenaLayout

    calibration = ArenaCalibration(
        image_size=(640, 480),
        homography=((2.0, 0.0, -640.0), (0.0, -2.0, 480.0), (0.0, 0.0, 1.0)),
        layout=ArenaLayout(),
        reprojection_error_mm=0.1,
        reprojection_error_px=0.1,
        corner_tags_used=(583, 584, 585, 586),
    )
    return calibration.model_dump_json()


def lab_json() -> str:
    from sim_backend.virtual_lab.labfile import LabFile

    corners = {"family": "DICT_APRILTAG_36h11", "size_mm": 60.0, "ids": [583, 584, 585, 586]}
    corners["centres_mm"] = [[-500, -400], [500, -400], [500, 400], [-500, 400]]
    lab = LabFile(
        port="no-such-port",
        camera="http://127.0.0.1:9/stream.mjpg",
        time_scale=10.0,
        camera_height_mm=1500.0,
        arena={"width_mm": 1113.0, "height_mm": 889.0, "corner_tags": corners},
        roster=[{"tag": 1, "uid": 1}],
        robot_tag_size_mm=20.0,
        robot_tag_height_mm=34.0,
    )
    return lab.model_dump_json()


def hex_text() -> str:
    import io

    from intelhex import IntelHex

    image = IntelHex()
    image.frombytes(bytes(range(48)))
    out = io.StringIO()
    image.write_hex_file(out)
    return out.getvalue()


VALID: dict[str, bytes] = {
    "study": b'runs = 3\nfunctions = ["sphere"]\n[noise]\nsphere = [0.0, 0.1]\n',
    "world": b"robots = 5\nseed = 2\n[comms]\nmsg_success = 0.9\n",
    "kilombo": b'{"nBots": 4, "simulationTime": 2, "commsRadius": 60}',
    "image": png(),
    "calibration": calibration_json().encode(),
    "roster": b"[[robot]]\ntag = 1\nuid = 3\n[[robot]]\ntag = 2\nuid = 4\n",
    "poses": b"uid,x_mm,y_mm,theta_deg\n3,0,0,90\n4,100,0,\n",
    "layout": b"corner_tag_size_mm = 50\n[corner_tags]\n10 = [-500, -400]\n11 = [500, -400]\n"
    b"12 = [500, 400]\n13 = [-500, 400]\n",
    "intrinsics": b'{"camera_matrix": [[1000, 0, 320], [0, 1000, 240], [0, 0, 1]], '
    b'"dist_coeffs": [0, 0, 0, 0, 0], "image_size": [640, 480]}',
    "hex": hex_text().encode(),
    "program": b'name = "walk"\nhex = "walk.hex"\ncontroller = "my_lab.walk:RandomWalk"\n',
    "trial spec": b'program = "pvm"\nduration_s = 5\nseed = 1\n[robots]\ncount = 3\n',
    "sweep": b'[study]\nruns = 2\nalgorithm = "pvm"\n[grid]\nrobots = [5, 8]\n',
    "lab": lab_json().encode(),
}
WRONG_TYPES: dict[str, list[bytes]] = {
    "poses": [b"uid,x_mm\n3,0\n", b"uid,x_mm,y_mm\nthree,0,0\n", b"uid,x_mm,y_mm\n3,0,0,9\n"],
    "study": [
        b'runs = "many"\n',
        b"functions = 3\n",
        b"noise = [1, 2]\n",
        b'[noise]\nsphere = "loud"\n',
    ],
    "world": [
        b'robots = "five"\n',
        b"[comms]\nmsg_success = [0.9]\n",
        b"arena = 3\n",
        b"[motion]\npreset = 7\n",
    ],
    "kilombo": [b'{"nBots": "4"}', b'{"simulationTime": [2]}', b"[1, 2]", b'{"formation": 3}'],
    "image": [b"P5 not an image\n", b'{"an": "image?"}'],
    "roster": [
        b"robot = 1\n",
        b'[[robot]]\ntag = "one"\nuid = 3\n',
        b"[[robot]]\ntag = 1\nuid = [3]\n",
    ],
    "layout": [
        b'corner_tag_size_mm = "big"\n',
        b'[corner_tags]\n10 = "here"\n',
        b"corner_tags = 4\n",
    ],
    "intrinsics": [
        b'{"camera_matrix": "eye", "image_size": [640, 480]}',
        b'{"camera_matrix": [[1]], "image_size": 640}',
    ],
    "hex": [b":10000000ZZ\n", b"hello\n"],
    "program": [
        b'name = 3\nhex = "walk.hex"\ncontroller = "my_lab.walk:RandomWalk"\n',
        b'name = "walk"\nhex = ["walk.hex"]\ncontroller = "my_lab.walk:RandomWalk"\n',
        b'name = "walk"\nhex = "walk.hex"\ncontroller = "not a controller"\n',
        b'name = "walk"\nhex = "walk.hex"\ncontroller = "a:b"\noptions = 4\n',
    ],
    "trial spec": [
        b"program = 3\nduration_s = 5\n",
        b'program = "pvm"\nduration_s = "long"\n',
        b'program = "pvm"\nduration_s = 5\nrobots = 3\n',
        b'program = "pvm"\nduration_s = 5\n[[start]]\ncommand = 1\n',
    ],
    "lab": [b'{"port": 3}', b"[1, 2]", b'{"time_scale": "fast"}'],
    "sweep": [
        b'[grid]\nrobots = "many"\n',
        b"[[grid]]\nrobots = [1]\n",
        b"[study]\nalgorithm = 5\n[grid]\nrobots = [5]\n",
        b"points = 3\n",
        b"[grid]\nworld.comms = [1]\n",
    ],
}
for field in ("homography", "image_size", "layout", "corner_tags_used", "camera_centre_mm"):
    data = json.loads(VALID["calibration"])
    data[field] = {"zz": [1]}
    WRONG_TYPES.setdefault("calibration", []).append(json.dumps(data).encode())
# What stops each command, once its files are read, when the file is fine: (argv, its words).
FOLDER, FILE = "existing-folder", "existing-file"


def argv_for_file(command, name, path: Path, root: Path) -> tuple[list[str], str]:
    """A command line reading ``path`` as ``name``, set to stop safely just after its files."""
    if name == "FILE":
        return ["ohc", "upload", str(path), "--port", str(root / "no-such-port")], "no-such-port"
    if command == ("virtual-lab",):  # a folder where the lab file should go
        return [*command, "--no-camera", "--describe", str(root / FOLDER), name, str(path)], (
            "--describe"
        )
    if command == ("ohc", "upload") and name in ("--roster", "--calibration"):
        others = {"--calibration": root / "calibration.json", "--roster": root / "roster.toml"}
        others.pop(name)
        given = [str(x) for item in others.items() for x in item]
        camera = ["--camera", "0", "--port", str(root / "no-such-port")]  # read before the port
        return ["ohc", "upload", "cs-cpvm", *camera, *given, name, str(path)], "no-such-port"
    if command[0] == "ohc":  # the lab file names a port that does not exist
        return [*command, *OHC_POSITIONALS.get(command, []), name, str(path)], "no-such-port"
    out = str(root / FILE)
    if command[0] == "trial":
        return argv_for_trial(command[1], name, path, root, out), "--out"
    if command[0] == "calibrate" and command[1] in ("roster", "motors", "distance"):
        return argv_for_calibrate(command, name, path, root, out), "LAB"
    if command == ("panel",):
        return argv_for_panel(name, path, root, out), "--out"
    if command == ("place",):
        return argv_for_place(name, path, root), "--spacing-mm is for"
    if command == ("sweep",):
        return ["sweep", str(path), "--out", out], "--out"
    if command[0] == "programs":  # the program's image is missing: listing it stops there
        return [*command, *(["walk"] if command[1] == "show" else []), name, str(path)], "walk"
    if command == ("calibrate", "arena"):
        out = str(root / FOLDER)  # a folder where the calibration file should go
    argv = [*command, "--out", out, name, str(path)]
    if command == ("track",):
        others = {"--calibration": root / "calibration.json", "--roster": root / "roster.toml"}
        others.pop(name)
        argv += [
            *(str(x) for item in others.items() for x in item),
            "--camera",
            str(root / "no-cam"),
        ]
        return argv, "no-cam"
    if command == ("calibrate", "arena"):
        return [*argv, "--camera", str(root / "no-cam")], "--out"
    if name == "--light-map":
        argv += ["--field", "image"]
    if command == ("swarm-study",):  # the kilombo file's 2 s hold fewer ticks than 101 samples
        argv += ["--duration", "10"]
    return argv, "--out"


def argv_for_calibrate(command, name: str, path: Path, root: Path, lab: str) -> list[str]:
    """A swarm calibration reading ``path`` as ``name``; its lab folder is a file in the way."""
    argv = [*command, lab, "--backend", "real", name, str(path)]
    if name != "--lab":  # a lab file names the camera
        argv += ["--camera", str(root / "no-cam")]
    if command[1] == "roster":
        argv += ["--tags", "1-3"]
    elif name != "--roster":
        argv += ["--roster", str(root / "roster.toml")]
    if command[1] == "distance":
        argv += ["--listener", "1"]
    return argv


def kept_run(root: Path) -> Path:
    """A kept real run of one robot, two samples (what trial fit needs to get to --out)."""
    kept = root / "fit-kept-run"
    if not (kept / "trajectory.parquet").is_file():
        import pandas as pd

        kept.mkdir(exist_ok=True)
        pose = {"run": [0, 0], "t_s": [0.0, 1.0], "uid": [1, 1], "x_mm": [0.0, 0.0]}
        pd.DataFrame({**pose, "y_mm": [0.0, 0.0], "theta_rad": [0.0, 0.0]}).to_parquet(
            kept / "trajectory.parquet"
        )
    return kept


def argv_for_trial(action: str, name: str, path: Path, root: Path, out: str) -> list[str]:
    """``trial run`` or ``trial match`` reading ``path`` as ``name``; its output is in the
    way, so it stops there."""
    spec = str(path if name == "spec" else root / "trial.toml")
    argv = ["trial", action, spec, "--out", out]
    if action == "fit":  # a kept run to fit: the output in the way stops it
        return [
            *argv,
            "--real-from",
            str(kept_run(root)),
            *([name, str(path)] if name == "--programs" else []),
        ]
    backend = "--backend" if action == "run" else "--real"
    if name in ("spec", "--programs"):
        first = "sim" if action == "run" else "virtual"
        return [*argv, backend, first, *([name, str(path)] if name == "--programs" else [])]
    if name == "--lab":
        return [*argv, backend, "virtual", "--lab", str(path)]
    others = {"--calibration": root / "calibration.json", "--roster": root / "roster.toml"}
    others[name] = path
    argv += [backend, "real", "--camera", str(root / "no-cam")]
    return argv + [str(x) for item in others.items() for x in item]


def argv_for_panel(name: str, path: Path, root: Path, out: str) -> list[str]:
    """``panel`` reading ``path`` as ``name``; its trials' folder is in the way, so it stops
    there, before it opens a backend or serves."""
    argv = ["panel", "--out", out]
    if name == "--lab":
        return [*argv, "--lab", str(path)]
    if name in ("--programs", "--spec"):
        return [*argv, "--backend", "sim", name, str(path)]
    others = {"--calibration": root / "calibration.json", "--roster": root / "roster.toml"}
    others[name] = path
    argv += ["--backend", "real", "--camera", str(root / "no-cam")]
    return argv + [str(x) for item in others.items() for x in item]


def argv_for_place(name: str, path: Path, root: Path) -> list[str]:
    """``place`` reading ``path`` as ``name``; --spacing-mm does not go with its layout, so it
    stops there, before it opens a backend."""
    if name == "--poses":
        return ["place", "poses", "--backend", "sim", "--poses", str(path), "--spacing-mm", "5"]
    argv = ["place", "clear-corners", "--spacing-mm", "5"]
    if name == "--lab":
        return [*argv, "--backend", "virtual", "--lab", str(path)]
    if name == "--programs":
        return [*argv, "--backend", "sim", name, str(path)]
    others = {"--calibration": root / "calibration.json", "--roster": root / "roster.toml"}
    others[name] = path
    argv += ["--backend", "real", "--camera", str(root / "no-cam")]
    return argv + [str(x) for item in others.items() for x in item]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("files")
    (root / FOLDER).mkdir()
    (root / FILE).write_text("in the way")
    (root / "calibration.json").write_bytes(VALID["calibration"])
    (root / "roster.toml").write_bytes(VALID["roster"])
    (root / "trial.toml").write_bytes(VALID["trial spec"])
    return root


@st.composite
def malformed(draw, kind: str) -> tuple[bytes, bool]:
    """A broken version of a valid file, and whether it can never be valid."""
    valid = VALID[kind]
    how = draw(st.sampled_from(["bytes", "truncated", "wrong"]))
    if how == "bytes":
        if kind == "image":
            return draw(st.binary(max_size=40)), True
        at = draw(st.integers(0, len(valid)))
        return valid[:at] + b"\xff" + valid[at:], True
    if how == "truncated":
        return valid[: draw(st.integers(0, len(valid) - 1))], False
    return draw(st.sampled_from(WRONG_TYPES[kind])), True


def refused_in_one_line(capsys, status: int, path: Path, must_name_file: bool, stop: str) -> None:
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err, err
    if must_name_file:
        assert str(path) in err, err
    else:
        assert str(path) in err or stop in err, err


@pytest.mark.parametrize(
    ("command", "name"), list(FILES), ids=lambda v: " ".join(v) if isinstance(v, tuple) else v
)
def test_a_malformed_file_is_one_line_naming_it_before_any_work(command, name, root, capsys):
    kind = FILES[(command, name)]
    path = root / f"{kind}-input"
    path.write_bytes(VALID[kind])
    argv, stop = argv_for_file(command, name, path, root)
    capsys.readouterr()
    refused_in_one_line(capsys, run_cli(argv), path, False, stop)  # a good file: the safe stop
    path.write_bytes(b"")
    refused_in_one_line(capsys, run_cli(argv), path, False, stop)
    if kind != "image":  # a text file with a Latin-1 byte on its last line
        path.write_bytes(VALID[kind] + b"\n\xe9")
        status, err = run_cli(argv), capsys.readouterr().err
        line = VALID[kind].count(b"\n") + 2
        encoding = "ASCII" if kind == "hex" else "UTF-8"
        assert status == 2 and f"{path}: line {line}: not {encoding} text (byte 0xe9)" in err, err

    @settings(
        max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
    )
    @given(malformed(kind))
    def broken(case):
        content, never_valid = case
        path.write_bytes(content)
        capsys.readouterr()
        refused_in_one_line(capsys, run_cli(argv), path, never_valid, stop)

    broken()


def test_a_kept_run_that_cannot_be_read_is_one_line_naming_it_before_any_work(root, capsys):
    """``trial match --real-from DIR``: a folder without a real run, a trajectory that is no
    Parquet file, a summary that is no JSON."""
    out = root / "match-out"
    kept = root / "kept-run"
    kept.mkdir(exist_ok=True)
    argv = ["trial", "match", str(root / "trial.toml"), "--real-from", str(kept), "--out", str(out)]
    cases = [
        (kept, None, None),
        (kept / "trajectory.parquet", b"PAR1 not really", None),
        (kept / "summary.json", b'{"spec": ', b"PAR1"),
    ]
    for named, content, trajectory in cases:
        if content is not None:
            named.write_bytes(content)
        if trajectory is not None:
            import pandas as pd

            pd.DataFrame(
                {
                    "run": [0],
                    "t_s": [0.0],
                    "uid": [1],
                    "x_mm": [0.0],
                    "y_mm": [0.0],
                    "theta_rad": [0.0],
                }
            ).to_parquet(kept / "trajectory.parquet")
        capsys.readouterr()
        status, err = run_cli(argv), capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
        assert str(named) in err, err
        assert not out.exists()  # nothing made before the kept run was read


def test_a_profiles_folder_that_cannot_be_read_is_one_line_naming_it_before_any_work(root, capsys):
    """``trial run --profiles LAB`` and ``trial match --profiles LAB``: no such folder, no
    profiles in it, a profile that is no JSON."""
    lab = root / "profiles-lab"
    spec = str(root / "trial.toml")
    out = root / "profiles-out"
    commands = [
        ["trial", "run", spec, "--backend", "sim", "--out", str(out)],
        ["trial", "match", spec, "--real", "virtual", "--out", str(out)],
    ]
    cases = [(lab, None), (lab / "profiles", b""), (lab / "profiles" / "3.json", b'{"uid": ')]
    for named, content in cases:
        if content is not None and named.suffix != ".json":
            named.mkdir(parents=True)
        elif content is not None:
            named.write_bytes(content)
        for argv in commands:
            capsys.readouterr()
            status, err = run_cli([*argv, "--profiles", str(lab)]), capsys.readouterr().err
            assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
            assert str(named if named.suffix == ".json" else lab) in err, err
            assert not out.exists()  # nothing made before the profiles were read
