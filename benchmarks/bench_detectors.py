"""Tag detectors on the hard frames: recall, wrong ids, corner error and speed, per case.

Frames come from ``sim_backend.virtual_lab.hard_frames`` (1920 x 1080, 30 robots, every
tag's true corners known); each detector searches whole frames for the robots' tags, as a
full scan of the tracker does (``auto`` is told which tags to expect). For each case and
detector the script prints one JSON line::

    {"bench": "detector", "case", "detector", "recall", "wrong_ids", "corner_rms_px", "fps"}

recall: robot tags found / robot tags in the frames; wrong_ids: detections whose id is not
the tag at that place; corner_rms_px: RMS distance of the found robot tags' corners from
the truth; fps: whole frames searched per second, each frame's fastest of ``--repeats``
searches (the machine may be shared; rendering is not timed).
``--refinements`` also prints, per detector and case, every corner refinement it can use
(lines with a "refinement" key), which is how the default was chosen.
Goals: on every case auto's recall at least AprilTag 3's, no wrong id ever, corner RMS at
most 0.5 px on the standard case.

    python benchmarks/bench_detectors.py [--quick] [--frames N] [--cases a,b] [--refinements]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sim_backend.virtual_lab.hard_frames import CASES, HardFrame, hard_frames
from vision_tracker.tag_detector import DETECTORS, DetectorConfig, TagDetector

REFINEMENTS = {
    "aruco": ("edges", "none", "subpix", "contour", "apriltag"),
    "apriltag3": ("edges", "none"),  # none: AprilTag 3's own corners
    "auto": ("edges", "none"),
}


def measure(frames: list[HardFrame], config: DetectorConfig, repeats: int = 3) -> dict:
    """Recall, wrong ids, corner RMS (px) and frames/s of one detector on the frames."""
    detector = TagDetector(config)
    found = tags = wrong = 0
    squared, elapsed = [], 0.0
    for frame in frames:
        expected = frame.ids[frame.robot]
        times = []
        for _ in range(repeats):
            began = time.perf_counter()
            result = detector.detect(frame.image, expected=expected)
            times.append(time.perf_counter() - began)
        elapsed += min(times)
        score = frame.score(result.ids, result.corners)
        found, tags, wrong = found + score.found, tags + score.tags, wrong + score.wrong_ids
        squared.append(score.corner_sq_errors)
    errors = np.concatenate(squared)
    return {
        "recall": round(found / tags, 4),
        "wrong_ids": wrong,
        "corner_rms_px": round(float(np.sqrt(errors.mean())), 4) if len(errors) else None,
        "fps": round(len(frames) / elapsed, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: one frame a case")
    parser.add_argument("--frames", type=int, default=None, help="frames per case (default 3)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3, help="searches timed per frame")
    parser.add_argument(
        "--refinements", action="store_true", help="also compare every corner refinement"
    )
    args = parser.parse_args()
    count = args.frames or (1 if args.quick else 3)
    if args.quick:
        args.repeats = 1
    for case in args.cases.split(","):
        frames = hard_frames(case, frames=count, seed=args.seed)
        for detector in DETECTORS:
            config = DetectorConfig(detector=detector)
            line = {"bench": "detector", "case": case, "detector": detector}
            result = measure(frames, config, args.repeats)
            print(json.dumps(line | result | {"frames": count}), flush=True)
            if not args.refinements:
                continue
            for refinement in REFINEMENTS[detector]:
                config = DetectorConfig(detector=detector, corner_refinement=refinement)
                row = line | {"refinement": refinement} | measure(frames, config, 1)
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
