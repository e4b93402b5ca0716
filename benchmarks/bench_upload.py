"""Upload figures: passes and wall time to program 30 virtual robots with a full image.

For each IR loss (0%, 5%, 20% per robot and message) the station uploads a 220-page
(28,160-byte) Intel-HEX image through the virtual OHC's pty at the OHC's pacing, until every
robot runs the new program or a cap on passes is reached, and compares the wall time with the
floor the pacing sets: (pages + size packet) x 130 ms per pass. A page is written only if all
its 22 IR parts arrive in one pass, so at loss q a robot gets a page with probability
(1 - q)^22 per pass; the model's expected number of passes is printed next to the measured one.

Prints a table, then one JSON line per case. ``--quick`` runs a small image as a smoke test.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from intelhex import IntelHex

from ohc_protocol.link import OHCLink
from ohc_protocol.program import load_hex
from ohc_protocol.upload import HARDWARE_MIN_GAP_S, UploadConfig, pass_floor_s, upload
from sim_backend.virtual_lab.ohc import VirtualOHC

PARTS_PER_PAGE = 22
LOSSES = (0.0, 0.05, 0.20)
BOOTLOAD_S = 1.0


def expected_passes(page_instances: int, loss: float) -> float:
    """Expected passes until each of ``page_instances`` robot-pages got all 22 parts in one pass.

    E[max of N geometric(p)] = sum_k (1 - (1 - (1-p)^k)^N), p = (1 - loss)^22.
    """
    p = (1.0 - loss) ** PARTS_PER_PAGE
    if p >= 1.0:
        return 1.0
    k = np.arange(0, 200_000, dtype=float)
    missed = np.exp(k * np.log1p(-p))  # (1-p)^k
    with np.errstate(divide="ignore"):  # k = 0: log(0) = -inf, the term is exactly 1
        terms = 1.0 - np.exp(page_instances * np.log1p(-missed))
    return float(terms.sum())


def write_image(path: Path, size: int) -> Path:
    """A deterministic Intel-HEX program of ``size`` bytes from address 0."""
    data = np.random.default_rng(2012).integers(0, 256, size=size, dtype=np.uint8).tobytes()
    hexfile = IntelHex()
    hexfile.frombytes(data, offset=0)
    hexfile.write_hex_file(str(path))
    return path


def run_case(program, robots: int, loss: float, max_passes: int, gap_s: float) -> dict:
    """Upload until all robots are programmed or ``max_passes``; the figures of the case."""
    with VirtualOHC(robots=robots, ir_loss=loss, seed=7) as lab:

        def all_programmed() -> bool:
            return lab.status()["upload"]["completed"] == robots

        with OHCLink(lab.port) as link:
            started = time.monotonic()
            report = upload(
                link,
                program,
                UploadConfig(packet_gap_s=gap_s, passes=max_passes, bootload_s=BOOTLOAD_S),
                cancel=all_programmed,
            )
            wall_s = time.monotonic() - started
        status = lab.status()
        image = program.padded()
        exact = sum(robot.flash[: len(image)] == image for robot in lab.robots)
        written = status["upload"]["pages_written"]
    finished = report.ended_by == "cancel"
    passes = report.packets_sent / (program.page_count + 1)
    floor = pass_floor_s(program.page_count, gap_s)
    floor_s = BOOTLOAD_S + passes * floor
    return {
        "case": f"{robots} robots, {program.page_count} pages, {loss:.0%} IR loss",
        "robots": robots,
        "pages": program.page_count,
        "ir_loss": loss,
        "finished": finished,
        "pass_cap": max_passes,
        "passes": round(passes, 2),
        "wall_s": round(wall_s, 2),
        "floor_s_per_pass": round(floor, 2),
        "floor_s": round(floor_s, 2),
        "wall_over_floor": round(wall_s / floor_s, 3),
        "robots_programmed": status["upload"]["completed"],
        "robots_exact_image": int(exact),
        "pages_written_fraction": round(written / (robots * program.page_count), 4),
        "bytes_lost_on_serial": status["ohc"]["bytes_lost"],
        "model_pages_fraction": round(1.0 - (1.0 - (1.0 - loss) ** PARTS_PER_PAGE) ** passes, 4),
        "model_expected_passes": round(expected_passes(robots * program.page_count, loss), 1),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small image, 2 passes: a smoke run")
    parser.add_argument("--robots", type=int, default=30)
    parser.add_argument(
        "--max-passes",
        type=int,
        help="cap on passes per lossy case (default 4, 2 with --quick); 0% loss runs to the end",
    )
    args = parser.parse_args(argv)
    size = 8 * 128 if args.quick else 220 * 128
    cap = args.max_passes or (2 if args.quick else 4)
    with tempfile.TemporaryDirectory() as folder:
        program = load_hex(write_image(Path(folder) / "full.hex", size))
    print(
        f"upload of {program.page_count} pages to {args.robots} virtual robots at "
        f"{HARDWARE_MIN_GAP_S * 1000:.0f} ms pacing; floor "
        f"{pass_floor_s(program.page_count):.1f} s per pass (pages x 130 ms: "
        f"{program.page_count * HARDWARE_MIN_GAP_S:.1f} s)",
        file=sys.stderr,
    )
    results = []
    for loss in LOSSES:
        passes = 3 if loss == 0.0 else cap
        result = run_case(program, args.robots, loss, passes, HARDWARE_MIN_GAP_S)
        results.append(result)
        state = "done" if result["finished"] else f"NOT finished within {passes} passes"
        print(
            f"{loss:5.0%} loss: {state}; {result['passes']} passes in {result['wall_s']} s "
            f"(floor {result['floor_s']} s), {result['robots_programmed']}/{args.robots} robots, "
            f"{result['pages_written_fraction']:.1%} of pages (model "
            f"{result['model_pages_fraction']:.1%}); model expects "
            f"{result['model_expected_passes']} passes in all",
            file=sys.stderr,
        )
    for result in results:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
