"""The run loop: trial by trial, operator first, devices next, everything recorded before moving on.

Ctrl-C ends the trial in progress as aborted and leaves the run resumable; `labrun resume` reads the
journal, skips every trial that ended, and runs the rest with the same seed and order. Trials that failed
on a device error are redone by `labrun resume --retry-failed`; a device that keeps failing stops the run
after `max_consecutive_errors` trials instead of failing every trial after it.
"""

from __future__ import annotations

import contextlib
import errno
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console

from suregrip.devices.interfaces import DeviceError
from suregrip.devices.operator import NO_TERMINAL, NoAnswer, has_terminal
from suregrip.errors import InputError, SureGripError
from suregrip.protocol.design import Trial, check_seed, expand
from suregrip.runner import provenance
from suregrip.runner.bench import build_bench
from suregrip.runner.events import Observer, Observers
from suregrip.runner.procedures import PROCEDURES, Context, TrialFailed
from suregrip.store.columns import BASE_COLUMNS, COLUMNS
from suregrip.store.folders import is_peer_address
from suregrip.store.run_folder import RunFolder
from suregrip.store.run_lock import RunLock, writer


class RunInterrupted(SureGripError):
    """Ctrl-C: the trial in progress is marked aborted; the run can be resumed."""


@dataclass
class RunOptions:
    """How this process runs trials: who answers the prompts, who watches, what is redone."""

    assume_yes: bool = False
    observers: Sequence[Observer] = ()
    console: Console | None = None
    #: the live display leaves the screen while the operator reads and answers, then comes back
    step_aside: Callable[[], contextlib.AbstractContextManager] = contextlib.nullcontext
    retry_failed: bool = False
    lenient: bool = False


@dataclass
class RunResult:
    folder: RunFolder
    status: str
    n_ok: int
    n_failed: int
    n_total: int
    message: str | None = None    # why a run stopped early, and how to go on


def _fill(text: str | None, condition: dict) -> str | None:
    if not text:
        return None
    try:
        return text.format(**condition)
    except (KeyError, IndexError, ValueError):
        return text


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def asks_operator(model) -> bool:
    """Whether a run of this protocol without --yes may ask the operator (an instruction to confirm, a failed
    trial to retry with on_error: pause, a camera to place at each view of a map): erring on the side of yes."""
    i, p = model.instructions, model.procedure
    return bool(i.setup or i.trial or any(i.on_change.values()) or model.on_error == "pause"
                or (p.kind == "map" and len(p.views) > 1))


def check_operator(model, assume_yes: bool) -> None:
    """Refuse, before anything is written, a run whose operator questions nobody could answer."""
    if not assume_yes and asks_operator(model) and not has_terminal():
        raise InputError(NO_TERMINAL)


def start_run(protocol, rig, results_dir: Path, seed: int | None, options: RunOptions,
              operator_name: str | None = None) -> RunResult:
    check_operator(protocol.model, options.assume_yes)      # no run folder for a run that cannot be operated
    seed = check_seed(seed) if seed is not None else (protocol.model.order.seed or 0)
    try:
        folder = RunFolder.create(results_dir, protocol.model.name)
    except OSError as exc:
        raise InputError(f"{results_dir}: cannot make a run folder there ({exc.strerror}: {exc.filename}); "
                         "give --out a folder you can write to") from None
    sim_roles = rig.model.simulated_roles(protocol.model.procedure.kind, protocol.model.procedure)
    manifest = {
        "protocol": {"name": protocol.model.name, "title": protocol.model.title,
                     "path": str(Path(protocol.path).resolve()), "sha256": protocol.sha256, "text": protocol.text},
        "rig": {"name": rig.model.name, "path": str(Path(rig.path).resolve()), "text": rig.text},
        "gripper": rig.gripper.model_dump(mode="json"),
        "software": provenance.software(),
        **provenance.host(),
        "operator": operator_name or provenance.host()["user"],
        "seed": seed,
        "start": now(),
        "end": None,
        "status": "starting",
        "simulated": bool(sim_roles),
        "simulated_roles": sim_roles,
        "simulation_note": _simulation_note(sim_roles, sim_roles),
        "calibration_note": _calibration_note(protocol.model, sim_roles),
        # settled from the devices' answers once they open; until then (and for a run whose devices never
        # open) by the rig file, as the catalogue and the reporter read it
        "source": "simulated" if sim_roles else ("peer" if peer_roles(rig, protocol.model.procedure) else "measured"),
        "procedure": protocol.model.procedure.kind,
        "n_trials": protocol.model.n_trials(),
    }
    with RunLock(folder.path), _storage_errors(folder):
        folder.write_manifest(manifest)
        folder.append("run_start", seed=seed, n_trials=manifest["n_trials"])
        return continue_run(folder, protocol, rig, seed, options, resuming=False)


def peer_roles(rig, procedure) -> list[str]:
    """The roles the procedure uses whose port or host is where `labrun peer` serves (store.folders)."""
    out = []
    for role in rig.model.used_roles(procedure.kind, procedure):
        cfg = getattr(rig.model, role)
        where = [str(v) for v in (getattr(cfg, "port", None), getattr(cfg, "host", None)) if v is not None]
        if any(is_peer_address(w) for w in where):
            out.append(role)
    return out


def _calibration_note(model, sim_roles: list[str]) -> str | None:
    """A simulated gauge pulled outside the levels it was calibrated on says so in the manifest."""
    if "gauge" not in sim_roles:
        return None
    from suregrip.sim.calibration import protocol_calibration_note

    return protocol_calibration_note(model.factors, model.fixed)


#: what a full disk or a read-only folder raises when the run store writes
_STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOTDIR}


@contextlib.contextmanager
def _storage_errors(folder: RunFolder) -> Iterator[None]:
    """A full disk or a run folder that cannot be written is one line: what failed, and that the run resumes.

    Only errors of the store's own files, or of the kinds a full or read-only disk gives, are turned into
    that line; any other OSError is not the store's and goes on as it is.
    """
    try:
        yield
    except OSError as exc:
        where = Path(exc.filename) if isinstance(exc.filename, str) else None
        ours = where is not None and folder.path.resolve() in (where.resolve(), *where.resolve().parents)
        if not ours and exc.errno not in _STORAGE_ERRNOS:
            raise
        raise InputError(f"{where or folder.path}: cannot write the run ({exc.strerror or exc}); every trial "
                         f"recorded before this is kept: free space or fix permissions, then labrun resume "
                         f"{folder.path}") from None


def _role_sources(rig, kind: str, procedure, devices: dict) -> dict[str, str]:
    """The source of each role the procedure uses: the device's answer (contracts §4.3), and
    "simulated" for a role the rig gives the sim driver whatever it answered."""
    config_sim = set(rig.model.simulated_roles(kind, procedure))
    out = {}
    for role in rig.model.used_roles(kind, procedure):
        answer = devices.get(role)
        source = answer.get("source", "measured") if isinstance(answer, dict) else "measured"
        out[role] = "simulated" if role in config_sim else source
    return out


def run_source(rig, kind: str, procedure, devices: dict) -> str:
    """Where the run's data comes from: simulated if a role it uses is simulated, else peer if one is a peer."""
    sources = set(_role_sources(rig, kind, procedure, devices).values())
    if "simulated" in sources:
        return "simulated"
    return "peer" if "peer" in sources else "measured"


def simulated_roles(rig, kind: str, procedure, devices: dict) -> list[str]:
    """The roles whose data the simulator made: the sim driver's, and a device that says so once open
    (a playback of frames the simulator rendered)."""
    return [role for role, source in _role_sources(rig, kind, procedure, devices).items() if source == "simulated"]


def _simulation_note(sim_roles: list[str], config_sim: list[str]) -> str | None:
    """What the manifest says of simulated data: the sim drivers' models, and replayed simulator frames."""
    parts = []
    if config_sim:
        parts.append(f"simulated {', '.join(config_sim)}: pull forces are calibrated on the published means of "
                     "paper 000 (Tables I, II, Sec. V-D) with trial-to-trial scatter, scenes are rendered")
    replayed = [r for r in sim_roles if r not in config_sim]
    if replayed:
        parts.append(f"{', '.join(replayed)} replays frames SureGrip's simulator rendered")
    return "; ".join(parts) + "; they are not measurements" if parts else None


def _open_bench(folder: RunFolder, rig, seed: int, options: RunOptions, resuming: bool):
    """The devices; or, when they cannot open, one line — and a new run's manifest says it never started."""
    try:
        return build_bench(rig, seed, options.assume_yes, options.console)
    except SureGripError as exc:
        if resuming:
            folder.append("resume_failed", error=str(exc))
            raise InputError(f"{exc} (the run is as it was; fix it, then labrun resume {folder.path})") from None
        folder.update_manifest(status="failed_to_start", error=str(exc), end=now())
        folder.append("run_failed_to_start", error=str(exc))
        raise InputError(f"{exc} (the run did not start: {folder.path} holds no trial; fix it and run "
                         "the protocol again)") from None


def _done(folder: RunFolder, options: RunOptions) -> dict[int, list[dict]]:
    """The trials the journal has ended that this run will not redo (a failed one is redone with retry_failed)."""
    done = folder.finished_rows_all(options.lenient)
    if options.retry_failed:
        done = {t: rows for t, rows in done.items() if rows[0].get("status") != "failed"}
    return done


def check_resume_operator(folder: RunFolder, protocol, seed: int, options: RunOptions) -> None:
    """check_operator for a resume that has trials left to run (one that only finishes the run asks nothing)."""
    done = _done(folder, options)
    if any(t.trial not in done for t in expand(protocol.model, seed)):
        check_operator(protocol.model, options.assume_yes)


def continue_run(folder: RunFolder, protocol, rig, seed: int, options: RunOptions, resuming: bool) -> RunResult:
    """The trials the journal has not ended (and the failed ones with retry_failed), then the run's end.
    `resuming`: a bench that cannot open leaves the run as it was, instead of marking it failed_to_start."""
    model = protocol.model
    trials = expand(model, seed)
    kind = model.procedure.kind
    columns = BASE_COLUMNS + [c for c in COLUMNS[kind]]
    columns += [f for f in list(model.factors) + list(model.fixed) if f not in columns]
    done = _done(folder, options)
    bench = _open_bench(folder, rig, seed, options, resuming)
    op = bench.operator
    op.step_aside = options.step_aside
    observe = Observers(options.observers, warn=op.note)
    op.on_note = lambda text: observe({"event": "note", "text": text})   # a device error reaches the live views
    me = writer()                         # pid and host of this process; the heartbeat is its last trial
    devices = bench.identities()
    source = run_source(rig, kind, model.procedure, devices)
    sim_roles = simulated_roles(rig, kind, model.procedure, devices)
    note = _simulation_note(sim_roles, rig.model.simulated_roles(kind, model.procedure))
    folder.update_manifest(status="running", devices=devices, source=source, simulated=bool(sim_roles),
                           simulated_roles=sim_roles, simulation_note=note, writer={**me, "heartbeat": None})
    todo = [t for t in trials if t.trial not in done]
    observe({"event": "run", "name": model.name, "title": model.title, "procedure": kind, "n_trials": len(trials),
             "factors": {k: list(v) for k, v in model.factors.items()}, "folder": str(folder.path),
             "source": source, "done": [r for rs in done.values() for r in rs]})
    if not todo:
        bench.close()
        return _finish(folder, done, columns, len(trials), observe)
    _write_table(folder, done, columns)   # the table as the journal has it (a crash can leave it a trial behind)
    previous: dict | None = None
    device_errors = 0                     # trials in a row that failed on a device
    try:
        if model.instructions.setup and not done:
            try:
                op.confirm(_fill(model.instructions.setup, {}) or "")
            except (KeyboardInterrupt, NoAnswer) as exc:
                return _left(folder, done, len(trials), observe, exc, "before trial 1")
        for trial in todo:
            cond = trial.condition(model)
            try:
                observe({"event": "trial_start", "trial": trial.trial, "rep": trial.rep, "factors": trial.factors,
                         "n_trials": len(trials)})
                go, previous = _instruct(op, model, trial, cond, previous)
                skipped = not go
                if skipped:
                    rows, device_failed = _skipped(folder, trial, cond), False
                else:
                    rows, device_failed = _run_trial(folder, bench, rig, model, trial, cond, observe)
                folder.append("trial_end", trial=trial.trial, rows=rows, row=rows[0])
                done[trial.trial] = rows
                if not folder.append_trials(rows):
                    _write_table(folder, done, columns)
                folder.update_manifest(writer={**me, "heartbeat": now()})
            except (KeyboardInterrupt, NoAnswer) as exc:
                # whatever this trial had reached, it counts as not done; resume runs it again
                folder.append("trial_end", trial=trial.trial, row={"trial": trial.trial, "status": "aborted"})
                done.pop(trial.trial, None)
                _write_table(folder, done, columns)
                return _left(folder, done, len(trials), observe, exc, f"at trial {trial.trial}")
            observe({"event": "trial_end", "trial": trial.trial, "status": rows[0]["status"], "rows": rows})
            device_errors = device_errors + 1 if device_failed else 0
            if rows[0]["status"] == "failed" and model.on_error == "abort" and not skipped:
                op.note(f"trial {trial.trial} failed ({rows[0]['error']}); on_error: abort")
                return _stop(folder, done, len(trials), "aborted", observe,
                             f"stopped at trial {trial.trial} (on_error: abort); redo it and the rest with: "
                             f"labrun resume {folder.path} --retry-failed")
            if device_errors >= model.max_consecutive_errors:
                return _stop(folder, done, len(trials), "stopped", observe,
                             f"stopped after {device_errors} trials in a row failed on a device "
                             f"({rows[0]['error']}); nothing recorded is lost: fix the device, then "
                             f"labrun resume {folder.path} --retry-failed")
    finally:
        bench.close()
    return _finish(folder, done, columns, len(trials), observe)


#: the error of a trial the operator skipped at its prompt (recorded as failed: --retry-failed runs it later)
SKIPPED = "skipped by the operator at the prompt"


def _instruct(op, model, trial: Trial, cond: dict, previous: dict | None) -> tuple[bool, dict | None]:
    """The trial's instructions, each confirmed: whether to run it (s at a prompt skips it), and the condition
    the rig is now set up for (a change the operator skipped was not made: the next trial asks for it again)."""
    for factor, text in model.instructions.on_change.items():
        if previous is None or previous.get(factor) != cond.get(factor):
            if not op.confirm(_fill(text, cond) or ""):
                return False, previous
    if model.instructions.trial and not op.assume_yes:   # with --yes the live view says it already
        return op.confirm(_fill(model.instructions.trial, cond) or ""), cond
    return True, cond


def _skipped(folder: RunFolder, trial: Trial, cond: dict) -> list[dict]:
    folder.append("trial_start", trial=trial.trial, rep=trial.rep, factors=trial.factors)
    return [{"trial": trial.trial, "rep": trial.rep, **cond, "status": "failed", "error": SKIPPED}]


def _left(folder: RunFolder, done: dict, n_total: int, observe: Observers, exc: BaseException,
          where: str) -> RunResult:
    """Ctrl-C (RunInterrupted, exit 130) or Ctrl-D (the run ends aborted, exit 1) at a prompt or mid-trial: the
    run is marked aborted and says how to go on; every trial recorded before is kept."""
    hint = f"nothing recorded is lost. Continue with: labrun resume {folder.path}"
    if isinstance(exc, KeyboardInterrupt):
        folder.update_manifest(status="aborted", end=now())
        raise RunInterrupted(f"interrupted {where}; {hint}") from None
    # Ctrl-D: _stop marks the manifest aborted itself
    return _stop(folder, done, n_total, "aborted", observe, f"stopped {where}: {exc}; {hint}")


def _run_trial(folder, bench, rig, model, trial: Trial, cond: dict, observe: Observers) -> tuple[list[dict], bool]:
    """The trial's rows, and whether it failed on a device (not on its result)."""
    base = {"trial": trial.trial, "rep": trial.rep, **cond}
    folder.append("trial_start", trial=trial.trial, rep=trial.rep, factors=trial.factors)
    if bench.world is not None:
        bench.world.stage(trial.trial, cond, model.procedure)
        if rig.model.pace_s:
            time.sleep(rig.model.pace_s)
    ctx = Context(bench, folder, rig.gripper, model.procedure, trial.trial, cond,
                  live=lambda text: observe({"event": "live", "trial": trial.trial, "text": text}), observe=observe)
    attempts = 0
    while True:
        attempts += 1
        try:
            rows = PROCEDURES[model.procedure.kind](ctx)
            return [{**base, **r, "status": "ok", "error": None} for r in rows], False
        except TrialFailed as exc:
            return [{**base, "status": "failed", "error": str(exc)}], False
        except (DeviceError, InputError) as exc:
            folder.append("trial_error", trial=trial.trial, attempt=attempts, error=str(exc))
            if model.on_error == "pause" and attempts == 1 and not bench.operator.assume_yes:
                if bench.operator.confirm(f"trial {trial.trial}: {exc}. Fix it and press Enter to retry"):
                    continue
            bench.operator.note(f"trial {trial.trial} failed: {exc}")
            return [{**base, "status": "failed", "error": str(exc)}], True


def _write_table(folder: RunFolder, done: dict[int, list[dict]], columns: list[str]) -> None:
    """trials.csv from the finished trials held in memory (the journal is read once, at the start)."""
    folder.write_trials([r for rs in done.values() for r in rs], columns)


def _summary(folder: RunFolder, done: dict, n_total: int, status: str, message: str | None = None) -> RunResult:
    n_failed = sum(1 for rs in done.values() if rs[0].get("status") == "failed")
    return RunResult(folder, status, len(done) - n_failed, n_failed, n_total, message)


def _stop(folder: RunFolder, done: dict, n_total: int, status: str, observe: Observers, message: str) -> RunResult:
    folder.update_manifest(status=status, end=now(), stop_reason=message)
    folder.append("run_stop", status=status, reason=message)
    result = _summary(folder, done, n_total, status, message)
    observe({"event": "run_end", "status": status, "n_ok": result.n_ok, "n_failed": result.n_failed,
             "n_total": n_total})
    return result


def _finish(folder: RunFolder, done: dict, columns: list[str], n_total: int, observe: Observers) -> RunResult:
    _write_table(folder, done, columns)
    folder.update_manifest(status="complete", end=now(), stop_reason=None)
    folder.append("run_end", status="complete")
    result = _summary(folder, done, n_total, "complete")
    if result.n_failed:
        result.message = (f"{result.n_failed} trial(s) failed; redo them with: labrun resume {folder.path} "
                          "--retry-failed")
    observe({"event": "run_end", "status": "complete", "n_ok": result.n_ok, "n_failed": result.n_failed,
             "n_total": n_total})
    return result
