"""Distance tables and the message model: a survey heard by one wired listener, the camera's
distances as the truth.

1. Upload the station's survey program and RUN: every robot broadcasts its uid and a
   counter and moves in place. Tell the listener (addressed) to listen: it stands still and
   prints every message it hears, with the sender's counter, the raw low- and high-gain
   readings and its own tick, on its debug serial port, which the station reads.
2. The camera watches meanwhile; the listener's two changes of mode (listening, and back to
   broadcasting at the end) tie its ticks to the station's clock, so every message heard has
   a time, and at that time the camera gives the true centre distance of the pair. The
   counters say which messages each sender sent that the listener missed, and when.
3. Fit the listener's 14-entry low- and high-gain tables (``ir_tables``; refused when the
   readings are too few, flat or not falling) and write them to its EEPROM with the
   calibration program (they apply when its program next starts).
4. From the same data the message model (``message_model``): reception probability against
   distance, and the bias and spread of the distance estimates the new tables give.

Before the survey the station checks the lab: the camera tracks enough frames for every
``window_s`` of survey (else the time scale that would work is named), the listener's
neighbours spread over the tables' 33..100 mm (else they are named), and every robot is seen
programmed with the survey program (uploaded again to those that are not; the listener must
be). After it, every window of the survey must hold enough tracked frames: no table is
fitted from a survey the camera did not follow. The survey of each listener is kept in the
lab folder (``distance-<uid>.json``), so a second run with the same listener fits again
without surveying again, unless its fit failed or some robot did not run the survey program:
then that listener is surveyed again.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from calibration.errors import MeasurementError
from calibration.ir_tables import IrTables, fit_tables
from calibration.message_model import fit_message_model
from calibration.profiles import DistanceProfile, MessageModel, Provenance, now_iso, save_section
from ohc_protocol.calibration_program import CALIBRATION_TYPE, ir_table_messages
from ohc_protocol.debug_serial import DebugSerialReader
from ohc_protocol.kilolib import TICKS_PER_SECOND
from ohc_protocol.program import Program
from ohc_protocol.survey_program import (
    ModeChange,
    SurveyMode,
    SurveyReading,
    mode_line,
    parse_survey_line,
)
from station.backend import Backend
from station.procedures.calibration import tracks as tr
from station.procedures.calibration.preflight import (
    check_frame_rate,
    check_neighbours,
    check_windows,
)
from station.procedures.calibration.session import Session

COUNTER_PERIOD = 1 << 16
END_MARK = mode_line(ModeChange(False, 0)).rsplit(" ", 1)[0]  # "survey-mode 0"
LINE_WAIT_S = 5.0  # wall seconds the station waits for the listener's last line
TABLE_RANGE_MM = (33.0, 100.0)  # where the tables are judged


class DistanceOptions(BaseModel):
    """How long the survey runs and how the camera samples it (lab s)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    survey_s: float = Field(300.0, gt=0, description="lab seconds the listener listens")
    every_s: float = Field(0.25, gt=0, description="lab seconds between camera samples")
    command_s: float = Field(0.2, gt=0, description="lab seconds each message is broadcast")
    write: bool = Field(True, description="write the fitted tables to the listener")
    window_s: float = Field(
        2.0, gt=0, description="lab seconds of survey each of which needs enough tracked frames"
    )
    upload_attempts: int = Field(3, ge=1, le=10, description="uploads until every robot runs")

    def plan_s(self) -> float:
        """Lab seconds one listener takes."""
        return self.survey_s + 6 * self.command_s + 28 * self.command_s


@dataclass(frozen=True)
class Survey:
    """What one listener heard: per message heard, the sender, the raw readings, the lab time
    and the camera's distance (NaN where the camera did not see both); and every message the
    senders sent while it listened: its time, distance and whether it was heard."""

    listener: int
    sender: np.ndarray
    low_gain: np.ndarray
    high_gain: np.ndarray
    t_s: np.ndarray
    distance_mm: np.ndarray
    sent_distance_mm: np.ndarray
    sent_heard: np.ndarray
    dropped: int
    not_running: dict[int, str] = field(default_factory=dict)  # uid -> why (survey program)


@dataclass(frozen=True)
class DistanceResult:
    """The survey, the tables fitted (and whether they were written) and the message model."""

    survey: Survey
    tables: IrTables
    written: bool
    model: MessageModel
    rms_error_mm: float  # estimates with the new tables against the camera, 33..100 mm
    lab_s: float


def calibrate_distance(
    backend: Backend,
    listener: int,
    debug_port: str,
    session: Session,
    *,
    survey_program: Program,
    calibration_program: Program,
    options: DistanceOptions | None = None,
    provenance: Provenance | None = None,
) -> DistanceResult:
    """Survey with robot ``listener`` wired to ``debug_port``, fit and write its tables, fit
    its message model, and write its profile's distance section."""
    options = options or DistanceOptions()
    uids = np.array(sorted(backend.uids), dtype=np.int64)
    if listener not in uids:
        raise MeasurementError(f"listener {listener} is not one of the robots tracked")
    started = backend.clock.now()
    survey = _surveyed(backend, listener, debug_port, uids, session, options, survey_program)
    heard = np.isfinite(survey.distance_mm)
    try:
        tables = fit_tables(
            survey.distance_mm[heard],
            survey.low_gain[heard],
            survey.high_gain[heard],
            who=f"robot {listener}",
        )
    except MeasurementError as error:
        _mark_failed(session, listener, str(error))  # a run again surveys anew
        raise
    estimate = tables.estimate(survey.low_gain[heard], survey.high_gain[heard]).astype(float)
    model = fit_message_model(
        survey.sent_distance_mm, survey.sent_heard, survey.distance_mm[heard], estimate
    )
    judged = (survey.distance_mm[heard] >= TABLE_RANGE_MM[0]) & (
        survey.distance_mm[heard] <= TABLE_RANGE_MM[1]
    )
    rms = float(np.sqrt(np.mean((estimate - survey.distance_mm[heard])[judged] ** 2)))
    if options.write:
        _write_tables(backend, listener, tables, calibration_program, session, options)
    backend.pause(options.command_s)
    provenance = provenance or Provenance(measured_at=now_iso(), backend=backend.name)
    section = DistanceProfile(
        ir_low=tables.low,
        ir_high=tables.high,
        written=options.write,
        rms_error_mm=round(rms, 3) if np.isfinite(rms) else None,  # none judged: unknown
        message_model=model,
        provenance=provenance,
    )
    save_section(session.folder.path, listener, distance=section)
    return DistanceResult(survey, tables, options.write, model, rms, backend.clock.now() - started)


# ----- the survey --------------------------------------------------------------------------
def _surveyed(backend, listener, port, uids, session, options, program) -> Survey:
    """The listener's survey: from the lab folder when it was made before, else run now."""
    name = _record_name(listener)
    record = session.folder.load(name)
    how = options.model_dump(include={"survey_s", "every_s", "command_s"})
    redo = _why_survey_again(record)
    if record is not None and record.get("options") == how and redo is None:
        session.note(f"{name}: surveyed before; fitting again from it")
        session.advance(options.survey_s, "surveyed before")
        return _survey_from(record)
    if record is not None and redo is not None:
        session.note(f"{name}: surveying again ({redo})")
    survey = _run_survey(backend, listener, port, uids, session, options, program)
    session.folder.save(name, {"options": how, **_survey_record(survey)})
    return survey


def _running(backend, program, uids, session, options) -> dict[int, str]:
    """Upload the survey program, verified by the camera, again while some robot is not seen
    programmed (up to ``upload_attempts``); the robots left out and why."""
    left: dict[int, str] = {}
    for attempt in range(1, options.upload_attempts + 1):
        session.check_cancel()
        result = backend.upload(program)
        left = {
            int(u): result.why.get(int(u), "not verified")
            for u in uids.tolist()
            if result.programmed.get(int(u)) is not True
        }
        if not left:
            return {}
        again = "uploading again" if attempt < options.upload_attempts else "giving up on them"
        session.note(
            f"robots {', '.join(map(str, left))} do not run the survey program after upload "
            f"{attempt} of {options.upload_attempts}: {again}"
        )
    return {
        uid: f"not running the survey program after {options.upload_attempts} uploads ({why})"
        for uid, why in left.items()
    }


def _run_survey(backend, listener, port, uids, session, options, program) -> Survey:
    """Check the lab (frames, the listener's neighbours), get the survey program running on
    every robot, and run it with ``listener`` listening; the camera watches throughout."""
    session.check_cancel()
    backend.pause(options.command_s)
    check_frame_rate(backend, uids, options.window_s)
    check_neighbours(backend, listener, uids)
    not_running = _running(backend, program, uids, session, options)
    if listener in not_running:
        raise MeasurementError(f"listener {listener}: {not_running[listener]}; no survey")
    backend.run(options.command_s)
    lines: list[str] = []
    stop, ended = threading.Event(), threading.Event()

    def read(reader: DebugSerialReader) -> None:
        for line in reader.lines(cancel=stop.is_set):
            lines.append(line.text)
            if line.text.startswith(END_MARK):
                ended.set()

    with DebugSerialReader(port) as reader:
        thread = threading.Thread(target=read, args=(reader,), name="survey-listener", daemon=True)
        thread.start()
        try:
            start = _mode(backend, listener, True, options.command_s)
            tracks = tr.record(backend, options.survey_s, options.every_s, uids)
            session.advance(options.survey_s, "surveying")
            end = _mode(backend, listener, False, options.command_s)
            ended.wait(LINE_WAIT_S)  # the serial line's own delay, in wall seconds
        finally:
            stop.set()
            thread.join(timeout=10.0)
    check_windows(backend, tracks, options.window_s, "survey")
    survey = _assemble(listener, lines, start, end, tracks, session)
    return dataclasses.replace(survey, not_running=not_running)


def _mode(backend: Backend, listener: int, listen: bool, command_s: float) -> float:
    """Switch ``listener``'s mode; the lab time the robot heard it (a tick after it began)."""
    message = SurveyMode(listener, listen).to_message()
    sent = backend.clock.now()
    backend.send_message(message.type, message.data, command_s)
    return sent + 0.5 / TICKS_PER_SECOND


def _assemble(listener, lines, start_s, end_s, tracks: tr.Tracks, session) -> Survey:
    """Readings and transmissions with their lab times and the camera's distances."""
    parsed = [parse_survey_line(line) for line in lines]
    marks = [p for p in parsed if isinstance(p, ModeChange)]
    readings = [p for p in parsed if isinstance(p, SurveyReading)]
    dropped = sum(p for p in parsed if isinstance(p, int))
    began = [m.tick for m in marks if m.listen]
    ended = [m.tick for m in marks if not m.listen]
    if not began:
        raise MeasurementError(
            f"robot {listener} never said it was listening on its debug port: is it the robot "
            "wired to that port, and running the survey program?"
        )
    if not readings:
        raise MeasurementError(f"robot {listener} heard no survey message (no robot in range?)")
    tick0 = began[0]
    if ended:
        rate = (ended[-1] - tick0) / (end_s - start_s)  # the listener's ticks per lab second
    else:
        rate = float(TICKS_PER_SECOND)
        session.note(f"robot {listener}: no end-of-listening line; its ticks taken at 31/s")
    if dropped:
        session.note(f"robot {listener} dropped {dropped} messages it heard (too many at once)")

    def lab_time(ticks: np.ndarray) -> np.ndarray:
        return start_s + (np.asarray(ticks, float) - tick0) / rate

    sender = np.array([r.uid for r in readings], np.int64)
    counter = np.array([r.counter for r in readings], np.int64)
    tick = np.array([r.tick for r in readings], np.int64)
    t_s = lab_time(tick)
    distance = pair_distance(tracks, listener, sender, t_s)
    sent_d, sent_heard = _transmissions(tracks, listener, sender, counter, tick, lab_time)
    return Survey(
        listener=listener,
        sender=sender,
        low_gain=np.array([r.low_gain for r in readings], float),
        high_gain=np.array([r.high_gain for r in readings], float),
        t_s=t_s,
        distance_mm=distance,
        sent_distance_mm=sent_d,
        sent_heard=sent_heard,
        dropped=int(dropped),
    )


def _transmissions(tracks, listener, sender, counter, tick, lab_time):
    """Every message each sender sent between the first and last the listener heard (by
    its counter), with its distance then and whether it was heard."""
    distances, heard = [], []
    for uid in np.unique(sender):
        mine = sender == uid
        order = np.argsort(tick[mine], kind="stable")
        counts = _unwrap(counter[mine][order])
        ticks = tick[mine][order].astype(float)
        counts, first = np.unique(counts, return_index=True)  # a counter heard twice: once
        ticks = ticks[first]
        every = np.arange(counts[0], counts[-1] + 1)
        when = lab_time(np.interp(every, counts, ticks))
        distances.append(pair_distance(tracks, listener, np.full(every.size, uid), when))
        heard.append(np.isin(every, counts))
    d = np.concatenate(distances) if distances else np.zeros(0)
    h = np.concatenate(heard) if heard else np.zeros(0, bool)
    seen = np.isfinite(d)
    return d[seen], h[seen]


def _unwrap(counter: np.ndarray) -> np.ndarray:
    """A 16-bit counter made monotonic across its wraps."""
    step = np.diff(counter, prepend=counter[:1])
    wraps = np.cumsum(step < -COUNTER_PERIOD // 2)
    return counter + wraps * COUNTER_PERIOD


def pair_distance(
    tracks: tr.Tracks, listener: int, sender: np.ndarray, t_s: np.ndarray
) -> np.ndarray:
    """Centre distance (mm) of the listener and each sender at lab times ``t_s``, from the
    camera's samples around each time (NaN unless both were seen just before and after)."""
    ids = tracks.ids
    order = np.argsort(ids)
    col = order[np.searchsorted(ids, sender, sorter=order).clip(0, ids.size - 1)]
    known = ids[col] == sender
    me = int(np.flatnonzero(ids == listener)[0])
    x_l, y_l = _at(tracks, np.full(t_s.size, me), t_s)
    x_s, y_s = _at(tracks, col, t_s)
    return np.where(known, np.hypot(x_s - x_l, y_s - y_l), np.nan)


def _at(tracks: tr.Tracks, col: np.ndarray, t_s: np.ndarray):
    """Each robot ``col``'s position at ``t_s``, linear between the samples around it."""
    times = tracks.t_s
    if times.size < 2:
        nan = np.full(t_s.size, np.nan)
        return nan, nan.copy()
    after = np.searchsorted(times, t_s).clip(1, times.size - 1)
    before = after - 1
    share = (t_s - times[before]) / (times[after] - times[before])
    inside = (share >= 0) & (share <= 1)
    x0, x1 = tracks.x_mm[before, col], tracks.x_mm[after, col]
    y0, y1 = tracks.y_mm[before, col], tracks.y_mm[after, col]
    x = np.where(inside, x0 + share * (x1 - x0), np.nan)
    y = np.where(inside, y0 + share * (y1 - y0), np.nan)
    return x, y


def _write_tables(backend, listener, tables, program, session, options) -> None:
    """Store both tables in the listener's EEPROM with the calibration program: every part
    twice (with new sequence numbers), as nothing comes back to say a message was heard."""
    session.check_cancel()
    backend.upload(program)
    backend.run(options.command_s)
    messages = []
    for first in (1, 15):
        messages += ir_table_messages(listener, "low", tables.low, first)
        messages += ir_table_messages(listener, "high", tables.high, first + 7)
    for command in messages:
        backend.send_message(CALIBRATION_TYPE, command.to_message().data, options.command_s)
    session.advance(len(messages) * options.command_s, f"writing robot {listener}'s tables")


# ----- keeping a survey in the lab folder --------------------------------------------------------
def _record_name(listener: int) -> str:
    return f"distance-{listener}.json"


def _why_survey_again(record: dict | None) -> str | None:
    """Why a kept survey is not fitted again but surveyed anew: its fit failed, or some
    robot did not run the survey program; None to fit again from it."""
    if record is None:
        return None
    if record.get("failed"):
        return f"its fit failed: {record['failed']}"
    if record.get("not_running"):
        return f"robots {', '.join(record['not_running'])} did not run the survey program"
    return None


def _mark_failed(session: Session, listener: int, why: str) -> None:
    """Keep in the survey's record that its fit failed."""
    name = _record_name(listener)
    record = session.folder.load(name)
    if record is not None:
        session.folder.save(name, {**record, "failed": why})


def _survey_record(survey: Survey) -> dict:
    def floats(a):
        return np.where(np.isfinite(a), a, None).tolist()

    return {
        "listener": survey.listener,
        "sender": survey.sender.tolist(),
        "low_gain": survey.low_gain.tolist(),
        "high_gain": survey.high_gain.tolist(),
        "t_s": survey.t_s.tolist(),
        "distance_mm": floats(survey.distance_mm),
        "sent_distance_mm": survey.sent_distance_mm.tolist(),
        "sent_heard": survey.sent_heard.tolist(),
        "dropped": survey.dropped,
        "not_running": {str(u): why for u, why in survey.not_running.items()},
    }


def _survey_from(record: dict) -> Survey:
    return Survey(
        listener=int(record["listener"]),
        sender=np.array(record["sender"], np.int64),
        low_gain=np.array(record["low_gain"], float),
        high_gain=np.array(record["high_gain"], float),
        t_s=np.array(record["t_s"], float),
        distance_mm=np.array(record["distance_mm"], float),
        sent_distance_mm=np.array(record["sent_distance_mm"], float),
        sent_heard=np.array(record["sent_heard"], bool),
        dropped=int(record["dropped"]),
        not_running={int(u): why for u, why in record.get("not_running", {}).items()},
    )
