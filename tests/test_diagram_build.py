"""Building a diagram: links expanded into chart blocks, wires and ports checked, rates, dead
time, parameters and overrides; every problem a located error (``file:line: place: message``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ncs_fsm.blocks.basic import Collect, Packetize, Wire
from ncs_fsm.blocks.chartblock import ChartBlock
from ncs_fsm.blocks.control import PIBlock, PlantBlock
from ncs_fsm.blocks.probe import LinkProbe
from ncs_fsm.diagram.build import Diagram, build
from ncs_fsm.diagram.file import load_diagram_spec
from ncs_fsm.errors import Diagnostic, LoadError, ParameterError

ROOT = Path(__file__).resolve().parent.parent
CHARTS = ROOT / "charts"
SMALL = Path(__file__).resolve().parent / "data" / "small_loop.yaml"
PAPER = CHARTS / "paper_loop.yaml"


def small_text() -> str:
    return SMALL.read_text(encoding="utf-8").replace("../../charts/", f"{CHARTS}/")


def line_of(text: str, needle: str, nth: int = 1) -> int:
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    assert len(hits) >= nth, f"{needle!r} not in the text"
    return hits[nth - 1]


def write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "d.yaml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def build_text(tmp_path: Path, text: str, overrides: dict[str, Any] | None = None,
               **kw: Any) -> Diagram:
    return build(load_diagram_spec(write(tmp_path, text)), overrides, **kw)


def build_errors(tmp_path: Path, text: str, overrides: dict[str, Any] | None = None,
                 **kw: Any) -> tuple[str, list[Diagnostic]]:
    path = write(tmp_path, text)
    with pytest.raises(LoadError) as info:
        build(load_diagram_spec(path), overrides, **kw)
    return path, info.value.diagnostics


def only(diags: list[Diagnostic]) -> Diagnostic:
    assert len(diags) == 1, [str(d) for d in diags]
    return diags[0]


# ------------------------------------------------------------------ good diagrams
def test_paper_loop_expands_links() -> None:
    d = build(load_diagram_spec(str(PAPER)))
    assert d.base_step == 0.01 and d.ticks == 3000 and d.horizon == 30.0
    names = [b.name for b in d.blocks]
    for link in ("sc", "ca"):
        assert d.links[link] == (f"{link}.packet_drop", f"{link}.random_delay",
                                 f"{link}.ooo_removal")
        pd, rd, ooo = (d.charts[n] for n in d.links[link])
        assert pd.sample.period == 1 and rd.sample.period == 1
        assert ooo.sample.period == 10  # sample_time: $packet_period = 0.1 s
        col = next(b for b in d.blocks if b.name == f"{link}.ooo_removal.collect")
        in_width = ooo.port("inp", False)
        assert in_width is not None
        assert isinstance(col, Collect) and col.every == 10 and col.width == in_width.width
        assert isinstance(d.probes[link], LinkProbe)
        assert names.index(f"{link}.random_delay") < names.index(f"{link}.ooo_removal.collect") \
            < names.index(f"{link}.ooo_removal")
    assert d.charts["sc.packet_drop"].params == {"p": 0.1, "ratio": 10}
    assert d.charts["ca.random_delay"].params["law"] == "uniform"
    assert d.cost is not None and d.cost.horizon == 30.0
    assert [n for n, _, _ in d.log] == ["r", "y", "u", "e", "y_rx", "u_rx"]


def test_network_false_links_are_wires() -> None:
    d = build(load_diagram_spec(str(PAPER)), network=False)
    wires = [b for b in d.blocks if isinstance(b, Wire)]
    assert sorted(w.name for w in wires) == ["ca", "sc"]
    assert not d.charts and not d.probes and not d.links
    # the per-link switch in the file does the same
    spec = load_diagram_spec(str(SMALL))
    assert isinstance(next(b for b in build(spec).blocks if b.name == "link"), Wire)
    on = build(spec, {"net": "true"})
    assert "link.ooo_removal" in on.charts


def test_overrides_of_diagram_and_block_parameters() -> None:
    spec = load_diagram_spec(str(PAPER))
    d = build(spec, {"kp": "0.5", "plant.dead_time": 0.3, "sc.packet_drop.p": 0.25,
                     "delay_law": "constant"})
    pi = next(b for b in d.blocks if isinstance(b, PIBlock))
    assert pi.kp == 0.5 and pi.ki == 0.0939
    plant = next(b for b in d.blocks if isinstance(b, PlantBlock))
    assert plant.plant.delay_steps == 30
    assert d.charts["sc.packet_drop"].params["p"] == 0.25
    assert d.charts["ca.packet_drop"].params["p"] == 0.1  # only the named link
    assert d.charts["sc.random_delay"].params["law"] == "constant"
    assert d.params["kp"] == 0.5


def test_base_step_and_horizon_override() -> None:
    spec = load_diagram_spec(str(PAPER))
    d = build(spec, base_step=0.005, horizon=2.0)
    assert d.base_step == 0.005 and d.ticks == 400
    assert d.charts["sc.packet_drop"].sample.period == 2
    assert d.charts["sc.ooo_removal"].sample.period == 20
    pk = [b for b in d.blocks if isinstance(b, Packetize)]
    assert {b.sample.period for b in pk} == {20}


# ---------------------------------------------------------------------- wiring errors
def test_unknown_block_in_a_wire(tmp_path: Path) -> None:
    text = small_text().replace("- err.out -> pi.in", "- eror.out -> pi.in")
    path, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert d.line == line_of(text, "eror.out")
    assert d.place == "wires: eror.out -> pi.in"
    assert "unknown block 'eror'; did you mean 'err'?" in d.message
    assert str(d).startswith(f"{path}:{d.line}: wires: eror.out -> pi.in: ")


def test_unknown_port_in_a_wire_lists_the_ports(tmp_path: Path) -> None:
    text = small_text().replace("- urx.out -> plant.in", "- urx.out -> plant.u")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert d.line == line_of(text, "plant.u")
    assert "block 'plant' has no input 'u'; allowed: in" in d.message
    text = small_text().replace("- sens.out -> yrx.in", "- sens.packet -> yrx.in")
    d = only(build_errors(tmp_path, text)[1])
    assert "block 'sens' has no output 'packet'; allowed: out" in d.message
    # a near miss gets a suggestion instead
    text = small_text().replace("- err.out -> pi.in", "- err.out -> pi.inn")
    d = only(build_errors(tmp_path, text)[1])
    assert "has no input 'inn'; did you mean 'in'?" in d.message
    # a plant has two outputs: both are listed for a far miss
    text = small_text().replace("- plant.out -> sens.in", "- plant.zzz -> sens.in")
    d = only(build_errors(tmp_path, text)[1])
    assert "allowed: dense, out" in d.message


def test_input_wired_twice(tmp_path: Path) -> None:
    text = small_text().replace("- yrx.out -> err.in2",
                                "- yrx.out -> err.in2\n  - ref.out -> err.in2")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    first = line_of(text, "yrx.out -> err.in2")
    assert d.line == line_of(text, "ref.out -> err.in2") == first + 1
    assert f"input 'err.in2' is wired twice (first at line {first})" in d.message


def test_unconnected_input(tmp_path: Path) -> None:
    text = small_text().replace("  - yrx.out -> err.in2\n", "")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert (d.line, d.place) == (line_of(text, "err:   {type: sum"), "blocks.err")
    assert "input 'err.in2' is not connected" in d.message


def test_kind_mismatch_value_into_packet_port(tmp_path: Path) -> None:
    text = small_text().replace("- act.out -> link.in", "- pi.out -> link.in")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert d.line == line_of(text, "pi.out -> link.in")
    assert "'pi.out' is a value signal but 'link.in' takes a packet" in d.message
    # the other way round: a packet into a value port
    text = small_text().replace("- ref.out -> err.in1", "- act.out -> err.in1")
    d = only(build_errors(tmp_path, text)[1])
    assert "'act.out' is a packet signal but 'err.in1' takes a value" in d.message


# ------------------------------------------------------------------------ rates
def test_packet_period_not_a_multiple_of_the_base_step(tmp_path: Path) -> None:
    text = "base_step: 0.01\n" + small_text().replace(
        "act:   {type: packetize, period: 0.1}", "act:   {type: packetize, period: 0.015}")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert (d.line, d.place) == (line_of(text, "period: 0.015"), "blocks.act.period")
    assert "rate mismatch: 0.015 s is not a whole number of base steps (0.01 s)" in d.message
    # without a fixed base step the gcd of the sample times (0.005 s) is used instead
    d2 = build_text(tmp_path, text.replace("base_step: 0.01\n", ""))
    assert d2.base_step == pytest.approx(0.005, abs=1e-15)
    assert next(b for b in d2.blocks if b.name == "act").sample.period == 3


def test_fast_chart_packet_output_into_a_slower_chart(tmp_path: Path) -> None:
    # base_step given explicitly: the gcd does not look at chart blocks (reported separately)
    text = f"""diagram: rates
base_step: 0.01
blocks:
  ref:  {{type: step}}
  src:  {{type: packetize, period: 0.1}}
  fast: {{type: chart, file: {CHARTS}/packet_drop.yaml, sample_time: 0.01}}
  slow: {{type: chart, file: {CHARTS}/packet_drop.yaml, sample_time: 0.1}}
  rx:   {{type: unpack}}
wires:
  - ref.out -> src.in
  - src.out -> fast.inp
  - fast.out -> slow.inp
  - slow.out -> rx.in
"""
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert d.line == line_of(text, "fast.out -> slow.inp")
    assert "rate mismatch: 'fast.out' is faster than 'slow.inp'" in d.message
    # the same rate builds
    ok = build_text(tmp_path, text.replace("sample_time: 0.1}", "sample_time: 0.01}"))
    assert {"fast", "slow"} <= set(ok.charts)


def test_link_stage_slower_without_frame_input(tmp_path: Path) -> None:
    text = small_text().replace(
        f"- {CHARTS}/packet_drop.yaml\n      - {CHARTS}/random_delay.yaml",
        f"- {CHARTS}/random_delay.yaml\n      - {{chart: {CHARTS}/packet_drop.yaml, "
        "sample_time: 0.1}")
    _, diags = build_errors(tmp_path, text, {"net": True})
    d = only(diags)
    assert d.place == "blocks.link"
    assert d.line == line_of(text, "sample_time: 0.1}")
    assert "rate mismatch: 'link.random_delay.out' (frame, every 1 ticks) cannot feed " \
           "'link.packet_drop.inp' (packet, every 10 ticks)" in d.message


def test_link_stage_unknown_port(tmp_path: Path) -> None:
    text = small_text().replace("sample_time: 0.1}", "sample_time: 0.1, input: inpt}")
    _, diags = build_errors(tmp_path, text, {"net": True})
    d = only(diags)
    assert (d.line, d.place) == (line_of(text, "input: inpt"), "blocks.link.charts[2]")
    assert "chart 'ooo_removal' has no packet input 'inpt'; did you mean 'inp'?" in d.message


# ------------------------------------------------------------------ algebraic loop
def test_algebraic_loop_names_the_blocks(tmp_path: Path) -> None:
    text = small_text().replace("dead_time: 0.5}", "dead_time: 0.0}")
    path, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert d.message.startswith("algebraic loop: ")
    assert str(d).startswith(path)
    loop = d.message.split(": ", 1)[1].split(";")[0].split(" -> ")
    assert loop[0] == loop[-1]  # a closed cycle
    assert set(loop) == {"err", "pi", "act", "link", "urx", "plant", "sens", "yrx"}
    assert "no direct feedthrough" in d.message


# --------------------------------------------------------------------- dead time
def test_dead_time_not_whole_base_steps(tmp_path: Path) -> None:
    text = small_text().replace("dead_time: 0.5}", "dead_time: 0.015}")
    _, diags = build_errors(tmp_path, text)
    d = only(diags)
    assert (d.line, d.place) == (line_of(text, "dead_time: 0.015"), "blocks.plant.dead_time")
    assert "0.015" in d.message and "not a whole number of base steps" in d.message
    assert "allow_rounding: true" in d.message


def test_allow_rounding_accepts_it(tmp_path: Path) -> None:
    text = small_text().replace("dead_time: 0.5}", "dead_time: 0.015, allow_rounding: true}")
    d = build_text(tmp_path, text)
    plant = next(b for b in d.blocks if isinstance(b, PlantBlock))
    assert plant.plant.delay_steps == 2  # 1.5 steps rounded, as the error message says
    assert plant.plant.effective_dead_time == plant.plant.delay_steps * 0.01
    # and through an override of the block parameter
    text = small_text().replace("dead_time: 0.5}", "dead_time: 0.015}")
    d = build_text(tmp_path, text, {"plant.allow_rounding": True})
    assert next(b for b in d.blocks if isinstance(b, PlantBlock)).plant.delay_steps == 2


# ------------------------------------------------------------------------ parameters
def test_unknown_param_reference(tmp_path: Path) -> None:
    text = small_text().replace("ki: $ki}", "ki: $kii}")
    _, diags = build_errors(tmp_path, text)
    line = line_of(text, "$kii")
    hits = [d for d in diags if "unknown diagram parameter 'kii'" in d.message]
    assert len(hits) == 1
    assert (hits[0].line, hits[0].place) == (line, "blocks.pi.ki")
    assert "did you mean 'ki'?" in hits[0].message
    assert all(d.line == line for d in diags)


def test_set_unknown_parameter_is_a_parameter_error() -> None:
    spec = load_diagram_spec(str(SMALL))
    with pytest.raises(ParameterError) as info:
        build(spec, {"nosuch": 1})
    assert str(info.value) == ("diagram 'small_loop' has no parameter 'nosuch'; "
                               "allowed: ki, kp, net")
    with pytest.raises(ParameterError) as info:
        build(spec, {"kpp": 1})
    assert "did you mean 'kp'?" in str(info.value)
    with pytest.raises(ParameterError) as info:
        build(spec, {"plant.dead_tim": 1.0})
    assert str(info.value) == ("--set plant.dead_tim: no such block parameter; "
                               "did you mean 'plant.dead_time'?")
    with pytest.raises(ParameterError) as info:
        build(spec, {"kp": "abc"})
    assert str(info.value) == "parameter 'kp' expects a float, got 'abc'"


def test_set_unknown_chart_parameter_of_a_link() -> None:
    spec = load_diagram_spec(str(PAPER))
    with pytest.raises(ParameterError) as info:  # an override: the option is named, not a line
        build(spec, {"sc.packet_drop.nosuch": 1})
    assert str(info.value) == ("--set sc.packet_drop.nosuch: chart 'packet_drop' has no "
                               "parameter 'nosuch'; allowed: p, ratio")
    with pytest.raises(LoadError) as load:  # a diagram parameter: where the file uses it
        build(spec, {"delay_law": "weird"})
    assert {d.place for d in load.value.diagnostics} == {"blocks.sc.charts[1].set.law",
                                                         "blocks.ca.charts[1].set.law"}
    text = PAPER.read_text(encoding="utf-8")
    law_lines = [i + 1 for i, line in enumerate(text.splitlines()) if "law: $delay_law" in line]
    assert sorted(d.line for d in load.value.diagnostics) == law_lines
    assert all(d.message.endswith("(diagram parameter 'delay_law' = 'weird', overridden)")
               for d in load.value.diagnostics)


def test_bad_signs_and_pi_form(tmp_path: Path) -> None:
    text = small_text().replace('signs: "+-"', 'signs: "+*"')
    d = only(build_errors(tmp_path, text)[1])
    assert d.place == "blocks.err.signs" and "signs must be like '+-'" in d.message
    text = small_text().replace("ki: $ki}", "ki: $ki, form: digital}")
    d = only(build_errors(tmp_path, text)[1])
    assert d.place == "blocks.pi.form" and "allowed: continuous, discrete" in d.message


def test_chart_block_with_bad_chart_reports_chart_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad_chart.yaml"
    bad.write_text("chart: bad\nsample_time: 0.01\ncolour: red\n"
                   "default:\n  to: Nowhere\nstates:\n  A: {}\n", encoding="utf-8")
    text = small_text().replace(f"- {CHARTS}/packet_drop.yaml", f"- {bad}")
    _, diags = build_errors(tmp_path, text, {"net": True})
    assert diags and all(d.file == str(bad) for d in diags)
    assert any("colour" in d.message for d in diags)


def test_chart_block_ports() -> None:
    d = build(load_diagram_spec(str(PAPER)))
    ooo = d.charts["sc.ooo_removal"]
    assert isinstance(ooo, ChartBlock)
    widths = {k: ooo.compiled.resolve_params({})[k] for k in ("in_width",)}
    inp = ooo.port("inp", False)
    assert inp is not None and inp.kind == "frame" and inp.width == widths["in_width"]
    out = ooo.port("out", True)
    assert out is not None and out.kind == "packet"
    rd = d.charts["sc.random_delay"]
    rd_out = rd.port("out", True)
    assert rd_out is not None and rd_out.kind == "frame"
    assert rd_out.width == rd.compiled.resolve_params({})["out_width"]
    # a chart parameter set in the diagram changes the port width
    d2 = build(load_diagram_spec(str(PAPER)), {"sc.ooo_removal.in_width": 5})
    p2 = d2.charts["sc.ooo_removal"].port("inp", False)
    assert p2 is not None and p2.width == 5


def test_boolean_block_parameters_from_strings() -> None:
    from ncs_fsm.blocks.basic import Wire
    from ncs_fsm.diagram.build import build as build_diagram
    from ncs_fsm.simulate import load

    d = build_diagram(load(), {"sc.network": "false"})
    assert isinstance(next(b for b in d.blocks if b.name == "sc"), Wire)
    assert "ca" in d.links and "sc" not in d.links
    with pytest.raises(ValueError, match="'network' must be true or false"):
        from ncs_fsm.diagram.build import _flag
        _flag("maybe", "network")


def test_logging_a_dense_port_is_a_build_error(tmp_path: Path) -> None:
    from ncs_fsm.diagram.build import build as build_diagram
    from ncs_fsm.errors import LoadError

    root = Path(__file__).resolve().parent.parent
    text = (root / "charts" / "paper_loop.yaml").read_text(encoding="utf-8")
    text = text.replace("  u_rx: u_rx.out\n", "  u_rx: u_rx.out\n  yd: plant.dense\n")
    for name in ("packet_drop.yaml", "random_delay.yaml", "ooo_removal.yaml"):
        (tmp_path / name).write_text((root / "charts" / name).read_text(encoding="utf-8"))
    path = tmp_path / "loop.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(LoadError) as info:
        build_diagram(load_diagram_spec(str(path)))
    assert "log.yd: 'plant.dense' is a dense signal; only value and packet signals can be " \
           "logged" in str(info.value)


# ------------------------------------------------- values checked where they are given
def test_infinite_and_huge_block_values_are_located(tmp_path: Path) -> None:
    text = small_text().replace("{type: step, time: 0.0,", "{type: step, time: .inf,")
    d = only(build_errors(tmp_path, text)[1])  # was an OverflowError from round(inf)
    assert (d.line, d.place, d.message) == (line_of(text, "time: .inf"), "blocks.ref.time",
                                            "expected a finite number of seconds >= 0, got inf")
    text = small_text().replace("  kp: 0.2", "  kp: " + "9" * 400)
    d = only(build_errors(tmp_path, text)[1])  # was an OverflowError from float()
    assert (d.line, d.place) == (line_of(text, "{type: pi"), "blocks.pi.kp")
    assert d.message == ("expected a finite number, got an integer of 400 digits (diagram "
                         f"parameter 'kp', line {line_of(text, '  kp: 999')})")
    text = small_text().replace("w2: 1.0}", "w2: -1.0}")
    d = only(build_errors(tmp_path, text)[1])
    assert (d.place, d.message) == ("blocks.cost.w2", "expected a finite number >= 0, got -1.0")


@pytest.mark.parametrize(("key", "value", "message"), [
    ("plant.dead_time", "-1", "--set plant.dead_time=-1: expected a finite number of seconds "
                              ">= 0, got '-1'"),
    ("pi.kp", "nan", "--set pi.kp=nan: expected a finite number, got 'nan'"),
    ("act.period", 0.0, "--set act.period=0.0: expected a finite number of seconds > 0, got 0.0"),
    ("plant.num", "5", "--set plant.num=5: expected a non-empty list of finite numbers, got '5'"),
])
def test_bad_block_overrides_name_the_option(key: str, value: Any, message: str) -> None:
    with pytest.raises(ParameterError) as info:
        build(load_diagram_spec(str(SMALL)), {key: value})
    assert str(info.value) == message


def test_a_diagram_parameter_override_is_named_where_it_is_used(tmp_path: Path) -> None:
    d = only(build_errors(tmp_path, small_text(), {"kp": "inf"})[1])
    assert d.place == "blocks.pi.kp"
    assert d.message == ("expected a finite number, got inf (diagram parameter 'kp' = inf, "
                         "overridden)")


def test_horizon_and_base_step_are_bounded(tmp_path: Path) -> None:
    from ncs_fsm.diagram.values import MAX_HORIZON_STEPS

    text = small_text().replace("horizon: 5.0", "horizon: 1.0e+9")
    d = only(build_errors(tmp_path, text)[1])
    assert (d.line, d.place, d.message) == (
        line_of(text, "horizon:"), "horizon",
        f"limit max_horizon_steps ({MAX_HORIZON_STEPS}) exceeded: a horizon of 1e+09 s is "
        "1e+11 base steps of 0.01 s")
    spec = load_diagram_spec(str(SMALL))
    assert build(spec, horizon=MAX_HORIZON_STEPS * 0.01).ticks == MAX_HORIZON_STEPS
    with pytest.raises(ParameterError, match=r"^horizon: limit max_horizon_steps"):
        build(spec, horizon=1e9)
    with pytest.raises(ParameterError) as info:
        build(spec, horizon=-1)  # used to give numpy's "negative dimensions" when run
    assert str(info.value) == ("horizon must be a positive number of seconds: expected a finite "
                               "number of seconds > 0, got -1")
    for bad in (0.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="^base_step must be a positive number"):
            build(spec, base_step=bad)
    text = small_text().replace("dead_time: 0.5", "dead_time: 1.0e+9")
    d = only(build_errors(tmp_path, text)[1])
    assert d.place == "blocks.plant.dead_time"
    assert d.message.startswith(f"limit max_horizon_steps ({MAX_HORIZON_STEPS}) exceeded: a "
                                "dead time of 1e+09 s")


def test_chart_parameter_ranges_on_every_diagram_path(tmp_path: Path) -> None:
    text = small_text().replace(f"      - {CHARTS}/packet_drop.yaml\n",
                                f"      - chart: {CHARTS}/packet_drop.yaml\n"
                                "        set:\n"
                                "          ratio: 10\n"
                                "          p: 1.5\n")
    d = only(build_errors(tmp_path, text, {"net": True})[1])  # the file's set: entry
    assert (d.line, d.place, d.message) == (
        line_of(text, "p: 1.5"), "blocks.link.charts[0].set.p",
        "parameter 'p' is 1.5, outside its declared range [0, 1]")
    spec = load_diagram_spec(str(PAPER))
    with pytest.raises(ParameterError) as info:  # an override, as from --set
        build(spec, {"sc.packet_drop.p": "2"})
    assert str(info.value) == ("--set sc.packet_drop.p=2: parameter 'p' is 2.0, outside its "
                               "declared range [0, 1]")
    with pytest.raises(ParameterError, match=r"parameter 'delay_max' is -1\.0, outside"):
        build(spec, {"ca.random_delay.delay_max": -1})
    with pytest.raises(LoadError) as info2:  # a diagram parameter the charts use
        build(spec, {"p_drop": 1.5})
    assert [d.place for d in info2.value.diagnostics] == ["blocks.ca.charts[0].set.p",
                                                          "blocks.sc.charts[0].set.p"]
    assert info2.value.diagnostics[0].message == (
        "parameter 'p' is 1.5, outside its declared range [0, 1] (diagram parameter 'p_drop' = "
        "1.5, overridden)")
    assert build(spec, {"sc.packet_drop.p": 1, "p_drop": 0}).params["p_drop"] == 0  # the bounds


def test_misspelt_override_of_a_stage_gets_a_suggestion() -> None:
    with pytest.raises(ParameterError) as info:
        build(load_diagram_spec(str(PAPER)), {"sc.pakcet_drop.p": 0.3})
    assert str(info.value) == ("--set sc.pakcet_drop.p: no such block parameter; did you mean "
                               "'sc.packet_drop.p'?")


def test_each_chart_file_is_loaded_once_per_build_and_shared(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from collections import Counter

    import ncs_fsm.diagram.values as values

    loads: Counter[str] = Counter()
    real = values.load_chart_node

    def counting(root: Any, path: str) -> Any:
        loads[Path(path).name] += 1
        return real(root, path)

    monkeypatch.setattr(values, "load_chart_node", counting)
    monkeypatch.setattr(values, "_SHARED", type(values._SHARED)())
    build(load_diagram_spec(str(PAPER)))
    assert loads == {"packet_drop.yaml": 1, "random_delay.yaml": 1, "ooo_removal.yaml": 1}
    # and the next builds of the process share the models while the files' text is the same
    build(load_diagram_spec(str(PAPER)), {"p_drop": 0.3})
    assert loads == {"packet_drop.yaml": 1, "random_delay.yaml": 1, "ooo_removal.yaml": 1}


def test_a_plant_that_cannot_be_discretised_is_located(tmp_path: Path,
                                                        recwarn: pytest.WarningsRecorder) -> None:
    # found by the fuzz test: scipy only warned (BadCoefficients) and the run went on
    text = small_text().replace("num: [5.0]", "num: [1.0e-320]")
    d = only(build_errors(tmp_path, text)[1])
    assert (d.line, d.place) == (line_of(text, "num: [1.0e-320]"), "blocks.plant.num")
    assert d.message.startswith("this transfer function cannot be discretised at a 0.01 s step: "
                                "Badly conditioned filter coefficients")
    assert not recwarn.list
    text = small_text().replace("num: [5.0]", "num: [1.0, 2.0, 3.0]")  # improper
    d = only(build_errors(tmp_path, text)[1])
    assert d.place == "blocks.plant" and "transfer function is improper" in d.message


def test_shared_chart_models_are_thread_safe(monkeypatch: pytest.MonkeyPatch) -> None:
    """Threads of one process (a Dask worker's) share the chart models: a hit that another
    thread evicts between the lookup and the move to the end was a KeyError. The store below
    yields the GIL inside its lookup, so that the eviction lands there without the lock."""
    import threading
    import time
    from collections import OrderedDict

    import ncs_fsm.diagram.values as values

    class Slow(OrderedDict):  # type: ignore[type-arg]
        def get(self, key: Any, default: Any = None) -> Any:
            got = super().get(key, default)
            time.sleep(0.002)
            return got

    monkeypatch.setattr(values, "_SHARED", Slow())
    monkeypatch.setattr(values, "SHARED_MODELS", 1)
    charts = [str(PAPER.parent / n) for n in ("packet_drop.yaml", "random_delay.yaml")]
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(12):
                values.shared_chart(charts[(i + k) % 2])
        except BaseException as exc:  # noqa: BLE001 - the test reports it
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors


def test_a_base_step_given_that_divides_no_rate_is_one_line() -> None:
    """The audit: ``simulate --base-step 0.003`` printed nine located lines, one per block,
    for one bad option value."""
    spec = load_diagram_spec(str(PAPER))
    with pytest.raises(ParameterError) as info:
        build(spec, base_step=0.003, horizon=1.0)
    assert str(info.value) == ("base_step: 0.003 s is not a divisor of every sample time: "
                               "blocks.actuator.period (paper_loop.yaml:24) is 0.1 s, and 8 more")
    with pytest.raises(ParameterError) as info:
        build(spec, base_step=0.02, horizon=1.0)
    assert str(info.value).endswith("blocks.ca.charts[0].sample_time (paper_loop.yaml:28) is "
                                    "0.01 s, and 3 more")
