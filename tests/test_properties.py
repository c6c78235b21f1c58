"""Property tests (hypothesis) of the reduced model and of the two input parsers.

Reduced model, over random admissible parameter sets (radii with r_r = r_s + 2 r_p, positive
inertias and masses, 1 to 5 planets per set), random pre-event velocities and impulses: the jump
does not depend on the complement T; it conserves the generalized momentum T^T M v of the new
topology when no impulse acts (and balances it, T^T M dv = T^T iota, when one does); a plastic
lock never gains energy, in every gear of the layout (tie-up and neutral included); the gear
ratios are 1 + r_r/r_s of the held set.

Parsers: the scenario parser (``parse_scenario`` on random TOML-like dicts, ``load_scenario`` on
random bytes and garbled TOML) and the recording reader (random bytes, random text, garbled valid
recordings) either accept the input or raise ``TwinInputError`` whose text is one line naming the
file; never any other exception. What they accept is then valid.

The last section holds the bad input these tests found escaping as another exception or a
multi-line message; each now ends in a one-line TwinInputError.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, reject, settings
from hypothesis import strategies as st

from twin.cli import main
from twin.effects import EFFECTS
from twin.errors import TwinInputError
from twin.io.layouts import MODELS_DIR, load_layout
from twin.io.recording import REQUIRED_COLUMNS, read_recording
from twin.io.scenario import _SCHEMA, _TABLES, load_scenario, parse_scenario
from twin.model.layout import check_params
from twin.model.reduced import build_reduced, jump_eq11, jump_general

LAYOUT = load_layout("underdrive")
METHODS = ("svd", "qr", "independent")
GEARS = tuple(LAYOUT.gears)                 # gear1, gear2, neutral, tieup
WHERE = "fuzz_scenario.toml"

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    """One folder for the fuzzed files (each example overwrites the last one's)."""
    return tmp_path_factory.mktemp("fuzz")


def one_line(text: str) -> bool:
    """One line in every sense str.splitlines knows (\\n, \\r, \\v, \\f, \\x1c-\\x1e, \\x85, ...)."""
    return len(text.splitlines()) == 1


# =============================================================================================
# the reduced model


def log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi), allow_nan=False).map(lambda x: 10.0 ** x)


@st.composite
def admissible_params(draw):
    """A random parameter set the layout admits: r_r = r_s + 2 r_p exactly, everything positive."""
    changes = {}
    for s in LAYOUT.pgs:
        r_s, r_p = draw(log_uniform(0.005, 0.1)), draw(log_uniform(0.003, 0.06))
        changes.update({s.r_s: r_s, s.r_p: r_p, s.r_r: r_s + 2 * r_p,
                        s.I_p: draw(log_uniform(1e-6, 1e-2)), s.m_p: draw(log_uniform(0.01, 3.0))})
    for m in LAYOUT.members:
        for g in m.gears:
            changes[g.inertia] = draw(log_uniform(1e-5, 0.5))
    changes["n_planets"] = float(draw(st.integers(1, 5)))
    params = LAYOUT.nominal().replace(**changes)
    try:
        check_params(LAYOUT, params, "hypothesis")   # admissible by the layout's own rules
    except TwinInputError:
        reject()   # (if a stricter rule is added, e.g. room for the planets around the sun)
    return params


@st.composite
def jump_cases(draw, *, with_impulse: bool = True):
    """(reduced model, gear, v-, impulse) with v- arbitrary (in general not admissible)."""
    red = build_reduced(LAYOUT, draw(admissible_params()))
    n = len(red.coords)
    vec = st.lists(st.floats(-100.0, 100.0, allow_nan=False), min_size=n, max_size=n).map(np.array)
    v_minus = draw(vec)
    impulse = draw(vec) * 0.01 if with_impulse else np.zeros(n)
    return red, draw(st.sampled_from(GEARS)), v_minus, impulse


def _scale(*arrays) -> float:
    return max([1.0] + [float(np.abs(a).max()) for a in arrays if np.size(a)])


def test_equal_ratio_sets_keep_the_independent_complement_well_conditioned():
    # Both sets of ratio r_r/r_s = 2.2 tie ring 1 to ring 2 in neutral; rings-first would take both
    # as independent and leave T with cond 5e5 (a hypothesis example: the jump then differed from
    # the SVD complement's by 1.4e-7 rad/s). The choice must keep cond(T) near the SVD's (1) and
    # the jump must agree to 1e-8 of its scale, the same tolerance as the property below.
    params = LAYOUT.nominal().replace(
        r_s1=0.0072638354994121876, r_p1=0.004358313497008446, r_r1=0.01598046249342908,
        r_s2=0.00999999999999999, r_p2=0.005999885038003629, r_r2=0.021999770076007247,
        I_s1=0.1, I_s2=0.1, I_p1=0.01, I_p2=0.01, I_c=0.1, I_r1=0.1, I_r2=0.1, m_p1=1.0, m_p2=1.0, n_planets=1.0)
    red = build_reduced(LAYOUT, params)
    topo = red.topology("neutral")
    assert np.linalg.cond(red.complement(topo, "independent")) < 100.0
    v_minus, impulse = np.zeros(len(red.coords)), np.eye(len(red.coords))[-1] * 0.01
    np.testing.assert_allclose(red.jump(topo, v_minus, impulse, "independent"),
                               red.jump(topo, v_minus, impulse, "svd"), rtol=0, atol=1e-8)


@FAST
@given(jump_cases())
def test_jump_is_the_same_for_every_complement(case):
    red, gear, v_minus, impulse = case
    topo = red.topology(gear)
    jumps = {m: red.jump(topo, v_minus, impulse, m) for m in METHODS}
    scale = _scale(v_minus, *jumps.values())
    for m in METHODS[1:]:
        np.testing.assert_allclose(jumps[m], jumps["svd"], rtol=0, atol=1e-8 * scale, err_msg=f"{gear}: {m} vs svd")
    # and the post-event velocity is admissible in the new topology
    np.testing.assert_allclose(topo.phi @ jumps["svd"], 0.0, atol=1e-9 * scale, err_msg=f"{gear}: Phi v+ != 0")


@FAST
@given(jump_cases())
def test_momentum_balance_in_the_new_topology(case):
    # T^T M (v+ - v-) = T^T iota for every complement; with iota = 0 the momentum is conserved
    red, gear, v_minus, impulse = case
    topo = red.topology(gear)
    for iota in (np.zeros_like(impulse), impulse):
        for m in METHODS:
            T = red.complement(topo, m)
            v_plus = jump_general(T, red.M, v_minus, iota)
            lhs, rhs = T.T @ red.M @ (v_plus - v_minus), T.T @ iota
            scale = _scale(T.T @ red.M @ v_minus, rhs)
            np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9 * scale, err_msg=f"{gear} ({m})")


@FAST
@given(jump_cases(with_impulse=False))
def test_a_plastic_lock_never_gains_energy(case):
    red, _, v_minus, _ = case
    ke_before = 0.5 * v_minus @ red.M @ v_minus
    for gear in GEARS:   # every gear of the layout, tie-up and neutral included
        for m in METHODS:
            v_plus = red.jump(red.topology(gear), v_minus, np.zeros_like(v_minus), m)
            ke_after = 0.5 * v_plus @ red.M @ v_plus
            assert ke_after <= ke_before * (1 + 1e-10) + 1e-300, (gear, m, ke_before, ke_after)
    # tie-up has no freedom left, and everything stops, unless both sets have the same ratio (then
    # holding both rings binds nothing more than holding one: one freedom is left)
    p = red.params
    ratios = [1 + p[s.r_r] / p[s.r_s] for s in LAYOUT.pgs]
    n_free = red.complement(red.topology("tieup")).shape[1]
    if abs(ratios[0] - ratios[1]) > 1e-6 * ratios[0]:
        assert n_free == 0
        assert np.all(red.jump(red.topology("tieup"), v_minus, np.zeros_like(v_minus)) == 0.0)
    elif ratios[0] == ratios[1]:
        assert n_free == 1


@FAST
@given(jump_cases())
def test_eq11_is_the_general_form_for_an_admissible_pre_event_velocity(case):
    red, gear, v_any, impulse = case
    T = red.complement(red.topology(gear))
    assume(T.shape[1] > 0)
    v_minus = T @ red.reduced_coordinates(T, v_any)     # made admissible in the new topology
    v_plus = jump_general(T, red.M, v_minus, impulse)
    scale = _scale(v_minus, v_plus)
    np.testing.assert_allclose(v_plus - v_minus, T @ jump_eq11(T, red.M, impulse), rtol=0, atol=1e-8 * scale)


@FAST
@given(admissible_params())
def test_gear_ratios_are_one_plus_ring_over_sun_of_the_held_set(params):
    red = build_reduced(LAYOUT, params)
    checked = 0
    for gear, closed in LAYOUT.gears.items():
        if len(closed) != 1 or LAYOUT.clutch(closed[0]).kind != "brake":
            continue
        held = next(s for s in LAYOUT.pgs if s.ring == LAYOUT.clutch(closed[0]).member)
        expected = 1.0 + params[held.r_r] / params[held.r_s]
        assert red.gear_ratio(gear) == pytest.approx(expected, rel=1e-9), gear
        checked += 1
    assert checked == 2   # gear1 (ring 1 held) and gear2 (ring 2 held)
    assert red.complement(red.topology("neutral")).shape[1] == 2


# =============================================================================================
# the scenario parser

# No control characters, surrogates or line/paragraph separators: a newline or a NUL in a value
# is a known gap (see the end of this file), pinned separately.
SAFE_TEXT = st.text(st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp")), max_size=10)
NAMES = ["gear1", "gear2", "neutral", "tieup", "gear3", "Gear1", "ideal", "friction", "rest", "steady",
         "underdrive", "input", "output", "sun", "carrier", "ring1", "ring2", "C_ru1", "phase1", "paper",
         "input_speed_rpm", "output_speed_rpm", ""]
SCALARS = st.one_of(
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),          # TOML integers are 64-bit
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 2, 3, 0.0, -0.0, 1e-300, 1e300, 1e-4, 5e-4, 2e-3, 0.01, 0.05, 0.3, 0.5, 2.0,
                     6.0, 1e9, 269.0, 2.26]),
    SAFE_TEXT,
    st.sampled_from(NAMES),
    st.dates(), st.datetimes(), st.times(),
)
TOML_VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=3)
                           | st.dictionaries(SAFE_TEXT, inner, max_size=3), max_leaves=6)

PARAM_NAMES = list(LAYOUT.parameters)
PAPER_KEYS = ["phase", "event_interval_s", "fit_member", "fit_target_rad_s", "fit_interval", "jump",
              "jump_delay_s"]


def _near_misses(keys):
    """Known keys, and each with one letter dropped, doubled or upper-cased (near misses)."""
    out = list(keys)
    for k in keys:
        if len(k) > 2:
            out += [k[:1] + k[2:], k[:2] + k[1:], k.upper()]
    return out


TOP_KEYS = _near_misses(list(_SCHEMA[""]) + sorted(_TABLES))
TABLE_KEYS = {t: _near_misses(list(_SCHEMA[t])) for t in _SCHEMA if t and t != "shifts"}
TABLE_KEYS["params"] = _near_misses(PARAM_NAMES)
TABLE_KEYS["paper"] = _near_misses(PAPER_KEYS)
SHIFT_KEYS = _near_misses(list(_SCHEMA["shifts"]))

BASE = {
    "name": "fuzz", "description": "a valid scenario that the strategies garble", "model": "underdrive",
    "run": {"duration_s": 0.5, "timestep_s": 1e-4, "initial_gear": "gear1", "start": "steady",
            "output_rate_hz": 1000},
    "controller": {"set_speed_rpm": 269.0, "kp": 0.1348, "ki": 16.5424, "torque_limit_Nm": 10.0},
    "load": {"torque_Nm": 2.26}, "clutch": {"model": "ideal"}, "comparison": {"settle_window_s": 0.01},
    "params": {"tau_c_r2": 6.0}, "shifts": [{"t_s": 0.2, "to": "gear2"}],
}


def value_for(key: str):
    """Mostly plausible values for a known key (to get past the type checks), else anything."""
    if key in PARAM_NAMES:
        nominal = LAYOUT.parameters[key].value
        plausible = st.sampled_from([nominal, 2 * nominal, 0.5 * nominal, 0.0, -nominal, 1.0])
    elif key in ("t_s", "duration_s", "timestep_s", "settle_window_s", "preroll_s", "event_interval_s",
                 "jump_delay_s", "output_rate_hz", "torque_Nm", "torque_limit_Nm", "set_speed_rpm", "kp", "ki",
                 "kd", "fit_target_rad_s"):
        plausible = st.floats(-1.0, 10.0) | st.sampled_from([1e-4, 5e-4, 0.01, 0.2, 0.5, 1000.0])
    elif key == "phase":
        plausible = st.sampled_from([1, 2, 3])
    else:
        plausible = st.sampled_from(NAMES)
    return st.one_of(plausible, plausible, TOML_VALUES)


@st.composite
def effect_tables(draw):
    eid = draw(st.sampled_from(list(EFFECTS) + ["backlsh", "", "none"]))
    table = {"id": draw(st.one_of(st.just(eid), st.just(eid), TOML_VALUES))}
    eff = EFFECTS.get(eid)
    keys = ([p.name for p in eff.params] + list(eff.options)) if eff else []
    for key in draw(st.lists(st.sampled_from(_near_misses(keys) + ["side", "member", "factor"]), max_size=3)):
        param = eff and next((p for p in eff.params if p.name == key), None)
        if param:
            table[key] = draw(st.one_of(st.floats(param.lower, param.upper), TOML_VALUES))
        else:
            table[key] = draw(st.one_of(st.sampled_from(["input", "output", "sun", "ring1", "input_speed_rpm"]),
                                        TOML_VALUES))
    return table


@st.composite
def garbled_scenarios(draw):
    """The valid BASE with a few keys set to random values, deleted or added (near misses
    included), shifts and [[effects]] / [paper] tables added."""
    raw = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["set", "set", "delete", "table", "shift", "effect", "paper"]))
        if kind == "set":
            table = draw(st.sampled_from(["", "", *TABLE_KEYS]))
            if table:
                key = draw(st.sampled_from(TABLE_KEYS[table]))
                target = raw.setdefault(table, {})
                if not isinstance(target, dict):
                    continue
            else:
                key, target = draw(st.sampled_from(TOP_KEYS)), raw
            target[key] = draw(value_for(key))
        elif kind == "delete":
            path = draw(st.sampled_from([(k,) for k in BASE] + [(t, k) for t in BASE if isinstance(BASE[t], dict)
                                                                 for k in BASE[t]]))
            node = raw
            for p in path[:-1]:
                node = node.get(p, {}) if isinstance(node, dict) else {}
            if isinstance(node, dict):
                node.pop(path[-1], None)
        elif kind == "table":
            raw[draw(st.sampled_from(TOP_KEYS))] = draw(TOML_VALUES)
        elif kind == "shift":
            shifts = raw.get("shifts")
            if isinstance(shifts, list):
                shift = {k: draw(value_for(k)) for k in draw(st.lists(st.sampled_from(SHIFT_KEYS), max_size=3))}
                shifts.append(shift)
        elif kind == "effect":
            raw.setdefault("effects", [])
            if isinstance(raw["effects"], list):
                raw["effects"].append(draw(effect_tables()))
        else:
            raw["paper"] = {k: draw(value_for(k)) for k in draw(st.lists(st.sampled_from(TABLE_KEYS["paper"]),
                                                                         max_size=4))}
    return raw


def random_scenarios():
    keys = st.sampled_from(TOP_KEYS) | SAFE_TEXT
    return st.dictionaries(keys, TOML_VALUES, max_size=6)


def _layout_where(model) -> str | None:
    """The layout file a scenario's model names (errors in it name that file)."""
    if not isinstance(model, str):
        return None
    path = Path(model)
    return str(path if path.suffix else MODELS_DIR / model / "layout.toml")


def _planets_ok(raw) -> bool:
    """A huge planet count allocates a dense M of (2 n + 4)^2: a known gap, pinned below."""
    params = raw.get("params")
    n = params.get("n_planets") if isinstance(params, dict) else None
    return not (isinstance(n, (int, float)) and not isinstance(n, bool) and n > 20)


def check_scenario_outcome(raw) -> None:
    try:
        sc = parse_scenario(raw, WHERE)
    except TwinInputError as exc:
        text = str(exc)
        assert one_line(text), repr(text)
        assert text.startswith(f"{exc.where}: {exc.field}: "), text
        assert exc.where in (WHERE, _layout_where(raw.get("model"))), text
    else:
        spec = sc.spec
        assert spec.duration_s > 0 and 0 < spec.timestep_s <= 1e-3
        assert spec.initial_gear in LAYOUT.gears
        times = [s.t_s for s in spec.shifts]
        assert times == sorted(times) and all(0 < t < spec.duration_s for t in times)
        check_params(LAYOUT, spec.params, WHERE)


@FUZZ
@given(garbled_scenarios())
def test_scenario_parser_on_garbled_scenarios(raw):
    assume(_planets_ok(raw))
    check_scenario_outcome(raw)


@FUZZ
@given(random_scenarios())
def test_scenario_parser_on_random_dicts(raw):
    assume(_planets_ok(raw))
    check_scenario_outcome(raw)


BASE_TOML = """name = "fuzz"
model = "underdrive"
[run]
duration_s = 0.5
timestep_s = 1e-4
initial_gear = "gear1"
[controller]
kp = 0.1348
[clutch]
model = "ideal"
[[shifts]]
t_s = 0.2
to = "gear2"
"""
# No digits: a garbled number can exceed TOML's 64-bit integers, a known gap pinned below.
TOML_GARBAGE = st.sampled_from(list("[]{}=\"'#.,:-+_ \n\t") + ["[[", "]]", '"""', "inf", "nan", "true", "x"])


@st.composite
def garbled_toml(draw):
    text = BASE_TOML
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        if draw(st.booleans()):
            text = text[:i] + draw(TOML_GARBAGE) + text[i:]
        else:
            text = text[:i] + text[i + draw(st.integers(1, 8)):]
    return text.encode()


@FUZZ
@given(st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode), garbled_toml()))
def test_load_scenario_on_random_and_garbled_files(scratch, data):
    path = scratch / "garbled.toml"
    path.write_bytes(data)
    try:
        load_scenario(path)
    except TwinInputError as exc:
        text = str(exc)
        assert one_line(text), repr(text)
        assert str(path) in text or exc.field == "model", text


# =============================================================================================
# the recording reader

META_KEYS = ["sample_rate_hz", "shift_command_s", "set_speed_rpm", "load_torque_Nm"]
TOKENS = ["nan", "NaN", "inf", "-inf", "", " ", "1e400", "-1e400", "1e-400", "abc", "0x10", "1_0", "\"", "#",
          ",", "1,2", "0", "-0", "269", "28.17", "0.001", "1e308", "5e-324", "\ufeff", "\x00", "\u00e9"]


@st.composite
def valid_recording_text(draw):
    rate = draw(st.sampled_from([1000.0, 500.0, 100.0]))
    n = draw(st.integers(2, 25))
    t0 = draw(st.sampled_from([0.0, 0.5, -1.0]))
    set_rpm = draw(st.sampled_from([269.0, 0.0, 220.0]))
    cols = list(REQUIRED_COLUMNS) + (["load_torque_Nm"] if draw(st.booleans()) else [])
    order = draw(st.permutations(cols))
    lines = [f"# sample_rate_hz: {rate!r}", f"# shift_command_s: {draw(st.sampled_from(['', '0.005', '0.002, 0.01']))}",
             f"# set_speed_rpm: {set_rpm!r}", "# load_torque_Nm: 2.26"]
    if draw(st.booleans()):
        lines.append("# rig: fuzz bench")
    lines.append(",".join(order))
    values = {"input_speed_rpm": lambda i: set_rpm + (i % 3), "output_speed_rpm": lambda i: 67.3,
              "input_torque_Nm": lambda i: 0.57, "load_torque_Nm": lambda i: 2.26}
    for i in range(n):
        lines.append(",".join(repr(t0 + i / rate) if c == "time_s" else repr(float(values[c](i))) for c in order))
    return "\n".join(lines) + "\n"


@st.composite
def garbled_recording_text(draw):
    lines = draw(valid_recording_text()).splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        kind = draw(st.sampled_from(["cell", "cell", "line_del", "line_dup", "swap", "chars", "meta", "header"]))
        k = draw(st.integers(0, len(lines) - 1))
        if kind == "cell":
            fields = lines[k].split(",")
            fields[draw(st.integers(0, len(fields) - 1))] = draw(st.sampled_from(TOKENS) | SAFE_TEXT)
            lines[k] = ",".join(fields)
        elif kind == "line_del":
            del lines[k]
        elif kind == "line_dup":
            lines.insert(k, lines[k])
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
        elif kind == "chars":
            i = draw(st.integers(0, len(lines[k])))
            lines[k] = lines[k][:i] + draw(st.sampled_from(TOKENS) | st.text(max_size=3)) + lines[k][i + 1:]
        elif kind == "meta":
            key = draw(st.sampled_from(META_KEYS + ["sample_rate", "rig", "1bad", ""]))
            lines.insert(draw(st.integers(0, 5)), f"# {key}: {draw(st.sampled_from(TOKENS) | SAFE_TEXT)}")
        else:
            header = next(i for i, ln in enumerate(lines + ["x"]) if not ln.startswith("#"))
            if header < len(lines):
                names = lines[header].split(",")
                j = draw(st.integers(0, len(names) - 1))
                choice = draw(st.sampled_from(["drop", "rename", "dup"]))
                if choice == "drop":
                    del names[j]
                elif choice == "rename":
                    names[j] = draw(st.sampled_from(["time", "input_speed_rad_s", "input_speed_rpm",
                                                     "output_speed", "Time_s", ""]) | SAFE_TEXT)
                else:
                    names.append(names[j])
                lines[header] = ",".join(names)
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n", "\n\n"]))


def check_recording_outcome(path: Path, min_duration_s) -> None:
    try:
        rec = read_recording(path, min_duration_s=min_duration_s)
    except TwinInputError as exc:
        text = str(exc)
        assert one_line(text), repr(text)
        assert text.startswith(str(path) + ": "), text
    else:   # what is accepted is a valid recording
        t = rec.time_s
        assert len(t) >= 2 and np.all(np.diff(t) > 0)
        assert all(np.all(np.isfinite(a)) for a in (t, *rec.channels.values()))
        assert set(REQUIRED_COLUMNS[1:]) <= set(rec.channels)
        if min_duration_s is not None:
            assert t[-1] - t[0] >= min_duration_s - 1 / rec.meta.sample_rate_hz


MIN_DURATIONS = st.sampled_from([None, None, 0.0, 0.01, 0.02, 6.0])


@FUZZ
@given(data=st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode),
                      garbled_recording_text().map(str.encode)),
       min_duration_s=MIN_DURATIONS)
def test_recording_reader_on_random_bytes_text_and_garbled_recordings(scratch, data, min_duration_s):
    path = scratch / "garbled.csv"
    path.write_bytes(data)
    check_recording_outcome(path, min_duration_s)


@settings(max_examples=40, deadline=None)
@given(valid_recording_text())
def test_valid_random_recordings_are_accepted(scratch, text):
    path = scratch / "valid.csv"
    path.write_text(text)
    rec = read_recording(path)
    assert len(rec.time_s) >= 2


# =============================================================================================
# bad input found by these tests that once escaped as another exception; each now ends in a
# one-line TwinInputError (exit code 2)

def _parse_error(raw) -> TwinInputError:
    with pytest.raises(TwinInputError) as info:
        parse_scenario(raw, WHERE)
    assert one_line(str(info.value)), repr(str(info.value))
    return info.value


GAPS = [
    pytest.param({"model": "underdrive", "run": {"duration_s": 10**400}}, id="integer-beyond-64-bit"),
    pytest.param({"model": "underdrive", "shifts": [{"t_s": 10**400, "to": "gear2"}]}, id="shift-time-beyond-64-bit"),
    pytest.param({"model": "under\x00drive"}, id="nul-in-model-name"),
    pytest.param({"model": "under\ndrive"}, id="newline-in-model-name"),
    pytest.param({"model": "underdrive", "run": {"dur\nation_s": 1.0}}, id="newline-in-key"),
    pytest.param({"model": "<tmp>/layout.png"}, id="model-is-binary-file"),
    pytest.param({"model": "<tmp>/layouts.d"}, id="model-is-a-folder"),
    # start = 'rest' so that the parser builds no reduced model: with 'steady' it allocates a dense
    # (2 n + 4)^2 M and the lists of 2 n planet names (MemoryError, or the OOM killer)
    pytest.param({"model": "underdrive", "run": {"start": "rest"}, "params": {"n_planets": 1e9}},
                 id="absurd-planet-count"),
]


@pytest.mark.parametrize("raw", GAPS)
def test_known_gap_parse_scenario(raw, tmp_path):
    if raw["model"].startswith("<tmp>/"):   # a folder, or a binary file, named like a layout file
        target = tmp_path / raw["model"][len("<tmp>/"):]
        if target.suffix == ".d":
            target.mkdir()
        else:
            target.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
        raw = dict(raw, model=str(target))
    _parse_error(raw)


RUN_GAPS = [
    pytest.param("[run]\nduration_s = 1e300\n", id="duration-of-1e300-steps"),
    pytest.param("[run]\ntimestep_s = 1e-300\n", id="timestep-of-1e-300"),
    pytest.param("[params]\nI_r2 = 1e-30\n", id="inertia-below-mujoco-minimum"),
]


@pytest.mark.parametrize("extra", RUN_GAPS)
def test_known_gap_twin_run_exit_2(extra, tmp_path, capsys):
    path = tmp_path / "gap.toml"
    path.write_text('model = "underdrive"\n' + extra)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert one_line(err.strip()) and str(path) in err


def test_known_gap_input_error_survives_pickling():
    import pickle

    exc = pickle.loads(pickle.dumps(TwinInputError("w.toml", "run.duration_s", "expected a duration in s > 0")))
    assert str(exc) == "w.toml: run.duration_s: expected a duration in s > 0"


def test_paper_table_number_beyond_a_double():
    # The [paper] table is checked by the scenario's own key checker: a 400-digit integer is
    # refused as not finite, like anywhere else in a scenario.
    raw = {"model": "underdrive", "shifts": [{"t_s": 3.675, "to": "gear2"}],
           "paper": {"phase": 1, "event_interval_s": 10**400}}
    err = _parse_error(raw)
    assert err.field == "paper.event_interval_s"
