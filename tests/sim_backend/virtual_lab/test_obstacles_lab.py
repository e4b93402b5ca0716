"""A live virtual lab with an obstacle: its camera films it, its robots keep off it, its lab
file names it."""

import cv2
import numpy as np

from sim_backend.virtual_lab.camera import VirtualCamera
from sim_backend.virtual_lab.lab import LiveLabConfig, VirtualLab

WALL = (-300.0, -250.0, -260.0, 250.0)  # 40 x 500 mm, left of the centre


def test_the_lab_films_its_obstacle_and_keeps_the_robots_off_it():
    config = LiveLabConfig(
        robots=6,
        time_scale=20.0,
        ir_loss=0.0,
        serve_camera=False,
        world={"motion": {"preset": "kilobot"}, "arena": {"obstacles": [WALL]}},
    )
    with VirtualLab(config) as lab:
        frame = next(iter(lab.frames(timeout_s=60.0)))  # a loaded machine renders slowly
        _, x, y, _ = lab.poses()
        labfile = lab.lab_file()
    grey = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
    level = lab.scene.obstacle_level
    mask = (np.abs(grey.astype(int) - level) < 25).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    found = cv2.boundingRect(max(contours, key=cv2.contourArea))
    # where the camera model puts the wall's corners in the frame
    camera = VirtualCamera(config.camera_model, scene=lab.scene)
    x0, y0, x1, y1 = WALL
    corners = camera.project(np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]]))
    expected = cv2.boundingRect(np.round(corners).astype(np.int32))
    assert np.allclose(found, expected, atol=3), (found, expected)
    assert expected[3] > 5 * expected[2]  # a tall thin wall, as drawn
    # the robots are placed off it and the lab file tells a user where it is
    near_x = (x > x0 - 16.5) & (x < x1 + 16.5)
    near_y = (y > y0 - 16.5) & (y < y1 + 16.5)
    assert not (near_x & near_y).any()
    assert labfile.arena.obstacles == (WALL,)
