"""Trials on the command line (``trial run``, ``sim run``, ``trial match``, ``demo``): the
procedures' trial and matched trial with a progress bar per phase, Ctrl-C, and the lines that
say what they wrote and how they ended."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from station.apps.progress import TRIAL_SIGNALS, interrupted, long_work

STOPPING_TRIAL = "pausing the robots and keeping what was recorded"
STOPPING_SIMULATION = "stopping the simulated runs (the real run is kept)"


def run_with_progress(backend, spec, out: Path, registry, run: int, what: str):
    """``run_trial`` with a progress bar in lab seconds; the first Ctrl-C (or SIGTERM) ends
    the trial cleanly. The TrialResult."""
    from station.procedures.trials.runner import run_trial

    with long_work(
        what,
        total=round(spec.duration_s, 1),
        unit="lab s",
        stopping=STOPPING_TRIAL,
        signals=TRIAL_SIGNALS,
    ) as work:
        return run_trial(
            backend, spec, out, registry=registry, run=run, stop=work.stop, progress=work.reach
        )


def check_trial_fits(spec, base_world, what: str, lower: str) -> None:
    """Refuse, before any work, a simulated trial of ``spec`` (in ``base_world``) that would
    not fit in this machine's memory."""
    from station.apps.memory import check_memory
    from station.procedures.trials.footprint import trial_footprint, trial_shape

    shape = trial_shape(spec, base_world)
    check_memory(
        trial_footprint(shape).total,
        f"{what} of {shape.robots} robots x {shape.samples} samples",
        lower,
    )


def check_match_fits(spec, runs: int, what: str, lower: str, kept=None, offset_s: float = 0.0):
    """Refuse, before any work, a matched trial of ``spec`` with ``runs`` simulated runs (of
    the ``kept`` real run, else of one the spec would record) that would not fit in memory."""
    from station.apps.memory import check_memory
    from station.procedures.trials.ensemble import sample_ticks
    from station.procedures.trials.footprint import kept_run_shape, matched_footprint, trial_shape

    if kept is None:
        shape, every, end_t_s = trial_shape(spec), sample_ticks(spec), spec.duration_s
    else:
        t_s = kept.table["t_s"].to_numpy()
        shape, every = kept_run_shape(spec, kept.table), sample_ticks(spec, t_s)
        end_t_s = float(t_s.max()) - offset_s
    check_memory(
        matched_footprint(shape, runs, every, end_t_s).total,
        f"{what} of {runs} runs x {shape.robots} robots x {shape.samples} samples",
        lower,
    )


def trial_line(result, what: str) -> str:
    """What a trial ran and wrote, in a line."""
    summary = result.summary
    declared = summary.get("declared_successes")
    claimed = "" if declared is None else f" ({declared} declared by the program)"
    return (
        f"{what}: {summary['program']}, {summary['robots']} robots on {summary['backend']}, "
        f"{summary['observed_s']:.1f} lab s, {summary['successes']} successes{claimed}; wrote "
        f"{result.out_dir / 'trajectory.parquet'}, trial.rrd and summary.json"
    )


def report(result, what: str) -> int:
    """Say what the trial wrote and how it ended; the exit status (130 when interrupted)."""
    print(trial_line(result, what))
    if result.interrupted:
        return interrupted(what, f"kept {result.samples} samples")
    return 0


def matched_trial(
    backend,
    spec,
    out: Path,
    registry,
    settings,
    what: str,
    release: Callable[[], None] | None = None,
    keep: dict | None = None,
) -> int:
    """The matched trial on ``backend`` into ``out`` (``release`` called once the real run is
    recorded: the swarm let go before the simulated runs); the exit status. ``keep`` gets the
    match's outcome under ``what`` (None when it did not get that far)."""
    from station.procedures.trials.matched import SIMULATING_PHASE, MatchedHooks, run_matched_trial

    with long_work(
        f"{what} (real)",
        total=round(spec.duration_s, 1),
        unit="lab s",
        stopping=STOPPING_TRIAL,
        signals=TRIAL_SIGNALS,
    ) as work:

        def phase(name: str, span_s: float) -> None:
            if name == SIMULATING_PHASE:
                desc = f"{what} ({settings.runs} simulated runs)"
                work.restart(desc, round(span_s, 1), STOPPING_SIMULATION)

        def real_done(trial) -> None:
            work.bar.close()
            print(trial_line(trial, f"{what} (real)"))
            if release is not None:
                release()

        hooks = MatchedHooks(
            phase=phase, progress=work.reach, real_done=real_done, notify=work.write, stop=work.stop
        )
        result = run_matched_trial(backend, spec, out, registry, settings, hooks)
    if keep is not None:
        keep[what] = result.outcome
    return report_match(result, what, late_stop=work.stop.requested)


def matched_kept_run(
    spec, kept, out: Path, registry, settings, what: str, spec_name: str, keep: dict | None = None
):
    """The match of a kept real run into ``out``, with its progress bar; the exit status
    (``keep`` as for ``matched_trial``)."""
    from station.procedures.trials.matched import MatchedHooks, match_kept_run

    with long_work(
        f"{what} ({settings.runs} simulated runs)",
        total=None,
        unit="lab s",
        stopping=STOPPING_SIMULATION,
        signals=TRIAL_SIGNALS,
    ) as work:

        def phase(name: str, span_s: float) -> None:
            work.bar.reset(total=round(span_s, 1))

        def notify(text: str) -> None:
            print(text, file=sys.stderr)

        hooks = MatchedHooks(phase=phase, progress=work.reach, notify=notify, stop=work.stop)
        result = match_kept_run(spec, kept, out, registry, settings, hooks, spec_name=spec_name)
    if keep is not None:
        keep[what] = result.outcome
    return report_match(result, what, late_stop=work.stop.requested)


def report_match(result, what: str, late_stop: bool = False) -> int:
    """Say how a matched trial ended: the comparison's summary and where its files are, or
    what was kept and how to go on; the exit status (130 when stopped, also by a Ctrl-C that
    came after the last safe point, ``late_stop``: everything was written then)."""
    from station.procedures.matching import summary_text
    from station.procedures.trials.matched import REAL_PHASE

    out = result.out
    if result.stopped_in == REAL_PHASE:
        return interrupted(
            what,
            f"kept {result.trial.samples} samples of the real run in {result.real_dir}; "
            f"compare what it recorded with --real-from {out}",
        )
    if result.outcome is None:
        return interrupted(
            what,
            f"kept the real run in {result.real_dir} (the simulated runs were stopped); "
            f"compare it with --real-from {out}",
        )
    outcome = result.outcome
    print(summary_text(outcome.result))
    start = outcome.start
    if start.missing:
        print(f"robots never tracked, left out: {', '.join(map(str, start.missing))}")
    print(
        f"{what}: {len(start.uid)} robots against {outcome.runs} simulated runs started at RUN "
        f"from their first tracked poses ({start.t_s:+.2f} s); wrote {outcome.files.json}, "
        f"{outcome.files.report.name} (figures in {out / 'figures'}), match.rrd; the real run "
        f"is in {result.real_dir}, the ensemble in {outcome.ensemble_path.parent}"
    )
    if outcome.files.recording is not None:
        print(f"open the recording: rerun {outcome.files.recording}")
    if late_stop:
        return interrupted(what, "once the match was written; all of it is kept")
    return 0
