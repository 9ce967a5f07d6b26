"""The person at the rig: instructions, confirmations and notes on the console."""

from __future__ import annotations

import sys

from rich.console import Console

from suregrip.errors import SureGripError


class ConsoleOperator:
    """Asks on the terminal; with assume_yes every confirmation is taken as given (simulated rigs)."""

    def __init__(self, assume_yes: bool = False, console: Console | None = None) -> None:
        self.assume_yes = assume_yes
        self.console = console or Console(stderr=True)
        self.notes: list[str] = []

    def prompt(self, text: str) -> str:
        """A free-text answer (a sample name, a note); empty with --yes."""
        if self.assume_yes:
            self.console.print(f"[dim]operator:[/] {text} [dim](--yes: no answer)[/]")
            return ""
        if not sys.stdin or not sys.stdin.isatty():
            raise SureGripError("operator: no terminal to answer at; run with --yes, or from a terminal")
        return self.console.input(f"[bold]{text}[/] ").strip()

    def confirm(self, text: str) -> bool:
        if self.assume_yes:
            self.console.print(f"[dim]operator:[/] {text} [dim](--yes)[/]")
            return True
        if not sys.stdin or not sys.stdin.isatty():
            raise SureGripError("operator: no terminal to confirm at; run with --yes, or from a terminal")
        answer = self.console.input(f"[bold]{text}[/] [Enter = done, s = skip] ").strip().lower()
        return answer not in ("s", "skip", "n", "no")

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.console.print(f"[dim]note:[/] {text}")
