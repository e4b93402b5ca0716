"""Film a scripted scene with the virtual camera: PNG frames, an empty arena frame and a roster.

A rehearsal kit for the tracking commands with no camera at hand::

    python -m sim_backend.virtual_lab.film --out lab --robots 10 --frames 60

writes ``lab/empty.png`` (the corner tags alone, for ``kilostation calibrate arena``),
``lab/frames/0000.png ...`` (robots driving in arcs at 10 mm/s, 30 frames/s),
``lab/roster.toml`` (tag i on robot uid 100 + i) and ``lab/truth.csv`` (the true poses).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from sim_backend.virtual_lab.camera import CameraModel, Imaging, RobotPoses, VirtualCamera

FPS = 30.0
SPEED_MM_S = 10.0
TURN_RAD_S = 0.3


def scripted_states(robots: int, frames: int, seed: int) -> list[tuple[float, RobotPoses]]:
    """Robots spread over the arena driving arcs (10 mm/s, 0.3 rad/s), one state per frame."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.linspace(-440, 440, 10), np.linspace(-320, 320, 10))
    cells = np.column_stack([gx.ravel(), gy.ravel()])[rng.permutation(100)[:robots]]
    x0, y0 = (cells + rng.uniform(-10, 10, cells.shape)).T
    theta0 = rng.uniform(-np.pi, np.pi, robots)
    radius = SPEED_MM_S / TURN_RAD_S
    states = []
    for k in range(frames):
        t = k / FPS
        theta = theta0 + TURN_RAD_S * t
        x = x0 + radius * (np.sin(theta) - np.sin(theta0))
        y = y0 - radius * (np.cos(theta) - np.cos(theta0))
        states.append((t, RobotPoses(x, y, theta, np.arange(robots))))
    return states


def truth_table(states: list[tuple[float, RobotPoses]]) -> pd.DataFrame:
    """The true poses, one row per frame and robot: t_s, uid (tag + 100), x_mm, y_mm, theta_rad."""
    return pd.DataFrame(
        {
            "t_s": np.repeat([t for t, _ in states], [len(s.tag_ids) for _, s in states]),
            "uid": np.concatenate([100 + np.asarray(s.tag_ids) for _, s in states]),
            "x_mm": np.concatenate([s.x_mm for _, s in states]),
            "y_mm": np.concatenate([s.y_mm for _, s in states]),
            "theta_rad": np.concatenate([s.theta_rad for _, s in states]),
        }
    )


def film(out: Path, robots: int, frames: int, seed: int, noise: float) -> None:
    """Render the scene and write the frames, the empty frame, the roster and the truth."""
    if not 1 <= robots <= 100:
        raise SystemExit(f"--robots must be 1 to 100, not {robots}")
    camera = VirtualCamera(CameraModel(), imaging=Imaging(noise_sigma=noise), seed=seed)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    empty = RobotPoses(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
    cv2.imwrite(str(out / "empty.png"), camera.render(empty))
    states = scripted_states(robots, frames, seed)
    for k, frame in enumerate(camera.frames(states)):
        cv2.imwrite(str(out / "frames" / f"{k:04d}.png"), frame.image)
    truth_table(states).to_csv(out / "truth.csv", index=False)
    roster = "".join(f"[[robot]]\ntag = {i}\nuid = {100 + i}\n\n" for i in range(robots))
    (out / "roster.toml").write_text(roster)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder to write")
    parser.add_argument("--robots", type=int, default=10, help="robots in the scene (1-100)")
    parser.add_argument("--frames", type=int, default=60, help="frames to render (30 per second)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the layout and the noise")
    parser.add_argument("--noise", type=float, default=3.0, help="sensor noise (grey levels)")
    args = parser.parse_args()
    film(args.out, args.robots, args.frames, args.seed, args.noise)
    print(f"wrote {args.frames} frames of {args.robots} robots to {args.out}")


if __name__ == "__main__":
    main()
