"""`labrun report`, `derive`, `runs`, `note` and `exclude`: what the run folders hold, read back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from suregrip.cli.app import app
from suregrip.cli.writing import writing
from suregrip.errors import InputError
from suregrip.output_paths import output_folder


def _load_for_analysis(results: list[Path], exclude: list[Path] | None):
    """Run folders found under `results`, with the runs given by --exclude marked as left out."""
    from suregrip.store.reading import load_runs

    runs = load_runs(results)
    for ex in exclude or []:
        target = Path(ex).resolve()
        hit = [r for r in runs if Path(r.path).resolve() == target]
        if not hit:
            raise InputError(f"--exclude {ex}: not one of the run folders given (give a run folder's path)")
        for r in hit:
            r.excluded = r.excluded or "--exclude on the command line"
    return runs


@app.command()
def report(
    results: Annotated[list[Path], typer.Argument(help="Run folders, or folders of them (e.g. results/).")],
    out: Annotated[Path | None, typer.Option(help="Report folder (default: reports/<first result's name>).")]
    = None,
    format: Annotated[str, typer.Option("--format", help="Comma list of html, pdf, tex.")] = "html,pdf,tex",
    compare: Annotated[Path | None, typer.Option(help="Published or earlier results to show beside these.")]
    = None,
    safety_factor: Annotated[float | None, typer.Option(help="Override the protocols' safety factor.")] = None,
    pool: Annotated[bool, typer.Option("--pool", help="Pool runs of different sources (measured, peer, "
                                       "simulated) in one report instead of one report per source.")] = False,
    exclude: Annotated[list[Path] | None, typer.Option("--exclude", help="Leave this run folder out "
                                                       "(repeatable).")] = None,
) -> None:
    """Regenerate Tables I-IV, the thresholds and the figures from run folders (HTML, PDF, LaTeX)."""
    from suregrip.analysis.analyse import analyse, by_kind
    from suregrip.report.writer import write_report
    from suregrip.store.reading import load_runs

    formats = {f.strip().lower() for f in format.split(",") if f.strip()}
    unknown = formats - {"html", "pdf", "tex"}
    if unknown or not formats:
        raise InputError(f"--format {format!r}: choose from html, pdf, tex (comma separated)")
    target = output_folder(out or Path("reports") / (results[0].resolve().name or "report"), "--out")
    runs = _load_for_analysis(results, exclude)
    other = analyse(load_runs([compare])) if compare is not None else None
    kept = [r for r in runs if r.excluded is None and r.source != "published"] or runs
    groups = by_kind(kept)
    if pool or len(groups) <= 1:
        jobs = [(target, runs)]
    else:
        typer.echo(f"runs of {len(groups)} sources ({', '.join(groups)}): one report each (--pool pools them)",
                   err=True)
        jobs = [(target / kind, group + [r for r in runs if r.excluded is not None and r.kind == kind])
                for kind, group in groups.items()]
    for folder, group in jobs:
        result = analyse(group, safety_factor, pool=pool)
        with writing(folder, "the report", "--out"):
            written = write_report(result, folder, formats, other)
        for kind, path in written.items():
            paths = path if isinstance(path, list) else [path]
            typer.echo(f"{kind}: {paths[0] if len(paths) == 1 else f'{len(paths)} files in {paths[0].parent}'}")
        _notes(result)


@app.command()
def derive(
    results: Annotated[list[Path], typer.Argument(help="Run folders, or folders of them.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the thresholds as JSON (docs/contracts.md §4.5).")]
    = False,
    safety_factor: Annotated[float | None, typer.Option(help="Override the protocols' safety factor.")] = None,
    pool: Annotated[bool, typer.Option("--pool", help="Pool runs of different sources (measured, peer, "
                                       "simulated).")] = False,
    exclude: Annotated[list[Path] | None, typer.Option("--exclude", help="Leave this run folder out "
                                                       "(repeatable).")] = None,
) -> None:
    """Print the thresholds re-derived from the data: F_p,min, θ_s,min, GR_min, f_u,min, W_th."""
    from suregrip.analysis.analyse import analyse, derive_json

    result = analyse(_load_for_analysis(results, exclude), safety_factor, pool=pool)
    values = derive_json(result)
    if as_json:
        typer.echo(json.dumps(values, indent=1))
    else:
        for line in result.incomplete:
            typer.echo(f"WARNING: {line}")
        for key, th in result.thresholds.items():
            value = ("not determined" if th.undetermined else "no data") if th.value is None else f"{th.value:g}"
            extra = f"  (published {th.published:g})" if th.published is not None else ""
            typer.echo(f"{key:24s} {value:>10s}{extra}   {th.rule}")
            if th.note:
                typer.echo(f"{'':24s} note: {th.note}")
    _notes(result, warn=as_json)


def _notes(result, warn: bool = True) -> None:
    """What the analysis found, on stderr: incomplete runs first (as warnings), then the rest as notes."""
    for line in result.incomplete if warn else []:
        typer.echo(f"warning: {line}", err=True)
    for line in result.pooling + result.excluded + [m for m in result.messages if m not in result.incomplete]:
        typer.echo(f"note: {line}", err=True)


@app.command()
def runs(
    dirs: Annotated[list[Path] | None, typer.Argument(help="Folders of run folders (default: results/).")] = None,
    protocol: Annotated[str | None, typer.Option(help="Only runs of this protocol.")] = None,
    operator: Annotated[str | None, typer.Option(help="Only runs by this operator.")] = None,
    rig: Annotated[str | None, typer.Option(help="Only runs on this rig (its name).")] = None,
    status: Annotated[str | None, typer.Option(help="starting, running, complete, aborted, stopped or "
                                                    "failed_to_start.")] = None,
    source: Annotated[str | None, typer.Option(help="measured, peer, simulated or published.")] = None,
    since: Annotated[str | None, typer.Option(help="Only runs started on or after YYYY-MM-DD.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the rows as a JSON list.")] = False,
    sql: Annotated[str | None, typer.Option("--sql", help="An SQL query over the views runs, manifests, trials, "
                                            "journal_marks and samples (docs/contracts.md).")] = None,
) -> None:
    """List every run folder (protocol, rig, source, status, trials ok/failed, start, operator, notes)."""
    from suregrip.store.catalogue import COLUMNS, SOURCES, STATUSES, list_runs, open_catalogue, query

    for flag, value, known in (("--status", status, STATUSES), ("--source", source, SOURCES)):
        if value is not None and value not in known:
            raise InputError(f"{flag} {value!r}: not one of {', '.join(known)}")
    roots = dirs or [Path("results")]
    cat = open_catalogue(roots, with_samples=bool(sql and "samples" in sql.lower()))
    try:
        if sql is not None:
            rows = query(cat, sql)
            columns = list(rows[0]) if rows else []
        else:
            rows = list_runs(cat, since=since, protocol=protocol, operator=operator, rig=rig, status=status,
                             source=source)
            columns = list(COLUMNS)
    finally:
        cat.close()
    if as_json:
        typer.echo(json.dumps(rows, indent=1, default=str))
        return
    _print_runs_table(rows, columns, keep_order=sql is not None)
    typer.echo(f"{len(rows)} row(s)", err=True)


#: the columns of `labrun runs` that go first when the terminal is too narrow for all (protocol is in the run id)
RUNS_LEFT_OUT_FIRST = ("procedure", "trials_excluded", "protocol", "rig", "source", "notes", "operator")
#: the narrowest a column other than the run id is drawn (its values fold over lines to fit)
RUNS_MIN_COLUMN = 8


def _print_runs_table(rows: list[dict], columns: list[str], keep_order: bool) -> None:
    """The rows as a table as wide as the terminal ($COLUMNS; 200 when piped). The run id is what people copy
    into resume, note and exclude: its column never wraps, the others fold; columns that do not fit even
    folded are left out (the last of an --sql query's, else RUNS_LEFT_OUT_FIRST), with a note on stderr."""
    import os

    from rich.console import Console
    from rich.table import Table

    from suregrip.report.console import plain

    console = Console()
    if not console.is_terminal and "COLUMNS" not in os.environ:
        console = Console(width=200)
    # the runs' own text (notes, operators) as it is: no rich markup, control characters as U+FFFD
    cells = [["" if r.get(c) is None else str(r.get(c)) for c in columns] for r in rows]
    whole = {i for i, c in enumerate(columns) if c == "run"}
    whole_w = sum(max([len(columns[i])] + [len(row[i]) for row in cells]) for i in whole)
    shown = list(range(len(columns)))
    order = list(reversed(shown)) if keep_order else (
        [columns.index(c) for c in RUNS_LEFT_OUT_FIRST if c in columns]
        + [i for i in reversed(shown) if columns[i] not in RUNS_LEFT_OUT_FIRST])
    order = [i for i in order if i not in whole]

    def width(kept: list[int]) -> int:        # heavy-head box: 2 of padding and 1 of rule a column, 1 rule more
        return whole_w + RUNS_MIN_COLUMN * (len(kept) - len(whole)) + 3 * len(kept) + 1

    left_out = []
    while order and width(shown) > console.width:
        i = order.pop(0)
        shown.remove(i)
        left_out.append(columns[i])
    table = Table(show_lines=False, header_style="bold")
    for i in shown:
        if i in whole:
            table.add_column(columns[i], no_wrap=True, overflow="ignore", min_width=whole_w)
        else:
            table.add_column(columns[i], overflow="fold")
    for row in cells:
        table.add_row(*(plain(row[i]) for i in shown))
    console.print(table)
    if left_out:
        typer.echo(f"note: left out to fit {console.width} columns: {', '.join(left_out)} (a wider terminal or "
                   "--json shows them)", err=True)


@app.command()
def note(
    run: Annotated[Path, typer.Argument(help="A run folder (results/<protocol>/<run>/).")],
    text: Annotated[str, typer.Argument(help="The note.")],
    trial: Annotated[int | None, typer.Option(help="The trial it is about (default: the run).")] = None,
) -> None:
    """Append a note on a run or one of its trials to its journal (shown by labrun runs and the report)."""
    from suregrip.store.marks import add_note
    from suregrip.store.run_folder import JOURNAL

    with writing(run / JOURNAL, "the note", again="run labrun note again"):
        add_note(run, text, trial)
    typer.echo(f"noted on {run}" + (f" trial {trial}" if trial is not None else ""))


@app.command()
def exclude(
    run: Annotated[Path, typer.Argument(help="A run folder (results/<protocol>/<run>/).")],
    reason: Annotated[str, typer.Option(help="Why it is left out (printed beside it in the report).")] = "",
    trial: Annotated[int | None, typer.Option(help="The trial to leave out (default: the whole run).")] = None,
    include: Annotated[bool, typer.Option("--include", help="Take an earlier exclusion back.")] = False,
) -> None:
    """Leave a trial (or the whole run) out of labrun report and derive, with a reason, via the journal."""
    from suregrip.store.marks import add_exclusion
    from suregrip.store.run_folder import JOURNAL

    with writing(run / JOURNAL, "the exclusion" if not include else "the inclusion", again="run labrun exclude again"):
        add_exclusion(run, reason, trial, include)
    what = f"trial {trial} of {run}" if trial is not None else str(run)
    typer.echo(f"{'included again' if include else 'excluded'}: {what}")
