"""Gear tables of the shipped layouts against hand computation with their sources' formulas, and
the layout language's checks (one line, exit 2, naming file and field)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from twin.errors import TwinInputError
from twin.io.layouts import list_models, load_layout
from twin.model.gears import gear_table

RTOL = 1e-12   # ratios are exact rational functions of the tooth counts or radii


def _ratios(name):
    t = gear_table(load_layout(name))
    return {g.name: g.ratio for g in t.gears if g.ratio is not None}, t


def test_modular_gear_table_is_both_trains_multiplied():
    # paper Sec. 3: one of C_ru1, C_ru2, C_u with one of C_ro1, C_ro2, C_o; k = 1 + r_r / r_s
    # (Willis with the ring held), Table 5 radii for sets 1-2 and the layout's for sets 3-4
    p = load_layout("modular").nominal()
    k = {i: 1 + p[f"r_r{i}"] / p[f"r_s{i}"] for i in (1, 2, 3, 4)}
    under = {"C_ru1": k[1], "C_ru2": k[2], "C_u": 1.0}
    over = {"C_ro1": 1 / k[3], "C_ro2": 1 / k[4], "C_o": 1.0}
    expected = sorted((under[u] * over[o], {u, o}) for u in under for o in over)[::-1]
    ratios, t = _ratios("modular")
    assert t.forward == tuple(f"gear{i}" for i in range(1, 10)) and t.reverse == ()
    for i, (ratio, closed) in enumerate(expected, start=1):
        g = t.gear(f"gear{i}")
        assert set(g.closed) == closed and g.ratio == pytest.approx(ratio, rel=RTOL), g
    assert ratios["gear1"] == pytest.approx(3.9958, abs=5e-5)   # PAPER_NOTES: 3.9958 (gear 1)
    assert ratios["gear2"] == pytest.approx(2.6676, abs=5e-5)   # and 2.6676 (gear 2)
    # the shifts between adjacent gears: what closes is what the next gear has and this lacks
    for s in t.shifts:
        a, b = set(t.gear(s.from_gear).closed), set(t.gear(s.to_gear).closed)
        assert set(s.close) == b - a and set(s.open) == a - b


def test_ravigneaux_aod_ratios_are_the_tsb_formulas():
    # ATRA TSB 89-30: 1st ring/rear sun, 2nd (rear + front sun)/rear sun x ring/(ring + front sun),
    # 3rd direct, 4th ring/(ring + front sun); reverse -ring/front sun
    zf, zr_sun, zr = 30, 36, 72
    ratios, t = _ratios("ravigneaux_aod")
    assert ratios == pytest.approx({"gear1": zr / zf, "gear2": (zf + zr_sun) / zf * zr / (zr + zr_sun), "gear3": 1.0,
                                    "gear4": zr / (zr + zr_sun), "R1": -zr / zr_sun}, rel=RTOL)
    assert round(ratios["gear1"], 2) == 2.40 and round(ratios["gear2"], 2) == 1.47   # as the TSB prints them
    assert round(ratios["gear4"], 2) == 0.67
    assert t.forward == ("gear1", "gear2", "gear3", "gear4") and t.reverse == ("R1",)


def test_ev_two_speed_ratios_and_dog_clutches():
    # two external meshes per gear: (z_wheel / z_pinion) (z_diff / z_final pinion)
    ratios, _ = _ratios("ev_two_speed")
    assert ratios == pytest.approx({"gear1": 60 / 14 * 69 / 19, "gear2": 51 / 23 * 69 / 19}, rel=RTOL)
    lay = load_layout("ev_two_speed")
    assert {c.engagement for c in lay.clutches} == {"dog"}
    # the slip window is given in rpm in the layout and held in rad/s: 30 rpm = pi rad/s
    assert lay.parameters["dog_window"].unit == "rad/s"
    assert lay.nominal()["dog_window"] == pytest.approx(3.141592653589793, rel=1e-12)


def test_underdrive_gear_table_unchanged():
    ratios, _ = _ratios("underdrive")   # PAPER_NOTES reference values from Table 5
    assert ratios["gear1"] == pytest.approx(3.9958, abs=5e-5) and ratios["gear2"] == pytest.approx(2.6676, abs=5e-5)


@pytest.mark.parametrize("name", list_models())
def test_every_listed_gear_of_every_model_is_one_dof_or_named_otherwise(name):
    t = gear_table(load_layout(name))
    for g in t.gears:
        assert (g.dof == 1) == (g.ratio is not None) or g.name in ("neutral", "tieup"), g


_BASE = """
name = "bad"
input = "a"
output = "b"
{top}
[members.a]
gears = [{{ name = "ga", inertia = "I", radius = "r" }}]
[members.b]
gears = [{{ name = "gb", inertia = "I", radius = "r" }}]
{body}
[parameters]
I = {{ value = 0.01, unit = "kg m^2", source = "test" }}
r = {{ value = 0.02, unit = "m", source = "test" }}
i = {{ value = 2.0, unit = "-", source = "test" }}
cap = {{ value = 5.0, unit = "N m", source = "test" }}
[controller]
kp = 1.0
ki = 1.0
kd = 0.0
torque_limit_Nm = 10.0
"""
_FD = '[[sets]]\ntype = "fixed_ratio"\nname = "fd"\na = "a"\nb = "b"\nratio = "i"\n'


@pytest.mark.parametrize("top, body, field", [
    ('gears = "all"', '[[sets]]\ntype = "spiral"\nname = "x"\n', "sets[0].type"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "brake"\nmember = "a"\ncapacity = "cap"\nengagement = "magnetic"\n',
     "clutches.C.engagement"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "brake"\nmember = "a"\ncapacity = "cap"\nengagement = "dog"\n',
     "clutches.C.slip_window"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "brake"\nmember = "a"\ncapacity = "cap"\nengagement = "dog"\n'
     'slip_window = "cap"\n', "clutches.C.slip_window"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "clutch"\nmember = "a"\ncapacity = "cap"\n', "clutches.C.other"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "brake"\nmember = "a"\nother = "b"\ncapacity = "cap"\n', "clutches.C.other"),
    ('gears = "all"', _FD + '[clutches.C]\nkind = "brake"\nmember = "a"\ncapacity = "cap"\ngears = "all"\n', "clutches.C.gears"),
    ('gears = "all"', '[[couplings]]\nname = "row"\nterms = { a = "1", b = "-2*nope" }\n', "couplings[0].terms.b"),
    ('gears = "some"', _FD, "gears"),
    ('gears = "all"', '[[sets]]\ntype = "gear_pair"\nname = "gp"\na = "a"\nb = "b"\nr_a = "r"\nr_b = "r"\n'
     '[[sets]]\ntype = "fixed_ratio"\nname = "gp"\na = "a"\nb = "b"\nratio = "i"\n', "sets"),
    ('gears = "all"', _FD, "params.i"),   # a zero ratio
])
def test_bad_layouts_are_refused_naming_the_field(tmp_path, top, body, field):
    path = tmp_path / "layout.toml"
    text = _BASE.format(top=top, body=body)
    path.write_text(text.replace("value = 2.0", "value = 0.0") if field == "params.i" else text)
    with pytest.raises(TwinInputError) as exc:
        load_layout(path)
    assert exc.value.field == field, str(exc.value)


def test_a_bare_coupling_row_makes_a_gear(tmp_path):
    # w_a - 2 w_b = 0 from [[couplings]]: ratio 2 with no clutch at all
    path = tmp_path / "layout.toml"
    path.write_text(_BASE.format(top='gears = "all"', body='[[couplings]]\nname = "row"\nterms = { a = "1", b = "-i" }\n'))
    lay = load_layout(path)
    assert dict(lay.gears) == {"gear1": ()}
    assert gear_table(lay).gear("gear1").ratio == pytest.approx(2.0, rel=RTOL)


def test_coupling_kind_reads_as_clutch(tmp_path):
    path = tmp_path / "layout.toml"
    body = ('[members.c]\ngears = [{ name = "gc", inertia = "I", radius = "r" }]\n'
            '[[sets]]\ntype = "double_pinion"\nname = "dp"\nsun = "a"\ncarrier = "c"\nring = "b"\ninner = "pi"\n'
            'outer = "po"\nr_s = "r"\nr_pi = "rp"\nr_po = "rp"\nr_r = "rr"\nI_pi = "Ip"\nm_pi = "mp"\nI_po = "Ip"\n'
            'm_po = "mp"\nn_planets = "n"\n'
            '[clutches.B]\nkind = "brake"\nmember = "c"\ncapacity = "cap"\n'
            '[clutches.C]\nkind = "coupling"\nmember = "a"\nother = "b"\ncapacity = "cap"\n')
    text = _BASE.format(top='gears = "all"', body=body).replace("[parameters]", "[parameters]\n"
        'rp = { value = 0.008, unit = "m", source = "t" }\nrr = { value = 0.0437, unit = "m", source = "t" }\n'
        'Ip = { value = 1e-5, unit = "kg m^2", source = "t" }\nmp = { value = 0.3, unit = "kg", source = "t" }\n'
        'n = { value = 3, unit = "1", source = "t" }')
    path.write_text(text)
    lay = load_layout(path)
    assert lay.clutch("C").kind == "clutch"
    # double pinion, carrier held: sun and ring turn the same way, w_s / w_r = r_r / r_s
    t = gear_table(lay)
    assert t.gear("gear1").ratio == pytest.approx(0.0437 / 0.02, rel=RTOL)
    assert set(t.gear("gear1").closed) == {"B"} and set(t.gear("gear2").closed) == {"C"}


def test_twin_gears_command_and_bad_model_exit_2():
    ok = subprocess.run([sys.executable, "-m", "twin", "gears", "modular"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and "gear9" in ok.stdout and "close C_ru2; open C_ru1" in ok.stdout, ok.stderr
    bad = subprocess.run([sys.executable, "-m", "twin", "gears", "modulr"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "modular" in bad.stderr


_UNDERDRIVE = (Path(__file__).resolve().parents[2] / "models" / "underdrive" / "layout.toml").read_text()


@pytest.mark.parametrize("old, new, field", [
    # a unit the twin does not know would leave the value unchecked (a negative damping ran)
    ('c_c = { value = 1.0e-3, unit = "N m s/rad"', 'c_c = { value = -0.05, unit = "Nms/rad"', "parameters.c_c.unit"),
    # a known unit in the wrong role: a capacity in kg, a planet count in m
    ('tau_c_r1 = { value = 6.0, unit = "N m"', 'tau_c_r1 = { value = 6.0, unit = "kg"', "clutches.C_ru1.capacity"),
    ('n_planets = { value = 3, unit = "1"', 'n_planets = { value = 2.5, unit = "m"', "pgs[0].n_planets"),
    # an unknown key would be dropped (the carrier's damping lost)
    ('damping = "c_c"', 'dampin = "c_c"', "members.carrier.dampin"),
    ('{ name = "carrier_frame", inertia = "I_c", radius = "r_c" }',
     '{ name = "carrier_frame", inertia = "I_c", radius = "r_c", mass = "I_c" }', "members.carrier.gears[0].mass"),
    ('[gears.gear1]\nclosed = ["C_ru1"]', '[gears.gear1]\nclosed = ["C_ru1"]\nopen = ["C_ru2"]', "gears.gear1.open"),
    ('source = "Table 5" }\nr_p1', 'source = "Table 5", scale = 2 }\nr_p1', "parameters.r_s1.scale"),
    ('torque_limit_Nm = 10.0', 'torque_limit = 10.0\ntorque_limit_Nm = 10.0', "controller.torque_limit"),
    # a name that is not a name in MuJoCo's XML, or names that collide in the model
    ('name = "ring1_gear"', 'name = \'ring1" pos="0 0 5\'', "members.ring1.gears[0].name"),
    ('name = "carrier_frame"', 'name = "sun"', "members.sun"),
    ('name = "underdrive"', 'name = "../../x/underdrive"', "name"),
    # one member in two roles of a set, a clutch listed twice in a gear, no gear
    ('ring = "ring1"', 'ring = "sun"', "pgs[0].ring"),
    ('closed = ["C_ru1", "C_ru2"]', 'closed = ["C_ru1", "C_ru1"]', "gears.tieup.closed"),
    ('closed = ["C_ru1"]\n', 'closed = [["C_ru1"]]\n', "gears.gear1.closed"),
])
def test_layout_mistakes_that_once_ran_are_refused_naming_the_field(tmp_path, old, new, field):
    assert old in _UNDERDRIVE
    path = tmp_path / "layout.toml"
    path.write_text(_UNDERDRIVE.replace(old, new, 1))
    with pytest.raises(TwinInputError) as exc:
        load_layout(path)
    assert exc.value.field == field, str(exc.value)
    assert "\n" not in str(exc.value)


def test_an_empty_gears_table_is_refused(tmp_path):
    text = _UNDERDRIVE
    start, end = text.index("[gears.gear1]"), text.index("# Nominal parameters")
    path = tmp_path / "layout.toml"
    path.write_text(text[:start] + "[gears]\n" + text[end:])
    with pytest.raises(TwinInputError) as exc:
        load_layout(path)
    assert exc.value.field == "gears"


def test_a_description_cannot_write_into_the_model(tmp_path):
    # the description is an XML comment in the MJCF: "-->" in it must not close the comment and
    # let the rest become model elements
    import mujoco

    from twin.io.layouts import model_xml

    inject = "x --> <actuator><general joint='carrier' gainprm='1'/></actuator> <!-- y"
    path = tmp_path / "layout.toml"
    path.write_text(_UNDERDRIVE.replace('description = "Two simple', f'description = "{inject} Two simple', 1))
    m = mujoco.MjModel.from_xml_string(model_xml(load_layout(path)))
    base = mujoco.MjModel.from_xml_string(model_xml(load_layout("underdrive")))
    assert m.nu == base.nu


def test_a_layout_files_model_is_written_beside_it(tmp_path):
    from twin.io.layouts import model_file

    path = tmp_path / "layout.toml"
    path.write_text(_UNDERDRIVE)
    assert model_file(load_layout(path)) == tmp_path / "underdrive.xml"


def _park_layout(tmp_path):
    """The underdrive with a brake on the input (gear 'hold') and one on the output ('park'): each
    a state of one degree of freedom in which the input or the output stands still."""
    extra = ('[clutches.Bin]\nkind = "brake"\nmember = "sun"\ncapacity = "tau_c_r1"\n'
             '[clutches.P]\nkind = "brake"\nmember = "carrier"\ncapacity = "tau_c_r1"\n')
    text = _UNDERDRIVE.replace("# Gears: the named", extra + "# Gears: the named", 1)
    text = text.replace("[gears.neutral]", '[gears.hold]\nclosed = ["Bin"]\n[gears.park]\nclosed = ["P"]\n[gears.neutral]', 1)
    path = tmp_path / "layout.toml"
    path.write_text(text)
    return path


def test_a_gear_that_holds_the_input_or_the_output_has_no_ratio_in_the_summary(tmp_path):
    from twin.io.scenario import parse_scenario
    from twin.report.summary import gear_ratios

    path = _park_layout(tmp_path)
    table = {"name": "park", "model": str(path), "run": {"duration_s": 0.1, "timestep_s": 1e-4,
                                                          "initial_gear": "gear1", "start": "steady"}}
    sc = parse_scenario(table, str(tmp_path / "park.toml"))
    ratios = gear_ratios(sc)
    assert set(ratios) == {"gear1", "gear2"}, ratios     # twin gears: hold and park have none
    assert ratios["gear1"] == pytest.approx(3.9958, abs=1e-4)


def test_a_steady_start_in_a_gear_that_holds_the_input_is_refused(tmp_path):
    from twin.io.scenario import parse_scenario

    path = _park_layout(tmp_path)
    table = {"name": "hold", "model": str(path), "run": {"duration_s": 0.1, "timestep_s": 1e-4,
                                                          "initial_gear": "hold", "start": "steady"}}
    with pytest.raises(TwinInputError) as exc:
        parse_scenario(table, str(tmp_path / "hold.toml"))
    assert exc.value.field == "run.start" and "holds the input" in str(exc.value)


def test_finding_every_gear_of_too_many_clutches_is_refused_before_the_search(tmp_path, monkeypatch):
    # 17 clutches: 2^17 combinations (16 took about 8 s); refused before any search, naming gears
    import twin.io.layouts as layouts
    from twin.model.gears import MAX_FIND_CLUTCHES

    def no_search(*args):
        raise AssertionError("the search ran before the refusal")

    monkeypatch.setattr(layouts, "find_gears", no_search)

    n = MAX_FIND_CLUTCHES + 1
    body = _FD + "".join(f'[clutches.B{i}]\nkind = "brake"\nmember = "a"\ncapacity = "cap"\n' for i in range(n))
    path = tmp_path / "layout.toml"
    path.write_text(_BASE.format(top='gears = "all"', body=body))
    with pytest.raises(TwinInputError) as exc:
        load_layout(path)
    assert exc.value.field == "gears" and f"2^{n}" in str(exc.value)
