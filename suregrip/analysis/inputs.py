"""The inputs of the thresholds (robot mass, gravity, supporting limbs, safety factor): the protocol's
`analysis:` block (from the protocol text kept in the manifest), else the manifest's own, else the paper's."""

from __future__ import annotations

import math

import yaml

from suregrip.analysis import thresholds as TH
from suregrip.errors import InputError
from suregrip.store.record import RunData

INPUT_KEYS = ("robot_mass_kg", "gravity_m_s2", "supporting_limbs", "safety_factor")


def _analysis_block(run: RunData, messages: list[str]) -> dict | None:
    """The protocol's `analysis:` block (from the protocol text in the manifest), else the manifest's own."""
    proto = run.manifest.get("protocol")
    text = proto.get("text") if isinstance(proto, dict) else None
    if isinstance(text, str) and text.strip():
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            messages.append(f"{run.path}: protocol text in the manifest is not YAML ({str(exc).splitlines()[0]}); "
                            f"its analysis inputs are ignored")
            doc = None
        if isinstance(doc, dict) and doc.get("analysis") is not None:
            return _check_block(run, doc["analysis"], "protocol analysis", messages)
    if run.manifest.get("analysis") is not None:
        return _check_block(run, run.manifest["analysis"], "manifest analysis", messages)
    return None


def _check_block(run: RunData, block: object, where: str, messages: list[str]) -> dict:
    if not isinstance(block, dict):
        raise InputError(f"{run.path}: {where} block is not a mapping (give {', '.join(INPUT_KEYS)})")
    extra = sorted(set(block) - set(INPUT_KEYS))
    if extra:
        messages.append(f"{run.path}: {where} keys {', '.join(extra)} are not used (known: {', '.join(INPUT_KEYS)})")
    out = {}
    for k in INPUT_KEYS:
        if k not in block:
            continue
        v = block[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise InputError(f"{run.path}: {where}.{k} = {v!r}; expected a positive number")
        out[k] = float(v)
    return out


def threshold_inputs(runs: list[RunData], safety_factor: float | None, messages: list[str]) -> dict:
    ordered = sorted(runs, key=lambda r: (r.procedure != "pull", str(r.path)))
    found = [(r, b) for r in ordered if (b := _analysis_block(r, messages))]
    inputs = dict(TH.DEFAULT_INPUTS)
    source = "defaults (paper 000, Sec. V-A)"
    if found:
        run, block = found[0]
        inputs.update(block)
        source = f"analysis block of {run.path}"
        others = [r for r, b in found[1:] if b != block]
        if others:
            messages.append(f"runs disagree on the analysis inputs; using those of {run.path} "
                            f"(not those of {others[0].path})")
        missing = [k for k in INPUT_KEYS if k not in block]
        if missing:
            source += f" (defaults for {', '.join(missing)})"
    if safety_factor is not None:
        if isinstance(safety_factor, bool) or not math.isfinite(float(safety_factor)) or safety_factor <= 0:
            raise InputError(f"safety factor {safety_factor!r}: expected a positive number")
        inputs["safety_factor"] = float(safety_factor)
        source += "; safety factor given by the caller"
    inputs["source"] = source
    return inputs
