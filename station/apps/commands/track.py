"""``kilostation track``: follow every robot's tag from a camera, stream or file; write poses and a recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station.apps.options import (
    DETECTOR_OPTIONS,
    add_detector_option,
    non_negative_int,
    positive_float,
    positive_int,
    positive_seconds,
)
from station.apps.progress import interrupted, long_work
from vision_tracker.layout import TAG_FAMILY

# Tracker fields -> the option that sets them (for errors that name what the user typed).
TRACKER_OPTIONS = {"max_speed_mm_s": "--max-speed-mm-s", "lost_after_s": "--lost-after-s"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``track`` subcommand."""
    parser = subparsers.add_parser(
        "track",
        help="track the swarm's AprilTags from an overhead camera or a recorded file",
        description=(
            "Track every robot of the roster from a camera (device index), a stream URL, a "
            "video file or a folder of images; write DIR/trajectory.parquet (run, t_s, tick, "
            "uid, x_mm, y_mm, theta_rad, state) and DIR/tracking.rrd (camera image, "
            "detections, poses, trails); DIR is made if missing and those two files are "
            "replaced. Ctrl-C stops and keeps what was tracked."
        ),
    )
    parser.add_argument(
        "--camera", required=True, help="device index (0), URL, video file or image folder"
    )
    parser.add_argument(
        "--calibration",
        required=True,
        type=Path,
        help="arena calibration file (from `calibrate arena`)",
    )
    parser.add_argument(
        "--roster", required=True, type=Path, help="roster TOML: tag id -> kilo uid, heading offset"
    )
    parser.add_argument("--out", required=True, type=Path, help="output folder DIR")
    parser.add_argument(
        "--run",
        type=non_negative_int,
        default=0,
        help="run number written to every row (default 0)",
    )
    parser.add_argument("--family", default=TAG_FAMILY, help="tag family of the robots' tags")
    add_detector_option(parser)
    parser.add_argument(
        "--fps",
        type=positive_float,
        default=None,
        help="frame rate of an image folder or a file without one",
    )
    parser.add_argument(
        "--max-frames", type=positive_int, default=None, help="stop after this many frames"
    )
    parser.add_argument(
        "--image-every",
        type=non_negative_int,
        default=1,
        help="log the camera image every N frames (0: never)",
    )
    parser.add_argument(
        "--full-scan-every",
        type=positive_int,
        default=15,
        help="search the whole frame every N frames",
    )
    parser.add_argument(
        "--max-speed-mm-s",
        type=positive_float,
        default=40.0,
        help="fastest a robot can move (jump rejection)",
    )
    parser.add_argument(
        "--lost-after-s",
        type=positive_seconds,
        default=2.0,
        help="mark a robot lost after this long unseen",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Track until the source ends, Ctrl-C, or --max-frames; always write what was tracked."""
    from station.apps.options import build_model
    from station.outputs import prepare_output_dir
    from station.procedures.recording import Trails
    from station.procedures.trials.trajectory import write_tracked_table
    from vision_tracker.arena import ArenaCalibration
    from vision_tracker.pipeline import TrackingPipeline, TrajectoryTable
    from vision_tracker.roster import Roster
    from vision_tracker.sources import open_source
    from vision_tracker.tag_detector import DetectorConfig
    from vision_tracker.tracker import TrackerConfig

    calibration = ArenaCalibration.load(args.calibration)
    roster = Roster.load(args.roster)
    limits = {"max_speed_mm_s": args.max_speed_mm_s, "lost_after_s": args.lost_after_s}
    config = build_model(TrackerConfig, limits, options=TRACKER_OPTIONS)
    chosen = {"family": args.family, "detector": args.detector}
    detector = build_model(DetectorConfig, chosen, options=DETECTOR_OPTIONS)
    pipeline = TrackingPipeline(
        calibration, roster, detector, tracker=config, full_scan_every=args.full_scan_every
    )
    table = TrajectoryTable(run=args.run)
    trails = Trails(roster.uids)
    parquet_path, rrd_path = args.out / "trajectory.parquet", args.out / "tracking.rrd"
    with open_source(args.camera, fps=args.fps) as source:
        prepare_output_dir(args.out, "--out")
        try:
            stopped = _track(args, source, pipeline, table, trails, rrd_path, len(roster))
        finally:  # an error or a second Ctrl-C mid-run still leaves every tracked frame on disk
            write_tracked_table(table.to_frame(), parquet_path)  # as trials write theirs
            _report(pipeline, len(table), parquet_path, rrd_path)
    if stopped:
        return interrupted("track", "kept the frames tracked so far")
    return 0


def _track(args, source, pipeline, table, trails, rrd_path, robots: int) -> bool:
    """Track every frame of the source into the table and the recording, with a progress bar;
    True if a first Ctrl-C ended it (after the frame in hand)."""
    from station.procedures.recording import log_tracked_frame, open_recording, tracking_blueprint

    blueprint = tracking_blueprint()
    with (
        long_work(
            "tracking",
            total=args.max_frames,
            unit="frame",
            stopping="keeping the frames tracked so far",
            shown=True,
        ) as work,
        open_recording(rrd_path, recording_id=f"track-{args.run}", blueprint=blueprint) as stream,
    ):
        for index, tracked in enumerate(pipeline.run(source, max_frames=args.max_frames)):
            table.add(tracked.poses, tracked.leds)
            log_image = args.image_every > 0 and index % args.image_every == 0
            log_tracked_frame(stream, tracked, trails, log_image=log_image)
            for event in tracked.events:
                work.write(f"kilostation track: warning: {event.message}")
            work.bar.set_postfix(seen=int((tracked.poses.state == 1).sum()), of=robots)
            work.update(1)
            if work.stop.requested:
                return True
    return False


def _report(pipeline, rows: int, parquet_path: Path, rrd_path: Path) -> None:
    """Say what was written, and how many detections were rejected as jumps."""
    if pipeline.rejected_jumps:
        total = sum(pipeline.rejected_jumps.values())
        robots = ", ".join(str(uid) for uid in sorted(pipeline.rejected_jumps))
        print(
            f"kilostation track: warning: {total} detections rejected as jumps (robots {robots})",
            file=sys.stderr,
        )
    print(f"wrote {rows} rows to {parquet_path} and the recording {rrd_path}", file=sys.stderr)
