"""The project's exception tree: every error a user can cause is one of these."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class RRCError(Exception):
    """Base of every error this package raises on purpose."""


def describe(message: str, *, file: str | None = None, line: int | None = None, field: str | None = None,
             value: object = None, has_value: bool = False, expected: str | None = None, origin: str | None = None) -> str:
    """One line saying where (file:line, or the command-line flag), which field, what is wrong,
    the value and what was expected. `origin`: the flag that set the field's value
    (`--set KEY=VALUE`), named first: the value is not in the file."""
    flag = field is not None and field.startswith("-")
    parts = [origin] if origin else []
    if flag:
        parts.append(f"{field} {file}" if file else str(field))
    else:
        if file:
            parts.append(file + (f":{line}" if line is not None else ""))
        if field:
            parts.append(f"field '{field}'")
    text = ": ".join(parts + [message])
    if has_value:
        text += f" (got {value!r})"
    if expected:
        text += f"; expected {expected}"
    return text


class ScenarioError(RRCError):
    """A scenario file, a `--set` override or a command-line option is wrong.

    The message names the file and the line of the offending value (when known; never another
    line), the field, the value and what was expected, so a user can fix it without reading
    code. A command-line option (a `field` starting with "-") is named as the flag itself.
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
        origin: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.field = field
        self.expected = expected
        self.value = value
        self.line = line
        self.detail = message
        super().__init__(describe(message, file=self.file, line=line, field=field, value=value, has_value=has_value,
                                  expected=expected, origin=origin))


class ScenarioWarning(UserWarning):
    """Input that is accepted but changed (a limit clipped to the model's, a quaternion
    normalised): the message says what was changed, with the same file, line and field as an
    error. `rrc` prints these on stderr."""


class SolverParamError(RRCError):
    """A solver's parameters that its constructor rejects (`param` names the field, e.g.
    `cond_stop`). The scenario loader turns it into a ScenarioError naming the file and the
    dotted field (`controller.dls-sigma.cond_stop`)."""

    def __init__(self, param: str, message: str, *, value: object = None, has_value: bool = False,
                 expected: str | None = None) -> None:
        self.param = param
        self.detail = message
        self.value = value
        self.has_value = has_value
        self.expected = expected
        super().__init__(describe(message, field=param, value=value, has_value=has_value, expected=expected))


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
