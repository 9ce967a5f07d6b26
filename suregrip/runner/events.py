"""What a run tells whoever watches it live (the terminal view, the browser page): small dicts, never waited on.

Every event is a JSON-able dict with an ``"event"`` key (docs/contracts.md §4.12):

- ``run``: ``name, title, procedure, n_trials, factors {name: [levels]}, folder, source, done [rows]``
- ``trial_start``: ``trial, rep, factors, n_trials``
- ``force``: ``trial, t_s, force_N`` (each gauge reading of a pull)
- ``w``: ``trial, t_s, W, decision`` (each grip-state sample; ``decision`` null until one is made)
- ``frame``: ``trial, depth, handholds[, relief]`` (paths of a stored depth frame and of what detection found on it;
  ``relief: true`` when the frame is a terrain map's relief, mm above the wall, higher nearer)
- ``live``: ``trial, text`` (what the running trial is doing, e.g. "view 2/3 captured")
- ``trial_end``: ``trial, status, rows``
- ``note``: ``text`` (what the operator is told, e.g. a device error; at any point of the run)
- ``run_end``: ``status, n_ok, n_failed, n_total``

The journal stays the record; these are only for eyes. An observer that raises is dropped (with one note on
the console), so a broken watcher can never stop or slow a run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

Observer = Callable[[dict], None]


class Observers:
    """Fan-out of run events to watchers; a watcher that fails is dropped, the run goes on."""

    def __init__(self, observers: Iterable[Observer] = (), warn: Callable[[str], None] | None = None) -> None:
        self._observers = list(observers)
        self._warn = warn

    def __call__(self, event: dict) -> None:
        for obs in list(self._observers):
            try:
                obs(event)
            except Exception as exc:  # noqa: BLE001 - a watcher must never end a run
                self._observers.remove(obs)
                if self._warn is not None:
                    self._warn(f"live view stopped ({type(exc).__name__}: {exc}); the run goes on")
