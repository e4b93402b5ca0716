"""``kilostation calibrate``: a group of calibration procedures, one subcommand each.

``arena`` makes the pixel -> millimetre calibration from a frame showing the corner tags;
``intrinsics`` fits the camera matrix and lens distortion from views of a ChArUco board.
the swarm's own procedures (``roster``, ``motors``, ``distance``, ``show``) live in
``calibrate_swarm``, whose ``register`` adds them to this group (``station.apps.cli`` calls
it). Further procedures register here as more subcommands: append a ``register_*`` function
to ``SUBCOMMANDS``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from station.apps.options import (
    DETECTOR_OPTIONS,
    add_detector_option,
    integer,
    non_negative_int,
    non_negative_mm,
    positive_int,
    positive_mm,
)
from station.errors import StationError
from vision_tracker.layout import TAG_FAMILY

# Model fields -> the option that sets them (for errors that name what the user typed).
HEIGHT_OPTIONS = {"camera_height_mm": "--camera-height-mm", "tag_height_mm": "--tag-height-mm"}
BOARD_OPTIONS = {
    "squares_x": "--squares",
    "squares_y": "--squares",
    "square_mm": "--square-mm",
    "marker_mm": "--marker-mm",
    "dictionary": "--dictionary",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` group and its subcommands."""
    parser = subparsers.add_parser(
        "calibrate",
        help="calibration procedures: arena mapping, camera intrinsics, ...",
        description="Calibration procedures; each is a subcommand with its own --help.",
    )
    group = parser.add_subparsers(
        dest="procedure", metavar="PROCEDURE", required=True, parser_class=type(parser)
    )
    for add in SUBCOMMANDS:
        add(group)


def register_arena(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate arena``."""
    parser = group.add_parser(
        "arena",
        help="pixels -> arena mm from a frame with the corner tags in view",
        description=(
            "Find the corner tags in one frame (camera, URL, video file, image or image "
            "folder), fit the pixel -> millimetre homography (RANSAC) and save it with its "
            "reprojection error. Give --tag-height-mm with --camera-height-mm or "
            "--intrinsics to correct robot tags for parallax."
        ),
    )
    parser.add_argument(
        "--camera", required=True, help="device index, URL, video file, image or folder"
    )
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        help="calibration file to write (JSON; replaced if it exists)",
    )
    parser.add_argument(
        "--layout",
        type=Path,
        default=None,
        help="corner tag layout TOML (default: the thesis arena)",
    )
    parser.add_argument(
        "--intrinsics", type=Path, default=None, help="camera intrinsics JSON, to undistort first"
    )
    parser.add_argument(
        "--camera-height-mm",
        type=positive_mm,
        default=None,
        help="camera height above the floor (above the tags)",
    )
    parser.add_argument(
        "--tag-height-mm",
        type=non_negative_mm,
        default=0.0,
        help="robot tags' height above the floor",
    )
    parser.add_argument(
        "--frame",
        type=non_negative_int,
        default=0,
        help="which frame of the source to use (default 0)",
    )
    parser.add_argument("--family", default=TAG_FAMILY, help="tag family of the corner tags")
    add_detector_option(parser)
    parser.set_defaults(handler=run_arena)


def register_intrinsics(group: argparse._SubParsersAction) -> None:
    """Add ``calibrate intrinsics``."""
    parser = group.add_parser(
        "intrinsics",
        help="camera matrix and lens distortion from views of a ChArUco board",
        description=(
            "Find a ChArUco board in every frame of the source (an image folder, a video "
            "file or a camera with --max-frames) and fit the camera matrix and distortion; "
            "pass the file to `calibrate arena --intrinsics`."
        ),
    )
    parser.add_argument(
        "--camera", required=True, help="image folder, video file, device index or URL"
    )
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        help="intrinsics file to write (JSON; replaced if it exists)",
    )
    parser.add_argument(
        "--squares", type=squares, default="7x5", help="squares across x down (default 7x5)"
    )
    parser.add_argument(
        "--square-mm", type=positive_mm, default=80.0, help="side of a chessboard square"
    )
    parser.add_argument(
        "--marker-mm", type=positive_mm, default=60.0, help="side of a marker in a square"
    )
    parser.add_argument(
        "--dictionary", default="DICT_5X5_100", help="marker dictionary of the board"
    )
    parser.add_argument(
        "--max-frames", type=positive_int, default=None, help="use at most this many frames"
    )
    parser.set_defaults(handler=run_intrinsics)


SQUARES_PER_SIDE = integer(3, 1000, what="a count of squares")


def squares(text: str) -> tuple[int, int]:
    """An argparse ``type=``: squares across and down as ``AxB`` (each 3..1000)."""
    across, sep, down = text.lower().partition("x")
    try:
        if not sep:
            raise argparse.ArgumentTypeError
        return SQUARES_PER_SIDE(across), SQUARES_PER_SIDE(down)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"must look like 7x5 (squares across x down, each 3..1000), got {text!r}"
        ) from None


SUBCOMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    register_arena,
    register_intrinsics,
]


def run_arena(args: argparse.Namespace) -> int:
    """Calibrate the arena from one frame and write the calibration file."""
    from station.apps.options import build_model
    from station.backend.camera import arena_from_image
    from station.outputs import prepare_output_file
    from vision_tracker.arena import ArenaLayout, CameraHeights, load_intrinsics, load_layout
    from vision_tracker.sources import open_source
    from vision_tracker.tag_detector import DetectorConfig

    heights = {"camera_height_mm": args.camera_height_mm, "tag_height_mm": args.tag_height_mm}
    build_model(CameraHeights, heights, options=HEIGHT_OPTIONS)
    chosen = {"family": args.family, "detector": args.detector}
    detector = build_model(DetectorConfig, chosen, options=DETECTOR_OPTIONS)
    layout = load_layout(args.layout) if args.layout else ArenaLayout()
    intrinsics = load_intrinsics(args.intrinsics) if args.intrinsics else None
    prepare_output_file(args.out, "--out")
    with open_source(args.camera) as source:
        frame = next((f for f in source if f.index >= args.frame), None)
    if frame is None:
        raise StationError(f"{args.camera} has no frame {args.frame}")
    calibration = arena_from_image(
        frame.image,
        layout=layout,
        intrinsics=intrinsics,
        camera_height_mm=args.camera_height_mm,
        tag_height_mm=args.tag_height_mm,
        detector=detector,
    )
    calibration.save(args.out)
    print(
        f"arena calibration from corner tags {list(calibration.corner_tags_used)}: reprojection "
        f"error {calibration.reprojection_error_mm:.2f} mm ({calibration.reprojection_error_px:.2f}"
        f" px); wrote {args.out}",
        file=sys.stderr,
    )
    return 0


def run_intrinsics(args: argparse.Namespace) -> int:
    """Fit intrinsics from the board views of a source and write them as JSON; a first
    Ctrl-C ends the views, fits those taken and exits 130."""
    import itertools

    from station.apps.options import build_model
    from station.apps.progress import interrupted, long_work
    from station.outputs import prepare_output_file
    from vision_tracker.intrinsics import CharucoBoardSpec, calibrate_intrinsics
    from vision_tracker.sources import open_source

    board = dict(
        squares_x=args.squares[0],
        squares_y=args.squares[1],
        square_mm=args.square_mm,
        marker_mm=args.marker_mm,
        dictionary=args.dictionary,
    )
    spec = build_model(CharucoBoardSpec, board, options=BOARD_OPTIONS)
    prepare_output_file(args.out, "--out")
    with (
        open_source(args.camera) as source,
        long_work(
            "board views",
            total=args.max_frames,
            unit="view",
            stopping="fitting the board views taken so far",
            shown=True,
        ) as work,
    ):
        taken = 0

        def views():  # the first Ctrl-C ends them after the view in hand: the fit takes those
            nonlocal taken
            for frame in itertools.islice(source, args.max_frames):
                yield frame.image
                taken += 1
                if work.stop.requested:
                    return

        intrinsics = calibrate_intrinsics(views(), spec, progress=work.update)
    args.out.write_text(intrinsics.model_dump_json(indent=2) + "\n")
    k = intrinsics.camera_matrix
    print(
        f"intrinsics: focal {k[0][0]:.1f} x {k[1][1]:.1f} px, centre ({k[0][2]:.1f}, {k[1][2]:.1f}),"
        f" k1 {intrinsics.dist_coeffs[0]:+.4f}, rms {intrinsics.rms_px:.3f} px; wrote {args.out}",
        file=sys.stderr,
    )
    if work.stop.requested:
        return interrupted("calibrate intrinsics", f"fitted from the {taken} views taken")
    return 0
