"""Errors a user can act on: every one names the file, the line and the place."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a user file (chart or diagram)."""

    file: str
    line: int
    place: str
    message: str
    severity: str = "error"  # or "warning"

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line > 0 else self.file
        head = f"{where}: {self.place}: " if self.place else f"{where}: "
        tag = "warning: " if self.severity == "warning" else ""
        return f"{head}{tag}{self.message}"


class NcsError(Exception):
    """Base class of the errors ncs_fsm raises for bad input."""


@dataclass
class LoadError(NcsError):
    """A file could not be loaded; holds every error found (not only the first)."""

    diagnostics: list[Diagnostic] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        return "\n".join(str(d) for d in self.diagnostics)


class ParameterError(NcsError, ValueError):
    """A parameter override (``--set name=value`` or API) is invalid."""


def did_you_mean(word: str, choices: list[str] | tuple[str, ...] | set[str]) -> str:
    """'; did you mean 'x'?' for the closest choice, or a list of allowed values."""
    import difflib

    options = sorted(choices)
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    if close:
        return f"; did you mean '{close[0]}'?"
    if options and len(options) <= 12:
        return "; allowed: " + ", ".join(options)
    return ""
