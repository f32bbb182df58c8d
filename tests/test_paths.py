"""State paths (ncs_fsm/chart/paths.py, design 6): syntax, resolution from a scope up to the chart
(Stateflow's rule for in(), "Check State Activity by Using the in Operator"), absolute paths,
ambiguity, did-you-mean, and the lowest common proper ancestor of design 7.4."""

from __future__ import annotations

import pytest

from ncs_fsm.chart.paths import PATH_RE, SUGGEST_BUDGET, StateTree, place_of

# Connected{Idle, WaitAck}, Link{Outage{Up, Down}, Idle}, Idle
TREE = StateTree({
    "": ["Connected", "Link", "Idle"],
    "Connected": ["Connected.Idle", "Connected.WaitAck"],
    "Link": ["Link.Outage", "Link.Idle"],
    "Link.Outage": ["Link.Outage.Up", "Link.Outage.Down"],
})


@pytest.mark.parametrize(("text", "ok"), [
    ("A", True), ("A.B", True), ("/A.B", True), ("_x1.y", True),
    ("A..B", False), ("A.", False), (".A", False), ("//A", False), ("A/B", False),
    ("A B", False), ("1A", False), ("", False), ("*", False), ("A.*", False),
])
def test_syntax(text: str, ok: bool) -> None:
    assert bool(PATH_RE.fullmatch(text)) is ok


@pytest.mark.parametrize(("text", "scope", "path"), [
    ("WaitAck", "Connected", "Connected.WaitAck"),  # at the scope
    ("WaitAck", "Connected.Idle", "Connected.WaitAck"),  # one level up
    ("Outage.Up", "Link.Idle", "Link.Outage.Up"),
    ("Link.Outage.Down", "Connected.WaitAck", "Link.Outage.Down"),  # up to the chart
    ("Connected", None, "Connected"),
    ("Connected", "", "Connected"),
    ("/Idle", "Connected", "Idle"),  # absolute: no search
    ("/Link.Idle", "Connected", "Link.Idle"),
    ("Up", "Link.Outage", "Link.Outage.Up"),
])
def test_resolution(text: str, scope: str | None, path: str) -> None:
    assert TREE.resolve(text, scope).path == path


def test_every_match_is_collected_and_more_than_one_is_ambiguous() -> None:
    assert TREE.matches("Idle", "Connected.WaitAck") == ["Connected.Idle", "Idle"]
    res = TREE.resolve("Idle", "Connected.WaitAck")
    assert res.path is None
    assert res.problem == ("'Idle' is ambiguous here: it names '/Connected.Idle' and '/Idle'; "
                           "write 'Connected.Idle' or '/Idle'")
    res = TREE.resolve("Idle", "Link.Outage")
    assert res.problem == ("'Idle' is ambiguous here: it names '/Link.Idle' and '/Idle'; "
                           "write 'Link.Idle' or '/Idle'")
    assert TREE.resolve("Idle", None).path == "Idle"  # only the chart level: one match


@pytest.mark.parametrize(("text", "scope", "problem"), [
    ("Conected.WaitAck", None, "unknown state 'Conected.WaitAck'; did you mean "
                               "'Connected.WaitAck'?"),
    ("Connected.WaitAk", "Link", "unknown state 'Connected.WaitAk'; did you mean "
                                 "'Connected.WaitAck'?"),
    ("WaitAk", "Connected", "unknown state 'WaitAk'; did you mean 'WaitAck'?"),
    ("Down", "Connected", "unknown state 'Down'; did you mean 'Link.Outage.Down'?"),
    ("Up", "Link", "unknown state 'Up'; did you mean 'Outage.Up'?"),
    ("/Up", "Link", "unknown state '/Up'; did you mean '/Link.Outage.Up'?"),
    ("/WaitAck", None, "unknown state '/WaitAck'; did you mean '/Connected.WaitAck'?"),
    ("A..B", None, "'A..B' is not a state path (names joined by '.', optionally starting "
                   "with '/')"),
])
def test_unknown_paths_suggest_a_spelling_valid_there(text: str, scope: str | None,
                                                      problem: str) -> None:
    res = TREE.resolve(text, scope)
    assert (res.path, res.problem) == (None, problem)


def test_spellings_and_shortest() -> None:
    assert TREE.spellings("Link.Outage")[:2] == ["Up", "Down"]
    assert "Outage.Up" in TREE.spellings("Link.Outage")
    assert "Link.Outage.Up" in TREE.spellings("Link.Outage")
    assert TREE.shortest("Link.Outage.Up", "Link") == "Outage.Up"
    assert TREE.shortest("Link.Outage.Up", "Connected") == "Link.Outage.Up"
    assert TREE.shortest("Connected.Idle", "Connected.WaitAck") == "Connected.Idle"
    assert TREE.shortest("Idle", "Connected") == "/Idle"


@pytest.mark.parametrize(("a", "b", "lca"), [
    ("Connected.Idle", "Connected.WaitAck", "Connected"),
    ("Connected.Idle", "Connected.Idle", "Connected"),  # a self-transition: the parent
    ("Connected", "Connected", ""),
    ("Connected", "Connected.Idle", ""),  # P -> P.B exits and re-enters P
    ("Connected.Idle", "Connected", ""),  # P.A -> P exits and re-enters P
    ("Link.Outage.Up", "Link.Idle", "Link"),
    ("Link.Outage.Up", "Idle", ""),
])
def test_lowest_common_proper_ancestor(a: str, b: str, lca: str) -> None:
    assert TREE.lca(a, b) == lca


def test_structure_helpers() -> None:
    assert TREE.chain("Link.Outage.Up") == ["Link.Outage.Up", "Link.Outage", "Link", ""]
    assert TREE.ancestors("Link.Outage.Up") == ["Link.Outage", "Link"]
    assert TREE.child_toward("Link", "Link.Outage.Down") == "Link.Outage"
    assert TREE.child_toward("", "Link.Outage.Down") == "Link"
    assert TREE.is_inside("Link.Outage", "Link") and not TREE.is_inside("Linked", "Link")
    assert TREE.descendants("Link") == ["Link.Outage", "Link.Outage.Up", "Link.Outage.Down",
                                        "Link.Idle"]
    assert "Link.Idle" in TREE and "Nowhere" not in TREE
    assert place_of("Link.Outage.Up") == "states.Link.states.Outage.states.Up"


def test_did_you_mean_is_bounded_over_a_file() -> None:
    names = [f"S{i}" for i in range(1000)]
    tree = StateTree({"": names})
    first = tree.resolve("S1x", None)
    assert first.problem == "unknown state 'S1x'; did you mean 'S1'?"
    for _ in range(SUGGEST_BUDGET // len(names)):
        tree.resolve("S1x", None)
    assert tree.resolve("S1x", None).problem == "unknown state 'S1x'"  # the budget is spent
    assert tree.resolve("S1", None).path == "S1"  # resolution itself is unaffected
