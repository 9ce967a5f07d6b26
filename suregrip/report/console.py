"""Readable console tables for people at the rig (rich)."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table
from rich.text import Text

from suregrip.report.printable import printable


def _fmt(v: list | None, nd: int = 1) -> str:
    return "-" if v is None else "(" + ", ".join(f"{x:.{nd}f}" if x is not None else "?" for x in v) + ")"


def _slope_cell(f: dict) -> str:
    """A finger's slope in whole degrees; '-' no contact, '?' a contact the camera did not observe (no slope)."""
    if not f["contact"]:
        return "-"
    if not f["observed"] or f["slope_deg"] is None:
        return "?"
    return f"{round(f['slope_deg']):d}"      # an int: never '-0'


def print_detection(result: dict, source: Path, thresholds, map_file: bool = False) -> None:
    """The `labrun detect --table` view. On the wall-map path (a map file, a posed oblique frame, a cloud) areas
    are map cells and the title gives the map's grid; a map file's virtual camera distance is not a wall depth."""
    console = Console(width=max(Console().width, 132))
    holds = result["handholds"]
    what = ("map (made from frames SureGrip's simulator rendered" if map_file
            else "frame (rendered by SureGrip's simulator")
    made = f"SIMULATED {what}, not measured): " if result.get("simulated") else ""
    grid = result.get("wall_map")
    where = []
    if not (map_file and grid):
        where.append(f"wall at {result['wall_depth_mm']:.0f} mm")
    if grid:
        where.append(f"wall map of {grid['cols']} x {grid['rows']} cells of {grid['cell_mm']:g} mm")
    title = (f"{made}{source}: {', '.join(where)}, {len(holds)} handhold(s); "
             f"suitable = GR >= {thresholds.GR_min:g} and f_u >= {thresholds.f_u_min}, "
             f"θ_s >= {thresholds.theta_s_min_deg:g}°")
    table = Table(title=title, title_justify="left")
    frame = "world" if holds and holds[0]["centroid_world_mm"] is not None else "camera"
    area = "area cells" if grid else "area px"
    for col in ("id", f"{frame} (x, y, z) mm", area, "GR", "f_u", "verdict",
                "qualifying fingers", "slopes f1..f10 (°)"):
        table.add_column(col, justify="right" if col in ("id", area, "GR", "f_u") else "left")
    for h in holds:
        q = [str(f["finger"]) for f in h["fingers"] if f["qualifies"]]
        table.add_row(
            str(h["id"]), _fmt(h[f"centroid_{frame}_mm"]), str(h["area_px"]),
            f"{h['GR']:.1f}", str(h["f_u"]), "[green]suitable[/]" if h["suitable"] else "[red]unsuitable[/]",
            ",".join(q) or "none", " ".join(_slope_cell(f) for f in h["fingers"]),
        )
    console.print(table)
    console.print("slopes: '-' no contact; '?' a contact the camera did not observe (no slope measured); "
                  "neither qualifies.")


def plain(value: object) -> Text:
    """A table cell of data or device text as it is: no rich markup ('[x]' stays), control characters as U+FFFD."""
    return Text(printable(str(value)))


def print_frame(title: str, df, note: str | None = None) -> None:
    """A DataFrame as a rich table, numbers to two decimals: as wide as the terminal (a line wider than it would
    wrap into the next and break the table's frame), at least 100 columns into a file or a pipe."""
    probe = Console()
    console = probe if probe.is_terminal else Console(width=max(probe.width, 100))
    table = Table(title=title, title_justify="left")
    for col in df.columns:
        table.add_column(str(col), justify="right")
    for row in df.itertuples(index=False):
        table.add_row(*[f"{v:.2f}" if isinstance(v, float) else plain(v) for v in row])
    console.print(table)
    if note:
        console.print(note)


def print_rig_check(result: dict) -> None:
    """One row per device: who answered and what it read."""
    console = Console(width=max(Console().width, 120))
    # where each device's data comes from, by who answered (a rig mixes them: a peer gauge, a
    # simulated limb); "-" for a device that did not answer
    table = Table(title=f"rig {result['rig']}", title_justify="left")
    for col in ("role", "driver", "ok", "source", "identity", "reading"):
        table.add_column(col)
    for d in result["devices"]:
        reading = ", ".join(f"{k} {v}" for k, v in d["reading"].items()) if d["ok"] else d["error"]
        table.add_row(d["role"], d["driver"], "[green]yes[/]" if d["ok"] else "[red]no[/]",
                      d.get("source") or "-", plain(d["identity"] or "-"), plain(reading))
    console.print(table)
