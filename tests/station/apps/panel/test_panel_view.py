"""The camera view a tab draws: the frame as JPEG, every robot in its pixels, trails, states."""

from __future__ import annotations

import json
import struct

import cv2
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from station.apps.panel.view import HEADING_MM, ViewMaker, led_colour
from station.backend import CameraView, Observation, PoseBatch
from vision_tracker.arena import ArenaCalibration, ArenaLayout
from vision_tracker.tracker import LOST, SEEN

# 1 px per mm, image y down: x_px = x_mm + 960, y_px = 540 - y_mm
CALIBRATION = ArenaCalibration(
    image_size=(1920, 1080),
    homography=((1.0, 0.0, -960.0), (0.0, -1.0, 540.0), (0.0, 0.0, 1.0)),
    layout=ArenaLayout(),
    reprojection_error_mm=0.0,
    reprojection_error_px=0.0,
    corner_tags_used=(583, 584, 585, 586),
)


def unpack(data: bytes) -> tuple[dict, np.ndarray]:
    length = struct.unpack(">I", data[:4])[0]
    header = json.loads(data[4 : 4 + length])
    image = cv2.imdecode(np.frombuffer(data[4 + length :], np.uint8), cv2.IMREAD_GRAYSCALE)
    return header, image


def batch(t_s: float, x, y, theta, state=None, cls=PoseBatch, **extra) -> PoseBatch:
    n = len(x)
    return cls(
        t_s=t_s,
        tick=int(t_s * 31),
        uid=np.arange(1, n + 1),
        x_mm=np.asarray(x, float),
        y_mm=np.asarray(y, float),
        theta_rad=np.asarray(theta, float),
        state=np.asarray(state if state is not None else [SEEN] * n, np.int8),
        **extra,
    )


def view(poses: PoseBatch) -> CameraView:
    image = np.full((1080, 1920), 90, np.uint8)
    cv2.circle(image, (960, 540), 100, 250, -1)
    return CameraView(image, poses.t_s, poses, CALIBRATION)


def test_the_frame_is_halved_and_every_robot_is_placed_and_headed_in_its_pixels():
    poses = batch(1.0, [0.0, 200.0, np.nan], [0.0, -100.0, np.nan], [0.0, np.pi / 2, 0.0])
    poses = batch(1.0, poses.x_mm, poses.y_mm, poses.theta_rad, [SEEN, SEEN, LOST])
    header, image = unpack(ViewMaker().make(view(poses)))
    assert image.shape == (540, 960) and (header["width"], header["height"]) == (960, 540)
    assert abs(int(image[270, 480]) - 250) < 10 and abs(int(image[10, 10]) - 90) < 10
    first, second, lost = header["robots"]
    assert first["px"] == [480.0, 270.0] and first["head"] == [480.0 + HEADING_MM / 2, 270.0]
    assert second["px"] == [580.0, 320.0] and second["head"] == [580.0, 320.0 - HEADING_MM / 2]
    assert (first["state"], second["deg"], second["mm"]) == ("seen", 90.0, [200.0, -100.0])
    assert lost["px"] is None and lost["state"] == "lost" and lost["trail"] == []
    assert first["program"] is None and first["led"] is None  # a camera knows neither


def test_trails_keep_the_last_lab_seconds_asked_for():
    maker = ViewMaker(trail_s=2.0)
    for k in range(8):  # a robot moving 10 mm right every half second
        header, _ = unpack(maker.make(view(batch(0.5 * k, [10.0 * k], [0.0], [0.0]))))
    trail = header["robots"][0]["trail"]
    assert trail == [[480.0 + 5.0 * k, 270.0] for k in range(3, 8)]  # t = 1.5 .. 3.5 s


def test_another_swarm_starts_the_trails_afresh():
    maker = ViewMaker()
    maker.make(view(batch(0.0, [0.0, 10.0], [0.0, 0.0], [0.0, 0.0])))
    header, _ = unpack(maker.make(view(batch(1.0, [50.0], [0.0], [0.0]))))
    assert header["robots"][0]["trail"] == [[505.0, 270.0]]


def test_a_simulator_names_each_program_state_and_shows_each_led():
    poses = batch(
        2.0,
        [0.0, 1.0],
        [0.0, 1.0],
        [0.0, 0.0],
        cls=Observation,
        program_state=np.array([1, 7]),
        program_states=("walk", "search"),
        led=np.array([0b000011, 0b110000]),
    )
    header, _ = unpack(ViewMaker().make(view(poses)))
    robots = header["robots"]
    assert [r["program"] for r in robots] == ["search", "7"]  # a code without a name: its number
    assert [r["led"] for r in robots] == ["#ff0000", "#0000ff"]


@given(st.integers(0, 3), st.integers(0, 3), st.integers(0, 3))
def test_led_colours_follow_kilolibs_rgb_code(r, g, b):
    colour = led_colour(r | g << 2 | b << 4)
    channels = [int(colour[i : i + 2], 16) for i in (1, 3, 5)]
    assert channels == [round(v * 255 / 3) for v in (r, g, b)]
