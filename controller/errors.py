"""The project's exception tree: every error a user can cause is one of these."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class RRCError(Exception):
    """Base of every error this package raises on purpose."""


class ScenarioError(RRCError):
    """A scenario file or a `--set` override is wrong.

    The message names the file, the line (when TOML gives one), the field, the value and what
    was expected, so a user can fix it without reading code.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        expected: str | None = None,
        value: object = None,
        line: int | None = None,
        has_value: bool = False,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.field = field
        self.expected = expected
        self.value = value
        self.line = line
        self.detail = message
        where = self.file or "<scenario>"
        if line is not None:
            where += f":{line}"
        parts = [where]
        if field:
            parts.append(f"field '{field}'")
        text = ": ".join(parts) + ": " + message
        if has_value:
            text += f" (got {value!r})"
        if expected:
            text += f"; expected {expected}"
        super().__init__(text)


class UnknownNameError(RRCError):
    """A name (solver, backend, segment type, scenario) that is not one of the valid choices."""

    def __init__(self, kind: str, name: str, valid: Iterable[str], hint: str = "") -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        close = difflib.get_close_matches(name, self.valid, n=1)
        text = f"unknown {kind} {name!r}"
        if close:
            text += f" (did you mean {close[0]!r}?)"
        text += f"; valid: {', '.join(self.valid)}"
        if hint:
            text += f". {hint}"
        super().__init__(text)


class SolverFailure(RRCError):
    """A solver raised or returned something unusable; carries the step for the stop reason."""


class RecordingError(RRCError):
    """A file that is not a recording this version can read, or is truncated."""


def suggest(name: str, valid: Iterable[str]) -> str:
    """' (did you mean X?)' for a misspelt key, or ''."""
    close = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
