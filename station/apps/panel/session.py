"""The panel's session: one backend driven from one thread, the log, and the state all tabs show.

Every action a tab asks for becomes a job on the driver thread, run in the order asked, so
the backend is driven from one thread only (the camera view only watches it). A broadcast is
started and left repeating, and the driver sends STOP at its deadline: Stop therefore acts
at once, and a new command replaces the one repeating, as on the OHC. An upload or a trial
runs on the driver too, and Stop cancels it between packets or samples; other actions are
refused meanwhile. Every command sent (by the panel, a trial or the safe stop) goes into the
log with its wall and lab times, and every change goes to every listener (the tabs), so two
tabs show the same thing. ``leave(reason)`` makes the safe stop; ``close()`` also closes the
backend.
"""

from __future__ import annotations

import collections
import contextlib
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Protocol

from ohc_protocol import calib
from ohc_protocol.errors import OHCError
from ohc_protocol.program import Program, parse_hex
from sim_backend.errors import SimError
from station.apps.panel import actions as act
from station.apps.panel.confined import file_inside
from station.apps.panel.connect import Connector, port_choices
from station.apps.panel.reports import REPORT_PAGE, TRIALS_URL
from station.backend import Backend, BackendError, describe_error
from station.errors import StationError
from vision_tracker.errors import TrackerError

LOG_KEEP = 1000  # entries kept (and sent to a tab that opens)
STATE_EVERY_S = 0.1  # wall s between two state messages while an upload or a trial runs
CALIB_CLOSE_WAKEUPS = 2  # kilogui sends WAKEUP twice when its calibration window closes
# What a user or a lab can cause: shown in the log, never a crash of the panel.
USER_ERRORS = (StationError, BackendError, OHCError, SimError, TrackerError, OSError)
CALIB_MODES = {
    "uid": calib.CalibMode.UID,
    "left": calib.CalibMode.TURN_LEFT,
    "right": calib.CalibMode.TURN_RIGHT,
    "straight": calib.CalibMode.STRAIGHT,
    "save": calib.CalibMode.SAVE,
}


class Listener(Protocol):
    """A tab: told each message; both methods must return at once, from any thread."""

    def send_json(self, message: dict[str, Any]) -> None: ...

    def send_view(self, data: bytes) -> None: ...


@dataclass(frozen=True)
class LogEntry:
    """One line of the log: wall time (local, to the ms), lab time (s), kind, text.

    ``kind``: "sent" (a command went out), "note" (the backend or the panel says something),
    "error" (something asked for could not be done)."""

    wall: str
    lab_s: float | None
    kind: str
    text: str


@dataclass
class _Job:
    """Work for the driver thread: ``run(backend)``; ``long`` ones may be cancelled by Stop."""

    what: str
    run: Callable[[Backend], None]
    long: bool = False
    needs_backend: bool = True


class PanelSession:
    """The backend behind the panel, its driver thread, its log and its state."""

    def __init__(
        self,
        connector: Connector,
        *,
        trials_out: Path,
        specs: tuple[Path, ...] = (),
        echo: Callable[[str], None] | None = None,
    ) -> None:
        """``trials_out``: the folder trials write into; ``specs``: trial specs offered in
        the page; ``echo``: also told every note and error (the terminal)."""
        self.connector = connector
        self.echo = echo
        self.trials_out = Path(trials_out)
        self.specs = specs
        self.backend: Backend | None = None
        self.log: collections.deque[LogEntry] = collections.deque(maxlen=LOG_KEEP)
        self._listeners: list[Listener] = []
        self._lock = threading.RLock()
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self._cancel = threading.Event()
        self._deadline: float | None = None  # lab s at which the repeating broadcast stops
        self._busy: str | None = None
        self._last_state_wall = 0.0
        self._closed = False
        self.state: dict[str, Any] = {
            "backend": connector.kind,
            "description": connector.description,
            "connected": False,
            "port": connector.port,
            "has_port": connector.has_port,
            "camera": None,
            "uids": [],
            "ports": [],
            "programs": [bundle.name for bundle in connector.registry],
            "specs": [str(path) for path in specs],
            "busy": None,
            "broadcast": None,
            "upload": None,
            "trial": None,
            "calib": {"open": False, "uid": 0, "turn_left": 0, "turn_right": 0}
            | {"straight_left": 0, "straight_right": 0},
            "error": None,
        }
        self._thread = threading.Thread(target=self._drive, name="panel-driver", daemon=True)

    # ----- connecting ------------------------------------------------------------------
    def connect(self, *, required: bool = True) -> None:
        """Open the backend now, in this thread (before serving); a failure is raised when
        ``required``, else shown and the panel waits for the user to choose a port."""
        try:
            self._open(None)
        except USER_ERRORS as error:
            if required:
                raise
            self._error(f"not connected: {error}")
        self._list_ports()

    def _open(self, port: str | None) -> None:
        """Close the backend in use (if any) and open it on ``port``."""
        old, self.backend = self.backend, None
        self._update(connected=False, camera=None, uids=[], broadcast=None)
        self._deadline = None
        if old is not None:
            with contextlib.suppress(*USER_ERRORS):
                old.close()
        try:
            backend = self.connector.open(self.note, port)
        except USER_ERRORS as error:
            self._update(error=str(error), port=self.connector.port)
            raise
        backend.on_send = self._sent
        self.backend = backend
        self._update(
            connected=True,
            error=None,
            port=backend.port,
            camera=getattr(backend, "camera", None),
            uids=[int(u) for u in backend.uids],
        )
        where = f" on {backend.port}" if backend.port else ""
        self.note(f"connected: the {backend.name} backend{where}, {len(backend.uids)} robots")

    def _list_ports(self) -> None:
        if self.connector.has_port:
            self._update(ports=[asdict(p) for p in port_choices(self.connector.port)])

    # ----- listeners, log and state ------------------------------------------------------
    def add_listener(self, listener: Listener) -> None:
        """Send ``listener`` the state and the log, then every change."""
        with self._lock:
            self._listeners.append(listener)
            listener.send_json({"type": "hello", "state": self.state, "log": self._log_json()})

    def remove_listener(self, listener: Listener) -> None:
        with self._lock:
            if listener in self._listeners:
                self._listeners.remove(listener)

    @property
    def listeners(self) -> int:
        """How many tabs are listening."""
        with self._lock:
            return len(self._listeners)

    def publish_view(self, data: bytes) -> None:
        """A camera view for every tab."""
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            listener.send_view(data)

    def note(self, text: str) -> None:
        """Something the backend or the panel tells the user."""
        self._log("note", text)

    def _sent(self, text: str) -> None:
        self._log("sent", text)

    def _error(self, text: str) -> None:
        self._log("error", text)

    def _log(self, kind: str, text: str) -> None:
        if kind != "sent" and self.echo is not None:
            self.echo(text)
        entry = LogEntry(datetime.now().strftime("%H:%M:%S.%f")[:-3], self._lab_now(), kind, text)
        with self._lock:
            self.log.append(entry)
            self._send({"type": "log", "entry": asdict(entry)})

    def _log_json(self) -> list[dict[str, Any]]:
        return [asdict(entry) for entry in self.log]

    def _lab_now(self) -> float | None:
        backend = self.backend
        return None if backend is None else round(backend.clock.now(), 3)

    def _update(self, *, throttle: bool = False, **changes: Any) -> None:
        """Change the state and tell every tab (at most every STATE_EVERY_S when ``throttle``)."""
        with self._lock:
            self.state.update(changes)
            now = time.monotonic()
            if throttle and now - self._last_state_wall < STATE_EVERY_S:
                return
            self._last_state_wall = now
            self._send({"type": "state", "state": self.state})

    def _send(self, message: dict[str, Any]) -> None:
        with self._lock:
            for listener in self._listeners:
                listener.send_json(message)

    # ----- actions -----------------------------------------------------------------------
    def start(self) -> None:
        """Start the driver thread."""
        self._thread.start()

    def submit(self, data: Any) -> None:
        """Do what a tab asked (a decoded JSON object); a refusal goes to the log."""
        try:
            action = act.parse_action(data)
        except act.ActionError as error:
            self._error(str(error))
            return
        if isinstance(action, act.Stop):
            self._cancel.set()  # an upload or a trial stops between packets or samples
            self._jobs.put(_Job("stop", self._stop))
            return
        busy = self._busy
        if busy is not None:
            self._error(f"refused {action.action}: busy with {busy} (press Stop to end it)")
            return
        self._jobs.put(self._job(action))

    def _job(self, action) -> _Job:
        """The driver's job for ``action``."""
        if isinstance(action, act.Command):
            return _Job(action.name, lambda b: self._command(b, action))
        if isinstance(action, act.LedToggle):
            return _Job("led", self._toggle_led)
        if isinstance(action, act.UserMessage):
            return _Job("message", lambda b: self._message(b, action))
        if isinstance(action, act.Upload):
            return _Job("the upload", lambda b: self._upload(b, action), long=True)
        if isinstance(action, act.Calibrate):
            return _Job(f"calib {action.mode}", lambda b: self._calibrate(b, action))
        if isinstance(action, act.CalibrationDialog):
            return _Job("calibration", lambda b: self._calibration_dialog(b, action))
        if isinstance(action, act.Connect):
            return _Job("connect", lambda b: self._open(action.port), needs_backend=False)
        if isinstance(action, act.Ports):
            return _Job("ports", lambda b: self._list_ports(), needs_backend=False)
        return _Job("the trial", lambda b: self._trial(b, action), long=True)

    def leave(self, reason: str) -> None:
        """The safe stop: end an upload or a trial, pause every robot, stop the broadcast."""
        self._cancel.set()
        with contextlib.suppress(queue.Empty):
            while True:
                self._jobs.get_nowait()
        self._jobs.put(
            _Job("the safe stop", lambda b: self._safe_stop(b, reason), needs_backend=False)
        )

    def close(self, reason: str = "the panel closed", timeout_s: float = 60.0) -> None:
        """The safe stop, then close the backend (and a lab the panel started). Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            self.leave(reason)
            self._jobs.put(None)
            self._thread.join(timeout_s)
        elif self.backend is not None:
            self._safe_stop(self.backend, reason)
        try:
            if self.backend is not None:
                self.backend.close()
        finally:
            self.connector.close()

    # ----- the driver thread -----------------------------------------------------------
    def _drive(self) -> None:
        while True:
            try:
                job = self._jobs.get(timeout=self._wait_s())
            except queue.Empty:
                self._run(_Job("STOP at the deadline", self._end_broadcast))
                continue
            if job is None:
                return
            self._run(job)

    def _wait_s(self) -> float | None:
        """Wall seconds until the repeating broadcast's deadline (None: no deadline)."""
        backend, deadline = self.backend, self._deadline
        if backend is None or deadline is None:
            return None
        return max(0.0, backend.clock.wall_seconds(deadline - backend.clock.now()))

    def _run(self, job: _Job) -> None:
        backend = self.backend
        if job.needs_backend and (backend is None or backend.closed):
            self._error(f"{job.what}: not connected (choose a port and Connect)")
            self._deadline = None
            return
        if job.long:
            self._cancel.clear()
            self._busy = job.what
            self._update(busy=job.what)
        try:
            job.run(backend)
        except USER_ERRORS as error:
            self._error(f"{job.what}: {error}")
        except Exception as error:  # a bug: shown, and the panel keeps serving
            self._error(f"{job.what} failed: {type(error).__name__}: {error}")
        finally:
            if job.long:
                self._busy = None
                self._update(busy=None)

    # ----- what the jobs do -----------------------------------------------------------
    def _repeat(
        self, backend: Backend, send: Callable[[], None], what: str, duration_s: float, keep: bool
    ) -> None:
        """Start a broadcast left repeating; STOP comes after ``duration_s`` (or by Stop)."""
        send()
        self._deadline = None if keep else backend.clock.now() + duration_s
        until = None if self._deadline is None else round(self._deadline, 3)
        self._update(broadcast={"what": what, "until_lab_s": until})

    def _command(self, backend: Backend, action: act.Command) -> None:
        if action.name == "bootload":
            self._repeat(
                backend,
                lambda: backend.bootload(0.0, keep=True),
                "BOOT",
                action.duration_s,
                action.keep,
            )
        else:
            send = lambda: backend.command(action.name, 0.0, keep=True)  # noqa: E731
            self._repeat(backend, send, action.name.upper(), action.duration_s, action.keep)

    def _end_broadcast(self, backend: Backend) -> None:
        self._deadline = None
        backend.stop_broadcast()
        self._update(broadcast=None)

    def _stop(self, backend: Backend | None) -> None:
        self._cancel.clear()
        self._end_broadcast(backend)

    def _quiet(self, backend: Backend) -> None:
        """Stop a repeating broadcast before a packet that is not one (the OHC would end it)."""
        if self.state["broadcast"] is not None:
            self._end_broadcast(backend)

    def _toggle_led(self, backend: Backend) -> None:
        self._quiet(backend)
        backend.toggle_led()

    def _message(self, backend: Backend, action: act.UserMessage) -> None:
        if action.single:
            self._quiet(backend)
            backend.send_message(action.type, action.payload, single=True)
            return
        send = lambda: backend.send_message(action.type, action.payload, 0.0, keep=True)  # noqa: E731
        self._repeat(backend, send, f"message type {action.type}", action.duration_s, action.keep)

    def _calibrate(self, backend: Backend, action: act.Calibrate) -> None:
        payload = calib.CalibPayload(
            CALIB_MODES[action.mode],
            uid=action.uid,
            turn_left=action.turn_left,
            turn_right=action.turn_right,
            straight_left=action.straight_left,
            straight_right=action.straight_right,
        )
        send = lambda: backend.calibrate(payload, 0.0, keep=True)  # noqa: E731
        self._repeat(backend, send, f"CALIB {payload.mode.name}", action.duration_s, action.keep)
        values = {k: getattr(action, k) for k in ("uid", "turn_left", "turn_right")}
        values |= {k: getattr(action, k) for k in ("straight_left", "straight_right")}
        self._update(calib={"open": True, **values})

    def _calibration_dialog(self, backend: Backend, action: act.CalibrationDialog) -> None:
        if action.open:
            self._update(calib={**self.state["calib"], "open": True})
            return
        for _ in range(CALIB_CLOSE_WAKEUPS):
            send = lambda: backend.command("wakeup", 0.0, keep=True)  # noqa: E731
            self._repeat(backend, send, "WAKEUP", action.duration_s, False)
        self._update(calib={**self.state["calib"], "open": False})

    def _upload(self, backend: Backend, action: act.Upload) -> None:
        program = self._program(action)
        self._quiet(backend)
        total = backend.upload_steps(program, passes=action.passes)
        status = {"program": program.name, "pages": program.page_count, "passes": action.passes}
        status |= {"sent": 0, "total": total, "done": False, "ended_by": None}
        self._update(upload=dict(status))

        def progress(count: int) -> None:
            status["sent"] += count
            self._update(upload=dict(status), throttle=True)

        result = backend.upload(
            program, passes=action.passes, progress=progress, cancel=self._cancel.is_set
        )
        status |= {"done": True, "ended_by": result.ended_by, "controller": result.controller}
        status["passes_completed"] = result.passes_completed
        self._update(upload=status)  # the last change: the state keeps this one
        self.note(
            f"upload of {program.name} ended by {result.ended_by}: {result.passes_completed} "
            f"complete passes in {result.elapsed_s:.1f} lab s"
        )

    def _program(self, action: act.Upload) -> Program:
        """The image to upload: a registered program's, or the Intel-HEX text sent."""
        if action.program is not None:
            return self.connector.registry.get(action.program).program
        return parse_hex(action.hex_text, Path(action.hex_name).name)

    def _trial(self, backend: Backend, action: act.TrialStart) -> None:
        from station.outputs import prepare_output_dir
        from station.procedures.trials.matched import check_matched_trial
        from station.procedures.trials.runner import check_trial_inputs
        from station.procedures.trials.spec import load_trial_spec

        spec_path = self._spec_path(action.spec)
        spec = load_trial_spec(spec_path)
        registry = self.connector.registry
        (check_matched_trial if action.matched else check_trial_inputs)(spec, registry)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        out = prepare_output_dir(self.trials_out / f"{stamp}-{spec_path.stem}", "the trial folder")
        self._quiet(backend)
        status: dict[str, Any] = {"spec": str(spec_path), "out": str(out), "running": True}
        status |= {"t_s": 0.0, "duration_s": spec.duration_s, "successes": 0, "error": None}
        status |= {"matched": action.matched, "runs": action.runs if action.matched else None}
        status |= {"phase": "real", "sim_t_s": 0.0, "headline": None, "report": None}
        self._update(trial=dict(status))
        what = f"matched trial ({action.runs} simulated runs)" if action.matched else "trial"
        self.note(f"{what} {spec_path.name} ({spec.program}, {spec.duration_s:g} s) into {out}")
        try:
            if action.matched:
                self._matched_trial(backend, spec, spec_path, out, action.runs, status)
            else:
                self._plain_trial(backend, spec, spec_path, out, status)
        except USER_ERRORS as error:
            status.update(running=False, error=str(error))
            self._update(trial=dict(status))
            raise

    def _on_sample(self, status: dict[str, Any]) -> Callable[[Any], None]:
        """The real run's samples into the trial's state (its lab time and successes)."""

        def on_sample(sample) -> None:
            status.update(t_s=round(sample.t_s, 2), successes=sample.successes)
            self._update(trial=dict(status), throttle=True)

        return on_sample

    def _real_done(self, result, spec_path: Path, matched: bool, status: dict[str, Any]) -> None:
        """The trial's real run is over: its state and a note of what it wrote."""
        summary = result.summary
        ended = not result.interrupted and result.error is None
        status.update(running=matched and ended, successes=summary["successes"])
        status.update(error=result.error, samples=result.samples, interrupted=result.interrupted)
        self._update(trial=dict(status))
        self.note(
            f"trial {spec_path.name}{' (real)' if matched else ''} "
            f"{'stopped' if result.interrupted else 'done'}: {summary['successes']} successes "
            f"of {summary['robots']} robots in {summary['observed_s']:.1f} lab s; wrote "
            f"{result.out_dir}"
        )

    def _spec_path(self, typed: str) -> Path:
        """The spec a tab named: one of ``specs`` (as given, or the same file) or a file in
        the trials folder (a path relative to it, or absolute); any other path is refused
        with the same words, whether or not a file is there (every tab reads the log)."""
        given = Path(typed).expanduser()
        for spec in self.specs:
            if typed == str(spec) or _same_file(given, spec):
                return spec
        found = file_inside(self.trials_out, given)
        if found is None:
            raise act.ActionError(
                f"refused: {typed!r} is not a trial spec of this panel (one of --spec, or a "
                f"file in its trials folder {self.trials_out})"
            )
        return found

    def _plain_trial(self, backend: Backend, spec, spec_path: Path, out: Path, status) -> None:
        """A trial of the spec into ``out``."""
        from station.procedures.trials.runner import run_trial

        result = run_trial(
            backend,
            spec,
            out,
            registry=self.connector.registry,
            stop=self._cancel.is_set,
            on_sample=self._on_sample(status),
        )
        self._real_done(result, spec_path, False, status)

    def _matched_trial(
        self, backend: Backend, spec, spec_path: Path, out: Path, runs: int, status
    ) -> None:
        """The matched trial of the spec (``station.procedures.trials.matched``) into ``out``:
        its phases, progress, headline and the report's address in the state."""
        from station.procedures.matching import summary_text
        from station.procedures.trials.matched import (
            SIMULATING_PHASE,
            MatchedHooks,
            MatchedSettings,
            run_matched_trial,
        )

        def phase(name: str, span_s: float) -> None:
            if name == SIMULATING_PHASE:
                status.update(phase="simulating")
                self._update(trial=dict(status))

        def progress(t_s: float) -> None:
            if status["phase"] == "simulating":
                status.update(sim_t_s=round(t_s, 2))
                self._update(trial=dict(status), throttle=True)

        hooks = MatchedHooks(
            phase=phase,
            progress=progress,
            on_sample=self._on_sample(status),
            real_done=lambda result: self._real_done(result, spec_path, True, status),
            notify=self.note,
            stop=self._cancel.is_set,
        )
        result = run_matched_trial(
            backend, spec, out, self.connector.registry, MatchedSettings(runs=runs), hooks
        )
        if result.stopped_in == SIMULATING_PHASE:
            status.update(running=False, interrupted=True)
            self._update(trial=dict(status))
            self.note(
                f"matched trial stopped during the simulated runs; the real run is kept in "
                f"{result.real_dir} (compare it with: kilostation trial match SPEC --real-from "
                f"{out} --out DIR)"
            )
            return
        if result.outcome is None:  # the real run was stopped: said when it ended
            return
        report = f"{TRIALS_URL}/{out.name}/{REPORT_PAGE}"
        status.update(running=False, phase="done", headline=result.outcome.result.headline)
        status.update(report=report)
        self._update(trial=dict(status))
        self.note(f"{summary_text(result.outcome.result).splitlines()[0]}; report: {report}")

    def _safe_stop(self, backend: Backend | None, reason: str) -> None:
        self._deadline = None
        if backend is None or backend.closed:
            return
        try:
            backend.safe_stop(reason)
        except USER_ERRORS as error:
            self._error(f"safe stop failed: {describe_error(error)}")
        self._update(broadcast=None, calib={**self.state["calib"], "open": False})


def _same_file(path: Path, other: Path) -> bool:
    """Whether two paths name the same file (False if either cannot be read)."""
    try:
        return path.samefile(other)
    except (OSError, ValueError):
        return False
