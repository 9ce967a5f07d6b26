"""Which runs go into one analysis: excluded runs out, sources kept apart unless pooled, the same data twice
flagged (a simulated rig with one protocol, rig and seed gives the same trials every time). Pure: RunData in."""

from __future__ import annotations

from pathlib import Path

from suregrip.errors import InputError
from suregrip.store.record import RunData

KINDS = ("measured", "peer", "simulated", "published")


def by_kind(runs: list[RunData]) -> dict[str, list[RunData]]:
    """Runs grouped by source (measured, peer, simulated, published), in that order, empty groups left out."""
    groups = {k: [r for r in runs if r.kind == k] for k in KINDS}
    return {k: v for k, v in groups.items() if v}


def select_runs(runs: list[RunData], pool: bool, messages: list[str], pooling: list[str],
            excluded: list[str]) -> list[RunData]:
    """Excluded runs out; published values are compared with measurements, never pooled with them; runs of
    other sources (measured, peer, simulated) are analysed apart unless the caller pools them."""
    kept = []
    for r in runs:
        if r.excluded is not None:
            excluded.append(f"{r.path}: whole run excluded ({r.excluded})")
        else:
            kept.append(r)
    runs = kept
    published = [r for r in runs if r.source == "published"]
    measured = [r for r in runs if r.source != "published"]
    if published and measured:
        messages.append(f"{len(published)} published run(s) left out (e.g. {published[0].path}): the papers' values "
                        f"are not pooled with measurements; analyse them on their own (labrun report --compare)")
        runs = measured
    kinds = by_kind(runs)
    if len(kinds) > 1:
        counts = ", ".join(f"{k}: {len(v)}" for k, v in kinds.items())
        if not pool:
            raise InputError(f"runs of different sources given together ({counts}): they are reported apart "
                             f"(labrun report writes one report per source; labrun derive one source at a time) "
                             f"unless --pool")
        pooling.append(f"POOLED on request (--pool): runs of different sources in the same tables ({counts})")
    _flag_same_data(runs, pooling)
    return runs


def _flag_same_data(runs: list[RunData], pooling: list[str]) -> None:
    """Simulated runs of one protocol, rig and seed hold the same data: pooling them doubles n, not evidence."""
    groups: dict[tuple, list[RunData]] = {}
    for r in runs:
        if not r.simulated:
            continue
        proto = r.manifest.get("protocol") if isinstance(r.manifest.get("protocol"), dict) else {}
        rig = r.manifest.get("rig") if isinstance(r.manifest.get("rig"), dict) else {}
        # repr: a damaged manifest may hold a list or a mapping where a seed or a hash belongs
        key = (r.procedure, repr(proto.get("sha256") or r.protocol), repr(rig.get("text") or rig.get("name")),
               repr(r.manifest.get("seed")))
        groups.setdefault(key, []).append(r)
    for (_, _, _, seed), same in groups.items():
        if len(same) > 1:
            names = ", ".join(f"{Path(r.path).parent.name}/{Path(r.path).name}" for r in same)
            pooling.append(f"SAME DATA: {len(same)} simulated runs of {same[0].protocol} with the same protocol, rig "
                           f"and seed {seed} ({names}) are pooled: n counts the same trials {len(same)} times and "
                           f"the SD shrinks; leave all but one out (--exclude RUN)")
