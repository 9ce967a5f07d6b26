"""The person at the rig: instructions, confirmations and notes on the console.

While the operator reads and answers, whatever live display the run shows steps aside (`step_aside`), so an
instruction and its keys are printed whole, wrapped to the terminal's width, and nothing redraws over them.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable

from rich.console import Console
from rich.markup import escape
from rich.text import Text

from suregrip.errors import SureGripError

#: the keys of a confirmation, shown on the line the answer is typed on
CONFIRM_KEYS = "[Enter = done, s = skip]"
#: what a run that would ask the operator says when there is nobody to ask
NO_TERMINAL = "operator: no terminal to answer at; run with --yes, or from a terminal"
#: what a confirmation takes as done, and as skip; any other answer is asked again
DONE_ANSWERS = ("", "y", "yes", "d", "done")
SKIP_ANSWERS = ("s", "skip", "n", "no")


class NoAnswer(SureGripError):
    """The operator's terminal ended its input at a prompt (Ctrl-D): nobody is there to answer."""


def has_terminal() -> bool:
    """Whether the operator can answer: standard input is a terminal."""
    return bool(sys.stdin) and sys.stdin.isatty()


class ConsoleOperator:
    """Asks on the terminal; with assume_yes every confirmation is taken as given (simulated rigs)."""

    def __init__(self, assume_yes: bool = False, console: Console | None = None) -> None:
        self.assume_yes = assume_yes
        self.console = console or Console(stderr=True)
        self.notes: list[str] = []
        self.step_aside: Callable[[], contextlib.AbstractContextManager] = contextlib.nullcontext
        #: whoever else should hear a note (the run's live views); called after the console has it
        self.on_note: Callable[[str], None] | None = None

    def _ask(self, text: str, keys: str) -> str:
        if not has_terminal():
            raise SureGripError(NO_TERMINAL)
        with self.step_aside():
            self.console.print(Text(text, style="bold"))
            return self._answer(keys)

    def _answer(self, keys: str) -> str:
        """One answer typed after the keys; Ctrl-C or Ctrl-D leave the cursor on a fresh line for what follows."""
        try:
            return self.console.input(Text(f"  {keys} > ")).strip()
        except EOFError:
            self.console.line()
            raise NoAnswer("the terminal ended its input (Ctrl-D) at a prompt") from None
        except KeyboardInterrupt:
            self.console.line()
            raise

    def prompt(self, text: str) -> str:
        """A free-text answer (a sample name, a note); empty with --yes."""
        if self.assume_yes:
            self.console.print(f"[dim]operator:[/] {escape(text)} [dim](--yes: no answer)[/]")
            return ""
        return self._ask(text, "[type the answer, Enter]")

    def confirm(self, text: str) -> bool:
        if self.assume_yes:
            self.console.print(f"[dim]operator:[/] {escape(text)} [dim](--yes)[/]")
            return True
        answer = self._ask(text, CONFIRM_KEYS).lower()
        while answer not in DONE_ANSWERS + SKIP_ANSWERS:      # a typo is asked again, never taken as done
            with self.step_aside():
                self.console.print(Text(f"  {answer[:40]!r} is not an answer: press Enter when done, or s to skip"))
                answer = self._answer(CONFIRM_KEYS).lower()
        return answer in DONE_ANSWERS

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.console.print(f"[dim]note:[/] {escape(text)}")
        if self.on_note is not None:
            self.on_note(text)
