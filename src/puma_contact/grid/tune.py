"""`tune`: equal-effort tuning of one controller's gains, on Optuna (seeded TPE).

The study lives in an SQLite file in the output folder, so `--resume` continues it. The
client asks the sampler for the trials, one round of `jobs` at a time (each trial runs as
soon as it is asked), and tells their results in trial order, every ask after the previous
round's tells: the trials then depend on the seed and `jobs` alone, not on which worker
finished first, and the local pool and a Dask cluster give the same study. Workers run
each trial in-process through the library (one worker keeps its compiled loop and MuJoCo
across trials). The sampler is saved before each round, so a study
stopped by a signal resumes as if it had never stopped: the trials the stop cut short are
kept as `interrupted` (not counted in the budget) and their round is asked again.
"""

from __future__ import annotations

import math
import pickle
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from puma_contact import settings as settings_mod
from puma_contact.experiment.loop import Experiment
from puma_contact.experiment.runner import run_recorded
from puma_contact.grid.backends import (
    METRIC_KEYS,
    GridInterrupted,
    check_stop,
    dask_client,
    fmt,
    rows_to_csv,
    stop_workers,
    worker_pool,
    write_atomic,
)
from puma_contact.interfaces import StopRequest
from puma_contact.recording.outputs import write_new
from puma_contact.recording.recorder import settings_hash
from puma_contact.settings import GainRange, Settings, SettingsError

STUDY_FILE, SAMPLER_FILE, TRIALS_CSV, BEST_TOML, BEST_MCAP = "study.db", "sampler.pkl", "trials.csv", "best", "best"
STUDY_NAME = "tune"
INTERRUPTED = "interrupted"
POLL = 0.05  # s between looks at a round's futures (and at a stop request)


@dataclass(frozen=True)
class TuneOptions:
    """A tune: the controller's base settings, its search space and how the trials run."""

    base: Settings  # resolved: the controller, the duration, the config and --set
    space: tuple[GainRange, ...]
    trials: int
    objective: str = "i_rse"
    seed: int = 0
    jobs: int = 1
    backend: str = "local"
    scheduler: str | None = None
    record: str = "metrics"

    def identity(self) -> dict[str, Any]:
        """What a resumed study must share with the one it continues."""
        return {
            "controller": self.base["controller"],
            "objective": self.objective,
            "seed": self.seed,
            "settings_hash": settings_hash(self.base),
            "search space": [[g.key, g.low, g.high] for g in self.space],
        }

    def check(self) -> None:
        """Every trial's settings are valid: those at both ends of the ranges are."""
        for end in ("low", "high"):
            try:
                settings_mod.validate(self.trial_settings({g.key: getattr(g, end) for g in self.space}))
            except SettingsError as exc:
                raise SettingsError(f"the search space's {end} ends give {exc}") from None

    def trial_settings(self, factors: dict[str, float]) -> Settings:
        """The base settings with each gain scaled by its factor (a fixed gain by its low)."""
        flat = settings_mod.flatten(self.base)
        overrides = {g.key: settings_mod.scaled(flat[g.key], factors.get(g.key, g.low)) for g in self.space}
        return settings_mod.merge(self.base, overrides, flat)


def run_trial(settings: Settings, path: Path | None) -> dict[str, Any]:
    """Worker: one trial's run (recorded to `path` if given); its status, reason, metrics, wall time."""
    if StopRequest.signal_name:  # a queued trial reached a worker after the stop
        raise GridInterrupted(StopRequest.signal_name)
    start = time.perf_counter()
    if path is None:
        result = Experiment(settings).simulate(keep_rows=False)
    else:
        result = run_recorded(settings, path, force=True)
    row: dict[str, Any] = {"status": result.status, "reason": result.reason}
    row.update({k: result.metrics[k] for k in METRIC_KEYS})
    row["sim_time"] = result.sim_time  # a failed trial's metrics cover this much
    row["wall_time"] = time.perf_counter() - start
    return row


def _verdict(row: dict[str, Any], objective: str) -> tuple[str, str]:
    """A finished run's trial status and reason: a fault, a lost contact or no value fails it."""
    if row["status"] != "completed":
        return row["status"], row["reason"]
    if row["contact_lost"] is True:
        return "contact_lost", f"contact lost for {row['contact_lost_time']:.3f} s"
    value = row[objective]
    if not (isinstance(value, float | int) and math.isfinite(value)):
        return "failed", f"{objective} is {value}"
    return "completed", ""


class _InProcess:
    """jobs = 1: each trial runs here, in the client."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:
            future.set_exception(exc)
        return future

    def stop(self) -> None:
        pass

    def close(self) -> None:
        pass


class _LocalPool:
    """A process pool kept for the whole study: its workers keep the compiled loop."""

    def __init__(self, jobs: int) -> None:
        self.pool = worker_pool(jobs)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        return self.pool.submit(fn, *args)

    def stop(self) -> None:
        stop_workers(self.pool)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class _DaskPool:
    def __init__(self, scheduler: str) -> None:
        self.client, self.cluster = dask_client(scheduler)
        self.futures: list[Any] = []

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        future = self.client.submit(fn, *args, pure=False)  # no retries: as for compare
        self.futures.append(future)
        return future

    def stop(self) -> None:
        self.client.cancel(self.futures)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _pool(options: TuneOptions) -> _InProcess | _LocalPool | _DaskPool:
    if options.backend == "dask":
        return _DaskPool(options.scheduler or "local:2")
    return _LocalPool(options.jobs) if options.jobs > 1 else _InProcess()


def _outcome(future: Any) -> dict[str, Any] | None:
    """A done future's row; a crashed or killed worker's trial is 'lost'; None if it never ran."""
    try:
        return future.result()
    except GridInterrupted:
        return None
    except Exception as exc:  # CancelledError, KilledWorker and the like
        if type(exc).__name__ == "CancelledError":
            return None
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return {"status": "lost", "reason": reason, **dict.fromkeys((*METRIC_KEYS, "sim_time", "wall_time"), math.nan)}


@dataclass
class TuneResult:
    rows: list[dict[str, Any]]  # every trial of the study, in trial order
    best: dict[str, Any] | None  # the best completed trial's row
    files: list[Path]


def _storage(path: Path):
    """The study's SQLite file, in WAL mode without an fsync per commit: a trial's dozen
    commits then cost microseconds, not tens of milliseconds each; a killed client still
    loses nothing (only a power cut can take the last commits)."""
    import optuna
    from sqlalchemy import event

    storage = optuna.storages.RDBStorage(f"sqlite:///{path.resolve()}")

    def pragmas(connection, _record) -> None:
        cursor = connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    event.listen(storage.engine, "connect", pragmas)
    storage.engine.dispose()  # the connection opened before the listener is dropped
    return storage


def _open_study(options: TuneOptions, folder: Path, resume: bool):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = _storage(folder / STUDY_FILE)
    identity = options.identity()
    if resume:
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
        stored = study.user_attrs.get("identity", {})
        for key, value in identity.items():
            if stored.get(key) != value:
                raise SettingsError(
                    f"--resume: the study in {folder} has another {key} ({stored.get(key)!r}, not {value!r})"
                )
        for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            storage.set_trial_user_attr(trial._trial_id, "status", INTERRUPTED)  # a killed client's round
            study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
    else:
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage, direction="minimize")
        study.set_user_attr("identity", identity)
    return study


def _load_sampler(options: TuneOptions, folder: Path):
    import optuna

    path = folder / SAMPLER_FILE
    if path.exists():
        with path.open("rb") as f:
            return pickle.load(f)
    return optuna.samplers.TPESampler(seed=options.seed)


def _finished(study) -> int:
    """Trials that count against the budget: every trial that ran to its end, failed or not."""
    return sum(t.user_attrs.get("status") not in (None, INTERRUPTED) for t in study.get_trials(deepcopy=False))


def run_tune(
    options: TuneOptions,
    folder: Path,
    resume: bool = False,
    report: Callable[[str], None] = print,
    command: str = "puma-contact tune",
) -> TuneResult:
    """Run (or continue) the study in `folder` until `options.trials` trials have finished,
    then write trials.csv, best.toml (and best.mcap with record=metrics) and the figures.

    A signal stops the round in progress (its trials are kept as interrupted), writes
    trials.csv and raises GridInterrupted; the study stays resumable."""
    import optuna

    study = _open_study(options, folder, resume)
    free = [g for g in options.space if not g.fixed]
    distributions = {g.key: optuna.distributions.FloatDistribution(g.low, g.high, log=True) for g in free}
    if options.record == "full":
        (folder / "trials").mkdir(exist_ok=True)
    study.sampler = _load_sampler(options, folder)
    pool = _pool(options)
    try:
        while (done := _finished(study)) < options.trials:
            check_stop()
            # Saved before the round's asks: a resumed study asks a stopped round again.
            write_new(folder / SAMPLER_FILE, pickle.dumps(study.sampler), replace=True)
            _run_round(study, distributions, min(options.jobs, options.trials - done), options, folder, pool, report)
    except GridInterrupted:
        _write_trials(study, options, folder)
        raise
    finally:
        pool.close()
    return _finish(study, options, folder, command, report)


def _run_round(
    study, distributions: dict, size: int, options: TuneOptions, folder: Path, pool, report: Callable[[str], None]
) -> None:
    """Ask `size` trials, each submitted as soon as it is asked (a worker runs it while the
    sampler asks the next), and tell them in trial order, each as soon as it and those before
    it are back. The asks and tells keep their order (every ask after the previous round's
    tells), so the trials are those of asking the whole round first."""
    asked: list = []
    futures: list = []
    told = 0
    try:
        for _ in range(size):
            trial = study.ask(distributions)
            settings = options.trial_settings(trial.params)
            path = folder / "trials" / f"trial_{trial.number:04d}.mcap" if options.record == "full" else None
            trial.set_user_attr("settings", {g.key: settings_mod.flatten(settings)[g.key] for g in options.space})
            future = pool.submit(run_trial, settings, path)
            asked.append(trial)
            futures.append(future)
        while told < size:
            if futures[told].done():
                _tell(study, asked[told], futures[told], options, report)
                told += 1
                continue
            time.sleep(POLL)
            check_stop()
    except GridInterrupted:
        pool.stop()
        raise
    finally:
        # A stop: the trials not yet told are told now (a stopped trial is interrupted).
        for trial, future in list(zip(asked, futures, strict=True))[told:]:
            _tell(study, trial, future, options, report)


def _tell(study, trial, future: Any, options: TuneOptions, report: Callable[[str], None]) -> None:
    import optuna

    row = _outcome(future) if future.done() else None
    if row is None or row["status"] == INTERRUPTED or (StopRequest.signal_name and row["status"] == "lost"):
        trial.set_user_attr("status", INTERRUPTED)
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        return
    row["status"], row["reason"] = _verdict(row, options.objective)
    trial.set_user_attr("status", row["status"])
    trial.set_user_attr("result", row)  # one commit for the metrics
    if row["status"] == "completed":
        study.tell(trial, float(row[options.objective]))
    else:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
    report(_progress_line(study, trial.number, row, options))


def _progress_line(study, number: int, row: dict[str, Any], options: TuneOptions) -> str:
    import optuna

    done = _finished(study)
    text = f"trial {number}: {row['status']}"
    text += f" ({row['reason']})" if row["reason"] else f", {options.objective} {fmt(row[options.objective])}"
    text += f", {row['wall_time']:.2f} s ({done} of {options.trials} done)"
    completed = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if completed:
        best = min(completed, key=lambda t: (t.value, t.number))
        text += f"; best {options.objective} {fmt(best.value)} (trial {best.number})"
    return text


def _rows(study, options: TuneOptions) -> list[dict[str, Any]]:
    """One row per trial: number, status, reason, objective, the gains, the metrics, wall time."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        a = dict(t.user_attrs.get("result", {}), settings=t.user_attrs["settings"])
        row: dict[str, Any] = {"trial": t.number, "status": a.get("status", INTERRUPTED), "reason": a.get("reason", "")}
        row["objective"] = math.nan if t.value is None else t.value  # as told to the sampler: none if failed
        row.update({g.key: settings_mod.toml_value(a["settings"][g.key]) for g in options.space})
        row.update({f"{g.key}_factor": t.params.get(g.key, g.low) for g in options.space})
        row.update({k: a.get(k, math.nan) for k in (*METRIC_KEYS, "sim_time", "wall_time")})
        rows.append(row)
    return rows


def _write_trials(study, options: TuneOptions, folder: Path) -> list[dict[str, Any]]:
    rows = _rows(study, options)
    if rows:
        write_atomic(folder / TRIALS_CSV, rows_to_csv(rows))
    return rows


def experiment_file(settings: Settings) -> Settings:
    """The settings as an experiment file: scenario, preset and every value that differs from
    what those two give (a full dump would pin the scenario's values in every scenario)."""
    chosen = {"scenario": settings["scenario"], "preset": settings["preset"]}
    plain = settings_mod.flatten(settings_mod.resolve(overrides=chosen))
    own = {k: v for k, v in settings_mod.flatten(settings).items() if k in chosen or (k != "config" and v != plain[k])}
    return settings_mod.unflatten(own)


def _same(a: Any, b: Any) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _finish(study, options: TuneOptions, folder: Path, command: str, report: Callable[[str], None]) -> TuneResult:
    import optuna

    from puma_contact.grid.figures import tune_figures

    rows = _write_trials(study, options, folder)
    files = [folder / TRIALS_CSV]
    completed = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    best = None
    if completed:
        trial = min(completed, key=lambda t: (t.value, t.number))
        best = rows[trial.number]
        settings = options.trial_settings(trial.params)
        header = (
            f"# puma-contact tune: the best of {_finished(study)} trials of {options.base['controller']}"
            f" (trial {trial.number}, {options.objective} = {trial.value!r}).\n"
            f"# {command}\n# Run it again with: puma-contact run --config {folder / BEST_TOML}.toml\n"
            "# The settings that differ from the defaults with this scenario and preset: so a compare of\n"
            "# other scenarios with --config gets their own values for the rest.\n"
        )
        write_atomic(folder / f"{BEST_TOML}.toml", header + settings_mod.to_toml(experiment_file(settings)))
        files.append(folder / f"{BEST_TOML}.toml")
        if options.record == "metrics":
            again = run_trial(settings, folder / f"{BEST_MCAP}.mcap")
            files.append(folder / f"{BEST_MCAP}.mcap")
            same = all(_same(again[k], trial.user_attrs["result"][k]) for k in METRIC_KEYS)
            report(
                f"{BEST_MCAP}.mcap: trial {trial.number} run again and recorded; "
                + ("its metrics are the trial's" if same else "WARNING: its metrics differ from the trial's")
            )
    files += tune_figures(rows, options.space, options.objective, folder, options.base, command)
    return TuneResult(rows, best, files)
