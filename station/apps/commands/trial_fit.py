"""``kilostation trial fit``: the simulator fitted to a kept real run (sequential ABC on the batched
ensemble), written as a spec that ``trial match`` takes, with the match it then gives."""

from __future__ import annotations

import argparse
from pathlib import Path

from station.apps.options import add_programs_option, integer

DEFAULT_BUDGET = 800
DEFAULT_RUNS = 50
match_runs = integer(2, what="a number of simulated runs")  # the match's baseline needs two
STOPPING = "stopping the simulated runs (nothing of the fit is written)"


def register(actions) -> None:
    """Add ``fit`` to the ``trial`` actions (``station.apps.cli`` gives this module them)."""
    parser = actions.add_parser(
        "fit",
        help="fit the simulator to a kept real run: FIT/fit.json, FIT/trial.toml, FIT/match/",
        description=(
            "Fit what the lab does not measure directly to a kept real run (a trial run's or a "
            "match's folder): the light-sensor noise, the share of messages heard and the "
            "distance-estimate noise by sequential ABC (population Monte Carlo) on the batched "
            "ensemble, --budget simulated runs in all, over per-robot summary statistics "
            "(final positions, speeds and pivot rates, success times, envelope shares); and "
            "the straight speed and pivot rates of robots without a profile from the tracks. "
            "Writes FIT/fit.json (every parameter: estimate, 90%% credible interval, prior, how "
            "it was fitted; the headlines with the preset, the lab's profiles and the fit), "
            "FIT/report.md with FIT/figures/posterior.png, FIT/trial.toml (the spec with the "
            "fitted [sim] and profiles) and FIT/match/ (trial match FIT/trial.toml --real-from "
            "DIR redoes it)."
        ),
    )
    parser.add_argument("spec", type=Path, help="trial spec (TOML) the real run ran")
    parser.add_argument(
        "--real-from", required=True, type=Path, metavar="DIR",
        help="the kept real run (a trial run's folder or a match's)",
    )  # fmt: skip
    parser.add_argument("--out", required=True, type=Path, metavar="FIT", help="output folder")
    parser.add_argument(
        "--profiles", type=Path, default=None, metavar="LAB",
        help="a calibrated lab folder: its robots move and hear as measured (default: the "
        "spec's sim.profiles, else none)",
    )  # fmt: skip
    parser.add_argument(
        "--budget", type=integer(1, what="a number of simulated runs"), default=DEFAULT_BUDGET,
        help=f"simulated runs the fit may spend (default {DEFAULT_BUDGET})",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=integer(0, what="a seed"), default=None,
        help="seed of the fit's random draws (default: the spec's seed)",
    )  # fmt: skip
    parser.add_argument(
        "--runs", type=match_runs, default=DEFAULT_RUNS,
        help=f"simulated runs of each match (preset, calibrated, fitted; default {DEFAULT_RUNS})",
    )  # fmt: skip
    add_programs_option(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Check everything, then the fit, the headlines, the files and the fitted match."""
    from sim_backend.programs import load_registry
    from station.apps.options import OptionError
    from station.apps.trials import check_match_fits
    from station.outputs import prepare_output_dir
    from station.procedures.fitting.abc import ACCEPT, GENERATIONS, MIN_PARTICLES, min_budget
    from station.procedures.trials.matched import check_matched_trial, read_kept_run
    from station.procedures.trials.spec import load_trial_spec

    spec = load_trial_spec(args.spec)
    registry = load_registry(args.programs)
    check_matched_trial(spec, registry)
    if args.budget < min_budget():
        raise OptionError(
            f"--budget {args.budget}: sequential ABC needs at least {min_budget()} simulated "
            f"runs ({GENERATIONS} generations, each keeping {MIN_PARTICLES} of "
            f"{round(MIN_PARTICLES / ACCEPT)} or more)"
        )
    kept = read_kept_run(args.real_from)  # a folder without a real run: before --out is made
    profiles = lab_profiles(args, spec, kept)
    check_match_fits(
        spec, max(args.runs, args.budget // GENERATIONS), "trial fit", "--budget", kept
    )
    out = prepare_output_dir(args.out, "--out")
    return fit_and_match(args, spec, kept, profiles, registry, out)


def lab_profiles(args: argparse.Namespace, spec, kept):
    """The profiles to fit with (--profiles, else the spec's sim.profiles), refused when none of
    them is of a robot of the real run."""
    from station.procedures.trials.profiles import ProfilesError, load_lab_profiles

    option, folder = ("--profiles", args.profiles)
    if folder is None and spec.sim.profiles is not None:
        option, folder = ("sim.profiles", Path(spec.sim.profiles))
    if folder is None:
        return None
    profiles = load_lab_profiles(folder, option)
    robots = sorted(int(u) for u in set(kept.table["uid"].tolist()))
    if not set(profiles.robots) & set(robots):
        raise ProfilesError(
            f"{option} {folder}: its profiles are of uids {sorted(profiles.robots)}, none of the "
            f"real run's robots {robots} (profiles of another roster)"
        )
    return profiles


def fit_and_match(args, spec, kept, profiles, registry, out: Path) -> int:
    """The fit with a progress bar, the three headlines, and every file; the exit status."""
    from station.apps.progress import interrupted, long_work
    from station.procedures.fitting.fit import fit_real_run
    from station.procedures.fitting.outputs import MATCH_DIR, SPEC_FILE, Headlines, write_fit
    from station.procedures.fitting.spec_file import write_spec
    from station.procedures.trials.match import simulate_and_compare
    from station.procedures.trials.matched import MatchedSettings, match_kept_run

    seed = spec.seed if args.seed is None else args.seed
    preset = spec.model_copy(
        update={"sim": spec.sim.model_copy(update={"profiles": None, "robot_motion": {}})}
    )
    with long_work("trial fit", total=args.budget, unit="runs", stopping=STOPPING) as work:
        try:
            fit = fit_real_run(
                preset, kept, registry, budget=args.budget, seed=seed, profiles=profiles,
                progress=work.reach, stop=work.stop,
            )  # fmt: skip
            work.restart("trial fit (matches)", None, STOPPING)
            heads = {}
            for name, lab in (("preset", None), ("calibrated", profiles)):
                if name == "calibrated" and profiles is None:
                    continue
                heads[name] = simulate_and_compare(
                    preset, kept, runs=args.runs, registry=registry, profiles=lab, stop=work.stop
                ).result.headline
        except KeyboardInterrupt:
            return interrupted("trial fit", f"nothing of the fit written in {out}")
    write_spec(fit.fitted_spec, out / SPEC_FILE)
    settings = MatchedSettings(runs=args.runs, profiles=profiles)
    matched = match_kept_run(fit.fitted_spec, kept, out / MATCH_DIR, registry, settings)
    fitted = matched.outcome.result
    headlines = Headlines(heads["preset"], heads.get("calibrated"), fitted.headline)
    path = write_fit(out, fit, headlines, args.budget, kept.folder.as_posix())
    for e_key, e in fit.estimates.items():
        print(f"{e_key}: {e.estimate:.3g} (90% {e.low:.3g} .. {e.high:.3g})")
    print(
        f"trial fit: headlines: preset {headlines.preset}, calibrated "
        f"{headlines.calibrated or '-'}, fitted {headlines.fitted}"
    )
    print(
        f"trial fit: {fit.abc.simulated} simulated runs; wrote {path}, {out / SPEC_FILE}, "
        f"report.md and {out / MATCH_DIR}/ (trial match {out / SPEC_FILE} --real-from "
        f"{args.real_from} redoes it)"
    )
    return 0
