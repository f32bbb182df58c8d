"""Errors a user can act on: every one names the file, the line and the place."""

from __future__ import annotations

from dataclasses import dataclass, field

MAX_PLACE_CHARS = 200  # a message's place (key path) is shortened to this many characters
MAX_MESSAGE_CHARS = 1000  # and its text to this many


def printable(text: str) -> str:
    """``text`` with every character that is not printable (control characters, terminal escape
    sequences, bidirectional overrides, line breaks) written as its Python escape (``\\x1b``),
    so that a name from a file cannot move the cursor, recolour or rewrite a terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def shorten(text: str, limit: int) -> str:
    """``text`` cut in the middle to at most about ``limit`` characters."""
    if len(text) <= limit:
        return text
    half = max(1, limit // 2 - 2)
    return f"{text[:half]} ... {text[-half:]}"


def limit_exceeded(name: str, value: int | float, detail: str = "") -> str:
    """The message of a bound that was hit, naming it: ``limit max_x (10) exceeded: ...``."""
    return f"limit {name} ({value}) exceeded" + (f": {detail}" if detail else "")


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a user file (chart or diagram)."""

    file: str
    line: int
    place: str
    message: str
    severity: str = "error"  # or "warning"

    def __str__(self) -> str:
        """One line; names and values from the file are shown escaped (see :func:`printable`)."""
        file = shorten(self.file, MAX_PLACE_CHARS)  # a path of 100 000 characters
        where = f"{file}:{self.line}" if self.line > 0 else file
        place = shorten(self.place, MAX_PLACE_CHARS)
        head = f"{where}: {place}: " if place else f"{where}: "
        tag = "warning: " if self.severity == "warning" else ""
        return printable(f"{head}{tag}{shorten(self.message, MAX_MESSAGE_CHARS)}")


class NcsError(Exception):
    """Base class of the errors ncs_fsm raises for bad input; ``str()`` is escaped (one line)."""

    def __str__(self) -> str:
        return printable(shorten(super().__str__(), MAX_MESSAGE_CHARS))


@dataclass
class LoadError(NcsError):
    """A file could not be loaded; holds every error found (not only the first)."""

    diagnostics: list[Diagnostic] = field(default_factory=list)

    def __post_init__(self) -> None:
        # the same problem found twice (a bad chart used by two links) is reported once
        self.diagnostics = list(dict.fromkeys(self.diagnostics))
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
