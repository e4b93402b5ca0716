"""``match.rrd``: the real run and the median simulated run in one Rerun recording.

Entities (arena millimetres drawn at (x, -y) as station.procedures.recording's ``arena_view`` does;
timelines ``time`` (s from RUN) and ``tick`` as every station recording):
- ``/real/arena/robots``, ``/sim/arena/robots``: Points2D per time, labelled and coloured by uid
  (the same colour for a uid in both); ``.../headings``: Arrows2D; ``.../paths``: the whole
  paths, static; ``.../field``: the true field as the background image, static.
- ``/sim/arena/envelope``: per time, one circle per robot around the ensemble median with
  the envelope radius (LineStrips2D, the uid's colour).
- ``/divergence/distance_mm``: per time, each robot's distance to its ensemble median (one
  series per uid); ``/divergence/robots_inside``: the share of robots inside their envelope.
- ``/convergence/best/{real,sim_mean,sim_p10,sim_p90}`` and ``/convergence/mean/...``.
The blueprint shows the real and simulated arenas side by side with an overlay of both,
over the divergence and convergence plots. Everything is sent column-wise (one call per
entity), at most ``MatchSettings.series_points`` times.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ohc_protocol.kilolib import TICKS_PER_SECOND
from sim_backend.world.config import BODY_DIAMETER_MM
from station.procedures.matching.align import thinned
from station.procedures.matching.arena import field_image
from station.procedures.matching.colours import uid_colours
from station.procedures.recording import (
    HEADING_LENGTH_MM,
    TICK_TIMELINE,
    TIME_TIMELINE,
    arena_view,
    open_recording,
)

if TYPE_CHECKING:
    from station.procedures.matching.compare import MatchResult

BODY_RADIUS_MM = BODY_DIAMETER_MM / 2
CIRCLE_VERTICES = 25
FIELD_MM_PER_PX = 4.0
REAL_ARENA, SIM_ARENA = "/real/arena", "/sim/arena"


def match_blueprint() -> rrb.Blueprint:
    """Real and simulated arenas side by side and overlaid, over divergence and convergence."""
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.Spatial2DView(origin=REAL_ARENA, name="real"),
                rrb.Spatial2DView(origin=SIM_ARENA, name="simulated (median run)"),
                rrb.Spatial2DView(
                    origin="/",
                    contents=[f"+ {REAL_ARENA}/**", f"+ {SIM_ARENA}/**", f"- {SIM_ARENA}/field"],
                    name="overlay",
                ),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/divergence", name="divergence"),
                rrb.TimeSeriesView(origin="/convergence", name="convergence"),
            ),
            row_shares=[3, 2],
        )
    )


def _time_columns(t_s: np.ndarray) -> list[rr.TimeColumn]:
    """Both timelines for the logged times."""
    return [
        rr.TimeColumn(TIME_TIMELINE, duration=t_s),
        rr.TimeColumn(TICK_TIMELINE, sequence=np.rint(t_s * TICKS_PER_SECOND).astype(np.int64)),
    ]


def _log_field(stream: rr.RecordingStream, root: str, result: MatchResult) -> None:
    """The true field as the arena's background image (static)."""
    width, height = result.context.arena_mm
    path = f"{root}/field"
    stream.log(
        path,
        rr.Transform3D(translation=[-width / 2, -height / 2, 0.0], scale=FIELD_MM_PER_PX),
        static=True,
    )
    stream.log(
        path, rr.Image(field_image(result.context, FIELD_MM_PER_PX), draw_order=-10.0), static=True
    )


def _known_strips(x: np.ndarray, y: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Each robot's known positions over time as one viewer strip, for robots with at least
    two, and their column indices; x and y are (samples, robots)."""
    known = ~(np.isnan(x) | np.isnan(y))
    counts = known.sum(axis=0)
    points = arena_view(x.T[known.T], y.T[known.T])
    pieces = np.split(points, np.cumsum(counts)[:-1])
    keep = np.flatnonzero(counts >= 2)
    return [pieces[k] for k in keep], keep


def _log_run(
    stream: rr.RecordingStream,
    root: str,
    t_s: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    uid: np.ndarray,
    draw_order: float,
) -> None:
    """One run's robots and headings at the times ``t_s`` ((samples, robots) arrays)."""
    colours = uid_colours(uid)
    known = ~np.isnan(x)
    counts = known.sum(axis=1)
    robot = np.broadcast_to(np.arange(len(uid)), known.shape)[known]
    positions = arena_view(x[known], y[known])
    headings = HEADING_LENGTH_MM * arena_view(np.cos(theta[known]), np.sin(theta[known]))
    labels = uid.astype(str)[robot]
    stream.send_columns(
        f"{root}/robots",
        indexes=_time_columns(t_s),
        columns=rr.Points2D.columns(
            positions=positions,
            radii=np.full(len(robot), BODY_RADIUS_MM, dtype=np.float32),
            colors=colours[robot],
            labels=labels,
            draw_order=np.full(len(robot), draw_order, dtype=np.float32),
        ).partition(counts),
    )
    stream.send_columns(
        f"{root}/headings",
        indexes=_time_columns(t_s),
        columns=rr.Arrows2D.columns(
            origins=positions, vectors=headings, colors=colours[robot]
        ).partition(counts),
    )


def _log_paths(stream: rr.RecordingStream, root: str, x, y, uid: np.ndarray) -> None:
    """Every robot's whole path (static), in its colour."""
    strips, columns = _known_strips(x, y)
    if strips:
        stream.log(
            f"{root}/paths",
            rr.LineStrips2D(
                strips, colors=uid_colours(uid[columns]), radii=1.0, labels=uid[columns].astype(str)
            ),
            static=True,
        )


def _log_envelope(stream: rr.RecordingStream, result: MatchResult, rows: np.ndarray) -> None:
    """One circle per robot and time: the ensemble median and the envelope radius."""
    series, uid = result.envelope.series, result.aligned.uid
    cx, cy, radius = series.median_x_mm[rows], series.median_y_mm[rows], series.radius_mm[rows]
    known = ~(np.isnan(cx) | np.isnan(radius))
    angle = np.linspace(0.0, 2 * np.pi, CIRCLE_VERTICES)
    px = cx[known][:, None] + radius[known][:, None] * np.cos(angle)
    py = cy[known][:, None] + radius[known][:, None] * np.sin(angle)
    circles = np.stack([px, -py], axis=-1)  # arena_view: y drawn down
    robot = np.broadcast_to(np.arange(len(uid)), known.shape)[known]
    stream.send_columns(
        f"{SIM_ARENA}/envelope",
        indexes=_time_columns(result.aligned.t_s[rows]),
        columns=rr.LineStrips2D.columns(
            strips=list(circles), colors=uid_colours(uid)[robot], radii=np.full(len(robot), 0.8)
        ).partition(known.sum(axis=1)),
    )


def _log_scalars(
    stream: rr.RecordingStream, path: str, t_s: np.ndarray, values: np.ndarray
) -> None:
    """A time series (samples,) or several at once (samples, series)."""
    values = np.asarray(values, dtype=float)
    width = 1 if values.ndim == 1 else values.shape[1]
    stream.send_columns(
        path,
        indexes=_time_columns(t_s),
        columns=rr.Scalars.columns(scalars=values.reshape(-1)).partition(np.full(len(t_s), width)),
    )


def _log_series(stream: rr.RecordingStream, result: MatchResult, rows: np.ndarray) -> None:
    """Divergence per robot and for the swarm, convergence real against the ensemble."""
    uid = result.aligned.uid
    t = result.aligned.t_s[rows]
    stream.log(
        "/divergence/distance_mm",
        rr.SeriesLines(names=[f"uid {int(u)}" for u in uid], colors=uid_colours(uid)),
        static=True,
    )
    _log_scalars(stream, "/divergence/distance_mm", t, result.envelope.series.distance_mm[rows])
    _log_scalars(stream, "/divergence/robots_inside", t, result.envelope.robots_inside[rows])
    conv = result.swarm.convergence
    for name, real, band in (
        ("best", conv.real_best, conv.best_band),
        ("mean", conv.real_mean, conv.mean_band),
    ):
        for part, values in (
            ("real", real),
            ("sim_mean", band[0]),
            ("sim_p10", band[1]),
            ("sim_p90", band[2]),
        ):
            _log_scalars(stream, f"/convergence/{name}/{part}", t, values[rows])


def write_recording(result: MatchResult, path: str | Path, recording_id: str = "match") -> Path:
    """The matched trial as one recording (module docstring), with its blueprint."""
    path = Path(path)
    aligned = result.aligned
    rows = thinned(len(aligned.t_s), result.settings.series_points)
    run = result.envelope.median_run
    with open_recording(path, recording_id=recording_id, blueprint=match_blueprint()) as stream:
        for root, track, index, order in (
            (REAL_ARENA, aligned.real, 0, 2.0),
            (SIM_ARENA, aligned.sim, run, 1.0),
        ):
            _log_field(stream, root, result)
            x, y = track.x_mm[index], track.y_mm[index]
            _log_paths(stream, root, x, y, aligned.uid)
            _log_run(
                stream, root, aligned.t_s[rows], x[rows], y[rows], track.theta_rad[index][rows],
                aligned.uid, order,
            )  # fmt: skip
        _log_envelope(stream, result, rows)
        _log_series(stream, result, rows)
    return path


CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


def read_blueprint(path: str | Path) -> dict[str, list[dict]]:
    """A recording file's blueprint as plain data: ``views`` [{class ("2D", "TimeSeries"),
    name, origin}] and ``containers`` [{kind, contents}], a container's contents listed in
    order as view names or "container"."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    views: dict[str, dict] = {}
    containers: list[tuple[str, list[str]]] = []
    for entry in reader.blueprints():
        for chunk in reader.stream(store=entry).to_chunks():
            batch = chunk.to_record_batch()
            key = str(chunk.entity_path).strip("/")
            names = batch.schema.names
            if "ViewBlueprint:class_identifier" in names:
                views[key] = {
                    "class": _first(batch.column("ViewBlueprint:class_identifier")[0].as_py()),
                    "name": _first(batch.column("ViewBlueprint:display_name")[0].as_py()),
                    "origin": _first(batch.column("ViewBlueprint:space_origin")[0].as_py()),
                }
            elif "ContainerBlueprint:container_kind" in names:
                kind = _first(batch.column("ContainerBlueprint:container_kind")[0].as_py())
                contents = batch.column("ContainerBlueprint:contents")[0].as_py() or []
                containers.append((CONTAINER_KINDS.get(kind, str(kind)), contents))
    return {
        "views": list(views.values()),
        "containers": [
            {
                "kind": kind,
                "contents": [
                    views[item]["name"] if item in views else "container" for item in contents
                ],
            }
            for kind, contents in containers
        ],
    }


def _first(values: list | None):
    """The single value of a blueprint component cell (None when unset)."""
    return values[0] if values else None
