"""The static bound of a tick's work (lang/work.py, limit max_tick_operations) on hierarchical
charts: parallel regions add up, exclusive ones take the costliest, a transition counts the exits
and entries of whole subtrees, and the message names the nested action that costs most."""

from __future__ import annotations

from conftest import load_errors, load_text

from ncs_fsm.chart.lang.work import param_values, tick_work


def chart(top: str, n: int, extra: str = "") -> str:
    return f"""\
chart: w
sample_time: 1
{top}
data:
  y: {{scope: output, type: int}}
  n: {{scope: parameter, type: int, initial: {n}}}
functions:
  f:
    body: |
      for j in range(n):
          y = j
states:
  A:
    default: X
    states:
      X:
        during: f()
{extra}  B:
    during: f()
"""


CALL = 3  # the statement f(), the call, the loop statement; then 2 per iteration


def work(text: str) -> tuple[int, str | None, str]:
    m = load_text(text)
    w = tick_work(m, param_values(m, {}))
    return w.ops, w.state, w.place


def test_exclusive_states_take_the_costliest() -> None:
    assert work(chart("default: A", 1000)) == (CALL + 2000, "A", "states.A.states.X.during")


def test_parallel_regions_add_up() -> None:
    assert work(chart("decomposition: parallel", 1000)) == (
        2 * (CALL + 2000), "A | B", "states.A.states.X.during")


def test_a_parallel_chart_over_the_limit_is_refused_at_the_nested_action() -> None:
    assert load_errors(chart("decomposition: parallel", 2_600_000)) == [
        "x.yaml:17: states.A.states.X.during: limit max_tick_operations (10000000) exceeded: a "
        "tick in state A | B may run 10400006 operations (A.X.during; the loop at line 10 runs "
        "2600000 times)"]
    load_text(chart("default: A", 2_600_000))  # the same work, exclusive: half, below the limit


def test_a_transition_counts_the_exits_and_entries_of_whole_subtrees() -> None:
    # X -> /B from inside A: exits X (its exit f()) and A, enters B (entry f()); X's during is
    # not run when the transition fires, so the worst tick is the firing one
    extra = "        exit: f()\n        transitions: [{to: /B}]\n"
    text = chart("default: A", 1000, extra).replace("  B:\n    during: f()",
                                                     "  B:\n    entry: f()")
    assert work(text)[0] == 2 * (CALL + 2000)


def test_the_first_tick_enters_the_whole_default_configuration() -> None:
    text = chart("decomposition: parallel", 1000).replace("during: f()", "entry: f()")
    assert work(text) == (2 * (CALL + 2000), None, "states.A.states.X.entry")


def test_inner_transitions_and_nested_default_actions_are_counted() -> None:
    text = chart("default: A", 1000).replace(
        "    default: X\n", "    default:\n      to: X\n      action: f()\n"
                           "    inner: [{to: X, condition_action: f(), action: f()}]\n").replace(
        "        during: f()\n", "        entry: f()\n")
    # the first tick: the default action and X's entry; a later one: the inner transition's
    # condition action and action, then X's entry again (A is neither exited nor entered)
    assert work(text) == (3 * (CALL + 2000), "A", "states.A.inner[0].condition_action")
    first = text.replace("inner: [{to: X, condition_action: f(), action: f()}]", "inner: []")
    assert work(first) == (2 * (CALL + 2000), None, "states.A.default.action")
