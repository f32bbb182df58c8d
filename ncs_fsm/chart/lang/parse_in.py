"""``in(Path)`` in action text: the token-level rewrite that turns it into a call the expression
checker knows (docs/design/hierarchy.md, 6.4). Nothing here evaluates user text."""

from __future__ import annotations

import io
import keyword
import re
import tokenize

from .parse_expr import IN_STATE

_IN_CALL = re.compile(r"\bin\s*\(")
_OPERAND_TYPES = (tokenize.NUMBER, tokenize.STRING)
_INSIGNIFICANT = frozenset({tokenize.NL, tokenize.COMMENT})


def _operand(tok: tokenize.TokenInfo | None) -> bool:
    """Whether ``tok`` ends an operand (so that ``in`` after it is the membership operator)."""
    if tok is None:
        return False
    if tok.type in _OPERAND_TYPES or tok.string in (")", "]", "}"):
        return True
    return tok.type == tokenize.NAME and (not keyword.iskeyword(tok.string)
                                          or tok.string in ("True", "False", "None"))


def rewrite_in(text: str) -> tuple[str, int | None]:
    """``in(Path)`` replaced by ``__in_state__("Path")`` at the token level (design 6.4), and
    the line (within the text) where the user wrote the internal name itself, or None.

    ``in`` starts a state test when ``(`` follows it and no operand precedes it (``x in (1, 2)``
    and ``x not in (1, 2)`` stay comparisons, refused by the checker). Line breaks inside the
    parentheses are kept, so that every line number stays the same. A text that does not
    tokenize is returned unchanged (the parser reports its syntax error)."""
    if IN_STATE not in text and not _IN_CALL.search(text):
        return text, None
    try:
        toks = [t for t in tokenize.generate_tokens(io.StringIO(text).readline)
                if t.type not in _INSIGNIFICANT]
    except (tokenize.TokenError, SyntaxError):
        return text, None
    for t in toks:
        if t.type == tokenize.NAME and t.string == IN_STATE:
            return text, t.start[0]
    starts = [0]
    for ln in io.StringIO(text).readlines():  # the lines tokenize read (split at "\n" only)
        starts.append(starts[-1] + len(ln))

    def offset(pos: tuple[int, int]) -> int:
        return starts[pos[0] - 1] + pos[1]

    edits: list[tuple[int, int, str]] = []
    for i, t in enumerate(toks):
        if not (t.type == tokenize.NAME and t.string == "in" and i + 1 < len(toks)
                and toks[i + 1].string == "("):
            continue
        prev = toks[i - 1] if i else None
        if _operand(prev) or (prev is not None and prev.string == "not" and i >= 2
                              and _operand(toks[i - 2])):
            continue
        depth, j = 0, i + 1
        while j < len(toks):
            if toks[j].string in ("(", "[", "{"):
                depth += 1
            elif toks[j].string in (")", "]", "}"):
                depth -= 1
                if depth == 0:
                    break
            j += 1
        if j >= len(toks) or toks[j].string != ")":
            continue  # unbalanced: left to the parser
        path = "".join(x.string for x in toks[i + 2:j])
        breaks = "\n" * (toks[j].start[0] - t.start[0])
        edits.append((offset(t.start), offset(toks[j].end), f"{IN_STATE}({path!r}{breaks})"))
    pieces, at = [], 0
    for a, b, new in edits:
        pieces += [text[at:a], new]
        at = b
    return "".join(pieces) + text[at:], None
