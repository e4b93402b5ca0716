"""The live virtual lab through its real pty: pyserial and the OHC link drive robots in a world."""

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from intelhex import IntelHex

from ohc_protocol.calib import calib_straight, calib_turn_left
from ohc_protocol.clock import LabClock
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType, boot_size_message
from ohc_protocol.packets import PAGE_SIZE, BootPage, ForwardMsg
from ohc_protocol.program import load_hex
from ohc_protocol.upload import UploadConfig, upload
from sim_backend.errors import SimError
from sim_backend.kernel_cache import SET_BY_US
from sim_backend.programs import builtin_registry
from sim_backend.virtual_lab.camera import CameraModel
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab
from sim_backend.virtual_lab.labfile import LabFile
from sim_backend.world.config import TICKS_PER_SECOND
from vision_tracker.arena import ArenaLayout, calibrate_arena
from vision_tracker.pipeline import TrackingPipeline
from vision_tracker.roster import Roster
from vision_tracker.sources import open_source
from vision_tracker.tag_detector import TagDetector

from .motors import LEFT, common_value

SPREAD_OUT = {"formation": {"kind": "grid", "spacing_mm": 120.0}}  # no contacts


@contextlib.contextmanager
def running_lab(scale: float = 20.0, **options):
    """A lab and an OHC link to its pty on a clock of the lab's scale."""
    config = LiveLabConfig(
        **{"robots": 8, "time_scale": scale, "camera": False, "ir_loss": 0.0, **options}
    )
    with VirtualLab(config) as lab, OHCLink(lab.port, clock=LabClock(scale)) as link:
        yield lab, link


# At a high time scale 130 ms of lab time is a few wall milliseconds, which a loaded machine's
# scheduling can exceed (a pty has no wire timing): a wider gap and more passes keep the
# uploads whole, as the station does at high scales.
UPLOAD = UploadConfig(passes=4, packet_gap_s=0.3, bootload_s=0.5)


def command(kind: MessageType) -> Message:
    return Message.command(kind)


def moved(before, after) -> np.ndarray:
    """How far each robot's centre moved (mm) between two ``lab.poses()``."""
    return np.hypot(after[1] - before[1], after[2] - before[2])


def changed(before, after) -> np.ndarray:
    """Robots whose pose changed: the centre by 0.5 mm or the heading by 3 degrees."""
    turned = np.abs(np.angle(np.exp(1j * (after[3] - before[3]))))
    return (moved(before, after) > 0.5) | (turned > np.radians(3))


def everyone_in(lab, state: str) -> bool:
    return lab.wait_until(lambda ohc: all(r.state == state for r in ohc.robots), 5.0)


def test_an_uploaded_program_runs_pause_stops_it_and_run_resumes(tmp_path):
    with running_lab() as (lab, link):
        upload(link, builtin_registry().get("cpvm").program, UPLOAD)
        with lab.lock:
            assert lab.live.program_names() == ["cpvm"] * 8
        start = lab.poses()
        link.broadcast(command(MessageType.RUN), 0.5)
        assert everyone_in(lab, "RUNNING")
        lab.clock.sleep(8.0)
        assert changed(start, lab.poses()).all()
        assert lab.status()["programs"] == {"cpvm": 8}
        link.broadcast(command(MessageType.WAKEUP), 0.5)
        assert everyone_in(lab, "IDLE")
        paused = lab.poses()
        lab.clock.sleep(3.0)
        assert (moved(paused, lab.poses()) == 0.0).all()
        link.broadcast(command(MessageType.RUN), 0.5)
        lab.clock.sleep(3.0)
        with lab.lock:
            declared = lab.live.success()
        done = np.zeros(8, bool) if declared is None else declared[0]
        assert (changed(paused, lab.poses()) | done).all()  # a robot at the light may stay
        assert all(robot.setup_runs == 1 for robot in lab.robots)  # resumed, not restarted


def test_an_image_uploaded_as_kilogui_does_runs_its_program():
    """kilogui announces size // 128 + 1 pages: a 256-byte image goes out as 3 pages, the last
    all zeros. The robots write all 3; the lab knows the program by its own 2 pages."""
    image = builtin_registry().get("pvm").program.image
    pages = len(image) // PAGE_SIZE + 1
    padded = image.ljust(pages * PAGE_SIZE, b"\0")
    assert (len(image), pages) == (256, 3)
    with running_lab() as (lab, link):
        link.packet_gap_s = UPLOAD.packet_gap_s
        link.broadcast(command(MessageType.BOOT), 0.5)
        for _ in range(20):  # passes until every robot has every page (a busy machine loses some)
            link.send(ForwardMsg(boot_size_message(pages)))
            for page in range(pages):
                link.send(BootPage(page, padded[page * PAGE_SIZE : (page + 1) * PAGE_SIZE]))
            if lab.wait_until(lambda ohc: set(ohc.states()) == {"IDLE"}, 0.3):
                break
        link.stop()
        assert everyone_in(lab, "IDLE")
        assert all(robot.program_pages == pages for robot in lab.robots)
        start = lab.poses()
        link.broadcast(command(MessageType.RUN), 0.5)
        assert everyone_in(lab, "RUNNING")
        lab.clock.sleep(4.0)
        status = lab.status()
        assert status["programs"] == {"pvm": 8} and status["unknown_images"] == []
        assert changed(start, lab.poses()).all()


def test_an_unknown_image_leaves_the_robots_idle_and_status_says_so(tmp_path):
    hexfile = IntelHex()
    hexfile.frombytes(bytes(range(200)), offset=0)
    hexfile.write_hex_file(str(tmp_path / "foreign.hex"))
    program = load_hex(tmp_path / "foreign.hex")
    with running_lab() as (lab, link):
        upload(link, program, UPLOAD)
        start = lab.poses()
        link.broadcast(command(MessageType.RUN), 0.5)
        lab.clock.sleep(4.0)
        assert (moved(start, lab.poses()) == 0.0).all()
        status = lab.status()
        assert status["unknown_images"] == list(range(1, 9))
        assert status["programs"] == {"none": 8}


def test_calib_turn_left_pivots_every_robot_and_straight_drives():
    with running_lab(world=SPREAD_OUT) as (lab, link):
        turn, straight = common_value(lab.truths, [LEFT]), common_value(lab.truths)
        link.broadcast(calib_turn_left(turn).to_message(), 0.3)
        start = lab.poses()
        lab.clock.sleep(1.0)
        end = lab.poses()
        turned = np.angle(np.exp(1j * (end[3] - start[3])))
        assert (turned > 0.1).all(), turned
        link.broadcast(calib_straight(straight, straight).to_message(), 0.3)
        start = lab.poses()
        lab.clock.sleep(2.0)
        end = lab.poses()
        along = (end[1] - start[1]) * np.cos(start[3]) + (end[2] - start[2]) * np.sin(start[3])
        assert (along > 3.0).all(), along


@pytest.mark.parametrize("bit", [0, 2])
def test_readuid_turns_exactly_the_robots_whose_bit_is_set(bit):
    with running_lab() as (lab, link):
        link.broadcast(Message(bytes([bit]) + bytes(8), MessageType.READUID), 0.3)
        start = lab.poses()
        lab.clock.sleep(1.0)
        turning = moved(start, lab.poses()) > 0.5
        expected = [(uid >> bit) & 1 == 1 for uid in range(1, 9)]
        assert turning.tolist() == expected


@pytest.mark.parametrize("scale", [1.0, 10.0])
def test_world_ticks_follow_lab_time_at_any_scale(scale):
    with running_lab(scale, robots=3) as (lab, link):
        link.broadcast(command(MessageType.RUN), 0.2)
        first = lab.status()
        lab.clock.sleep(1.5)
        last = lab.status()
        ticks = last["world_tick"] - first["world_tick"]
        lab_s = last["lab_time_s"] - first["lab_time_s"]
        assert abs(ticks - lab_s * TICKS_PER_SECOND) < 1.0


def test_in_process_frames_have_increasing_lab_timestamps_on_the_tick_grid():
    with running_lab(5.0, camera=True, serve_camera=False) as (lab, _link):
        assert lab.camera_url is None
        frames = [frame for _, frame in zip(range(5), lab.frames(), strict=False)]
    stamps = np.array([f.t_s for f in frames])
    assert (np.diff(stamps) > 0).all()
    assert np.allclose(stamps * TICKS_PER_SECOND, np.round(stamps * TICKS_PER_SECOND))
    assert all(f.image.shape == (1080, 1920, 3) for f in frames)  # colour, with the LEDs


def test_the_tracker_finds_the_robots_at_their_true_poses_through_the_http_stream():
    with running_lab(5.0, camera=True, world=SPREAD_OUT) as (lab, _link):
        facts = LabFile.model_validate(lab.describe())
        assert facts.camera == lab.camera_url and facts.camera.startswith("http://127.0.0.1:")
        with open_source(facts.camera) as source:
            frames = [frame for _, frame in zip(range(4), source, strict=False)]
        _, x, y, theta = lab.poses()  # the robots stand still: IDLE
    stamps = np.array([f.t_s for f in frames])
    assert (np.diff(stamps) > 0).all()  # the lab's timestamps, carried by the stream
    corners = facts.arena.corner_tags
    layout = ArenaLayout(
        corner_tags=dict(zip(corners.ids, corners.centres_mm, strict=True)),
        corner_tag_size_mm=corners.size_mm,
    )
    image = frames[0].image
    calibration = calibrate_arena(
        TagDetector().detect(image),
        (image.shape[1], image.shape[0]),
        layout,
        camera_height_mm=facts.camera_height_mm,
        tag_height_mm=facts.robot_tag_height_mm,
    )
    roster = Roster.from_tags([r.tag for r in facts.roster], [r.uid for r in facts.roster])
    tracked = TrackingPipeline(calibration, roster).process(frames[-1]).poses
    seen = tracked.state == 1
    assert seen.sum() == 8
    row = np.asarray(tracked.uid[seen]) - 1
    error = np.hypot(tracked.x_mm[seen] - x[row], tracked.y_mm[seen] - y[row])
    assert error.max() < 3.0, error
    heading = np.angle(np.exp(1j * (tracked.theta_rad[seen] - theta[row])))
    assert np.degrees(np.abs(heading)).max() < 3.0


def test_a_camera_that_cannot_keep_up_drops_frames_and_counts_them():
    slow = CameraModel(width_px=1920, height_px=1080)
    options = {"camera": True, "camera_fps": 30.0, "camera_model": slow, "serve_camera": False}
    with running_lab(200.0, **options) as (lab, _link):
        indices = [frame.index for _, frame in zip(range(4), lab.frames(), strict=False)]
        status = lab.status()["camera"]
    assert status["frames_dropped"] > 0
    assert (np.diff(indices) > 1).any()
    assert status["frames_rendered"] >= 4


def test_the_lab_file_holds_what_a_user_knows_and_no_truths():
    with running_lab(camera=False) as (lab, _link):
        described = lab.describe()
        truths = lab.truths
    assert set(described) == {
        "port",
        "camera",
        "time_scale",
        "robot_led_position_mm",
        "camera_height_mm",
        "arena",
        "roster",
        "robot_tag_size_mm",
        "robot_tag_height_mm",
        "listener",
        "hardware",
    }
    assert described["time_scale"] == 20.0 and described["camera"] is None
    assert described["listener"] is None and described["hardware"] is False
    assert described["roster"] == [{"tag": u, "uid": u} for u in range(1, 9)]
    text = repr(described)
    for secret in ("truth", "gain", "weak", "battery", "offset"):
        assert secret not in text
    assert truths is not None and truths.robots == 8


def test_close_is_idempotent_and_the_port_vanishes():
    lab = VirtualLab(LiveLabConfig(robots=2, camera=True, camera_fps=5.0, time_scale=5.0))
    port = lab.port
    lab.close()
    lab.close()
    assert lab.closed
    with pytest.raises(Exception, match="cannot open"):
        OHCLink(port)


def test_placement_is_random_from_the_seed_or_explicit():
    with running_lab(robots=3) as (lab, _link):
        first = lab.poses()[1:]
    with running_lab(robots=3) as (lab, _link):
        again = lab.poses()[1:]
    with running_lab(robots=3, seed=9) as (lab, _link):
        other = lab.poses()[1:]
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.array_equal(first[0], other[0])
    explicit = ((0.0, 0.0, 0.5), (100.0, 0.0, 1.0), (0.0, -200.0, -1.0))
    with running_lab(robots=3, poses=explicit) as (lab, _link):
        assert np.array_equal(np.column_stack(lab.poses()[1:]), np.array(explicit))
    with pytest.raises(SimError, match="explicit poses: robot bodies overlap"):
        VirtualLab(LiveLabConfig(robots=2, camera=False, poses=((0, 0, 0), (10, 0, 0))))


def test_bad_options_name_the_option():
    with pytest.raises(ValueError, match="uids: robots are tagged with their uids"):
        LiveLabConfig(robots=2, uids=(1, 600))
    with pytest.raises(ValueError, match="poses: 1 given for 2 robots"):
        LiveLabConfig(robots=2, poses=((0.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="time_scale"):
        LiveLabConfig(time_scale=0)


@pytest.mark.parametrize("truths", [True, False], ids=["physical", "plain world"])
def test_an_injected_fault_stops_or_slows_that_robot_and_no_other(truths):
    faults = {3: 0.0, 5: 0.5}  # dead motors, half speed
    drives = {}
    for label, injected in (("sound", {}), ("faulty", faults)):
        with running_lab(world=SPREAD_OUT, truths=truths, faults=injected) as (lab, link):
            table = lab.truths.motor_table if truths else lab.live.world.profiles[0]
            straight = common_value(SimpleNamespace(motor_table=table))
            link.broadcast(calib_straight(straight, straight).to_message(), 0.3)
            start = lab.poses()
            lab.clock.sleep(2.0)
            drives[label] = moved(start, lab.poses())
    sound, faulty = drives["sound"], drives["faulty"]
    assert sound.min() > 3.0, sound
    assert faulty[2] < 0.1  # uid 3 (row 2) never moves
    assert faulty[4] == pytest.approx(0.5 * sound[4], rel=0.15)  # uid 5 at half speed
    others = [row for row in range(8) if row not in (2, 4)]
    assert np.allclose(faulty[others], sound[others], rtol=0.1)


def test_faults_name_robots_the_lab_has_and_a_share_it_can_take():
    with pytest.raises(ValueError, match=r"faults: no robot has uid\(s\) \[9\]"):
        LiveLabConfig(robots=8, faults={9: 0.0})
    with pytest.raises(ValueError, match="faults: each share must be 0..2"):
        LiveLabConfig(robots=8, faults={1: -0.5})


FIRST_RUN = """
import json, sys, time
from pathlib import Path
from ohc_protocol.link import OHCLink
from ohc_protocol.messages import Message, MessageType, boot_size_message
from ohc_protocol.packets import PAGE_SIZE, BootPage, ForwardMsg
from sim_backend.programs import load_registry
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

with VirtualLab(LiveLabConfig(robots=3, ir_loss=0.0, serve_camera=False)) as lab:
    ready = sorted(path.name for path in Path(sys.argv[1]).rglob("*.nbi"))
    with lab.lock:
        lab.live.install(load_registry().get("pvm").program.image)
    frames = lab.frames(timeout_s=30.0)
    next(frames)
    with OHCLink(lab.port) as link:
        link.send_once(Message.command(MessageType.RUN))
        sent = last = time.monotonic()
        gaps = []
        for _ in frames:
            now = time.monotonic()
            gaps.append(now - last)
            last = now
            if now - sent > 3.0:
                break
    status = lab.status()
print(json.dumps({"ready": ready, "gap_s": max(gaps), "states": status["states"],
                  "programs": status["programs"]}))
"""


@pytest.mark.slow
def test_on_a_fresh_machine_the_lab_compiles_before_it_is_ready_and_run_does_not_freeze(
    tmp_path,
):
    """With an empty kernel cache, a program's kernels used to compile at the first RUN: the
    lab froze for seconds and the camera sent nothing. They are compiled before the lab is
    ready now, so frames keep coming at the camera's rate after RUN."""
    cache = tmp_path / "kernels"
    env = {key: value for key, value in os.environ.items() if key != SET_BY_US}
    env |= {"NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(Path(__file__).parents[3])}
    done = subprocess.run(
        [sys.executable, "-c", FIRST_RUN, str(cache)],
        capture_output=True,
        text=True,
        env=env,
        timeout=400,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    for kernel in ("pvm.pvm_kernel-", "cohorts._step_members-"):  # the controller's, the lab's
        assert any(name.startswith(kernel) for name in result["ready"]), result["ready"]
    assert result["states"] == {"RUNNING": 3} and result["programs"] == {"pvm": 3}
    assert result["gap_s"] < 1.5, result  # 0.1 s between frames; 8 s at a first RUN before
