"""The sweep's vocabulary and design: each dotted name reaches the field it names, every point is
checked as a scenario file is, and the designs are what they claim (a full factorial's every
combination, a Latin hypercube's one sample per stratum)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.fleet.sweep import pareto_front, plan_sweep
from twin.fleet.vary import Vary, apply, check_point, design, parse_vary, targets
from twin.io.scenario import load_scenario, resolve_scenario_path

SCENARIO = "bench_base"


def _raw():
    return tomllib.loads(resolve_scenario_path(SCENARIO).read_text())


def test_full_factorial_is_every_combination_with_exact_ends():
    vs = [parse_vary("load.torque_Nm=1.5:3:4"), parse_vary("shifts[0].on_ramp_s=0.01:0.03:3")]
    pts = design(vs)
    assert len(pts) == 12
    # the first name varies slowest; the ends are the given numbers exactly (not lo + (hi - lo))
    assert [p["load.torque_Nm"] for p in pts[:3]] == [1.5] * 3
    assert {p["load.torque_Nm"] for p in pts} == {1.5, 2.0, 2.5, 3.0}
    assert pts[-1] == {"load.torque_Nm": 3.0, "shifts[0].on_ramp_s": 0.03}
    assert len({tuple(p.values()) for p in pts}) == 12


def test_latin_hypercube_has_one_sample_per_stratum_and_repeats_with_its_seed():
    # The defining property (McKay, Beckman & Conover 1979): with n samples, each variable's range
    # cut into n equal strata holds exactly one sample.
    vs = [parse_vary("load.torque_Nm=1:3", lhs=True), parse_vary("capacity.C_ru2=2:6", lhs=True)]
    pts = design(vs, lhs=10, seed=4)
    for v in vs:
        x = np.array([p[v.name] for p in pts])
        strata = np.floor((x - v.lo) / (v.hi - v.lo) * 10).astype(int)
        assert sorted(strata) == list(range(10)), v.name
    assert design(vs, lhs=10, seed=4) == pts
    assert design(vs, lhs=10, seed=5) != pts


@pytest.mark.parametrize("text,lhs,field", [
    ("load.torque_Nm", False, "--vary load.torque_Nm"),
    ("load.torque_Nm=1:2", False, "--vary load.torque_Nm=1:2"),
    ("load.torque_Nm=1:2:3", True, "--vary load.torque_Nm=1:2:3"),
    ("load.torque_Nm=2:1:3", False, "--vary load.torque_Nm=2:1:3"),
    ("load.torque_Nm=1:2:1", False, "--vary load.torque_Nm=1:2:1"),
    ("load.torque_Nm=1:nan:3", False, "--vary load.torque_Nm=1:nan:3"),
    ("load.torque_Nm=1:2:x", False, "--vary load.torque_Nm=1:2:x"),
    ("load torque=1:2:3", False, "--vary load torque=1:2:3"),
])
def test_bad_vary_text_is_one_line_naming_it(text, lhs, field):
    with pytest.raises(TwinInputError) as e:
        parse_vary(text, lhs=lhs)
    assert e.value.field == field and "\n" not in str(e.value)


@pytest.mark.parametrize("name,expected", [
    ("load.torque", "did you mean 'torque_Nm'"),
    ("params.tau_c_r", "did you mean"),
    ("capacity.NOPE", "expected one of"),
    ("shifts[7].on_ramp_s", "expected an index from 0 to 1"),
    ("shifts.ramp_s", "did you mean"),
    ("load[0].torque_Nm", "an index only on shifts"),
    ("run.duration_s", "unknown table 'run'"),
])
def test_a_name_the_scenario_has_no_field_for_is_refused(name, expected):
    with pytest.raises(TwinInputError) as e:
        targets([Vary(name, 1.0, 2.0, 2)], _raw(), load_scenario(SCENARIO))
    assert expected in str(e.value) and e.value.field == f"--vary {name}"


@pytest.mark.parametrize("scenario,clutch,expected", [
    ("ideal_lock_downshift", "C_ru1", "clutch.model = 'ideal'"),        # an ideal lock has no capacity
    ("ev_upshift", "D2", "clutch.model = 'ideal'"),                     # dogs, under the ideal model
])
def test_a_capacity_the_run_never_reads_is_refused(scenario, clutch, expected):
    # varying it would give identical rows, each on the Pareto front: refused, by either name
    sc = load_scenario(scenario)
    raw = tomllib.loads(sc.path.read_text())
    for name in (f"capacity.{clutch}", f"params.{sc.layout.clutch(clutch).capacity}"):
        with pytest.raises(TwinInputError) as e:
            targets([Vary(name, 1.0, 2.0, 2)], raw, sc)
        assert expected in str(e.value) and e.value.field == f"--vary {name}" and "\n" not in str(e.value)


def test_a_capacity_a_profile_overrides_at_every_engagement_is_refused():
    # bench_base's on-coming clutch given its capacity as a profile at every shift that engages it
    sc = load_scenario(SCENARIO)
    raw = _raw()
    oncoming = next(c for c in sc.layout.clutches if c.name in sc.layout.gears[sc.spec.shifts[0].to]
                    and c.name not in sc.layout.gears[sc.spec.initial_gear])
    targets([Vary(f"capacity.{oncoming.name}", 1.0, 2.0, 2)], raw, sc)   # used as the file stands
    for i, shift in enumerate(raw["shifts"]):
        if oncoming.name in sc.layout.gears[shift["to"]]:
            shift["capacity"] = [{"clutch": oncoming.name, "t_s": [0.0, 0.05], "capacity_Nm": [0.0, 6.0]}]
    with pytest.raises(TwinInputError, match="gives its capacity as a profile"):
        targets([Vary(f"capacity.{oncoming.name}", 1.0, 2.0, 2)], raw, sc)


def test_two_names_for_one_field_are_refused():
    sc = load_scenario(SCENARIO)
    clutch = sc.layout.clutches[0]
    vs = [Vary(f"capacity.{clutch.name}", 1, 2, 2), Vary(f"params.{clutch.capacity}", 1, 2, 2)]
    with pytest.raises(TwinInputError, match="varies what --vary capacity"):
        targets(vs, _raw(), sc)


def test_each_name_reaches_its_field_in_the_run():
    sc = load_scenario(SCENARIO)
    raw = _raw()
    oncoming = next(c for c in sc.layout.clutches if c.name in sc.layout.gears[sc.spec.shifts[0].to])
    vs = [Vary("load.torque_Nm", 1, 2, 2), Vary(f"capacity.{oncoming.name}", 1, 2, 2),
          Vary("shifts.on_ramp_s", 0, 1, 2), Vary("controller.set_speed_rpm", 1, 2, 2)]
    places = targets(vs, raw, sc)
    point = {"load.torque_Nm": 1.75, f"capacity.{oncoming.name}": 5.5, "shifts.on_ramp_s": 0.02,
             "controller.set_speed_rpm": 250.0}
    spec = check_point(raw, places, point, SCENARIO, sc.path).spec
    assert spec.load_torque_Nm == 1.75
    assert spec.params[oncoming.capacity] == 5.5
    assert spec.controller.set_speed_rad_s == pytest.approx(250.0 * 2 * np.pi / 60, rel=1e-12)
    # shifts.KEY reaches every shift: each on-coming clutch ramps from 0 over 20 ms
    for s in spec.shifts:
        (prof,) = [p for p in s.capacity if p.capacity_Nm[0] == 0.0]
        assert prof.t_s == (0.0, 0.02)
    assert raw == _raw(), "the scenario's own tables were changed"
    assert apply(raw, places, point)["load"]["torque_Nm"] == 1.75


def test_a_point_the_scenario_refuses_names_the_point_and_the_field():
    # an intervention needs its start and end times (twin.io.shift_table); bench_base gives none
    with pytest.raises(TwinInputError) as e:
        plan_sweep(SCENARIO, ["shifts[0].torque_intervention_Nm=0.5:1:2"])
    assert "--vary point shifts[0].torque_intervention_Nm=0.5" in e.value.field
    assert "intervention_start_s" in e.value.field


def test_pareto_front_keeps_exactly_the_points_nothing_betters():
    # (1,5) (2,3) (3,4) (4,1) (2,3) (nan,0): (3,4) is bettered by (2,3); the duplicate (2,3) ties
    # and stays; the nan point takes no part.
    x = [1, 2, 3, 4, 2, float("nan")]
    y = [5, 3, 4, 1, 3, 0]
    assert sorted(pareto_front(x, y)) == [0, 1, 3, 4]
    rng = np.random.default_rng(0)
    xs, ys = rng.random(200), rng.random(200)
    front = set(pareto_front(xs, ys))
    for i in range(200):   # brute force: i is on the front iff no j is <= in both and < in one
        dominated = any(xs[j] <= xs[i] and ys[j] <= ys[i] and (xs[j] < xs[i] or ys[j] < ys[i]) for j in range(200))
        assert (i in front) == (not dominated)


def test_the_torque_intervention_is_varied_where_the_shift_has_one(tmp_path):
    text = resolve_scenario_path(SCENARIO).read_text().replace(
        'to = "gear2"', 'to = "gear2"\ntorque_intervention_Nm = 0.5\nintervention_start_s = 0.0\nintervention_end_s = 0.08', 1)
    p = tmp_path / "with_intervention.toml"
    p.write_text(text)
    plan = plan_sweep(str(p), ["shifts[0].torque_intervention_Nm=0.2:1.0:3", "shifts[0].intervention_end_s=0.05:0.1:2"])
    raw = tomllib.loads(text)
    last = check_point(raw, plan.places, plan.points[-1], str(p), p).spec.shifts[0].intervention
    assert (last.reduction_Nm, last.start_s, last.end_s) == (1.0, 0.0, 0.1) and len(plan.points) == 6
