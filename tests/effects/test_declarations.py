"""Every registered effect declares what the bank, the diagnosis and the benchmark read from it,
and the effect package stays a leaf: its modules import only the model, the errors and the units."""

from __future__ import annotations

import ast
from dataclasses import FrozenInstanceError
from pathlib import Path

import pytest
from conftest import make_spec

import twin.effects
from twin.diagnosis.params import free_params, nuisance_for, screening_grid
from twin.effects import (
    CHANNELS,
    EFFECTS,
    MODULES,
    EffectInstance,
    check_instance,
    resolve_options,
    variants,
)
from twin.effects.base import no_physics
from twin.rig.bank import BANK_PAIRS, LEVELS, bank_plan

EFFECTS_DIR = Path(twin.effects.__file__).parent
SHARED = {"__init__", "base", "registry"}


def _inst(layout, eid, values=None, options=None):
    return check_instance(EffectInstance(eid, values or {}, options or {}), layout, "test", eid)


def test_one_module_per_effect_all_registered():
    modules = {p.stem for p in EFFECTS_DIR.glob("*.py")} - SHARED
    assert modules == set(EFFECTS), "every effect module is listed in the registry, and only those"
    for m in MODULES:
        assert m.__name__ == f"twin.effects.{m.EFFECT.id}", m.__name__
    assert len(EFFECTS) == len(MODULES), "no two modules declare the same id"


def test_registry_is_read_only():
    eff = next(iter(EFFECTS.values()))
    with pytest.raises(TypeError):
        EFFECTS["x"] = eff
    with pytest.raises(FrozenInstanceError):
        eff.id = "x"


@pytest.mark.parametrize("eid", list(EFFECTS))
def test_effect_declares_its_physics_and_parameters(layout, eid):
    eff = EFFECTS[eid]
    for text in (eff.description, eff.built_as, eff.separated_by):
        assert text and "\n" not in text, eid
    names = [p.name for p in eff.params]
    assert len(set(names)) == len(names), eid
    for p in eff.params:
        assert p.unit and p.description, (eid, p.name)
        assert p.lower <= p.default <= p.upper, (eid, p.name)
        assert not p.log or p.lower > 0, (eid, p.name, "a log-scale parameter needs a positive lower bound")
    # how it is built: an effect changes the physics, or (with no physics) delays a measured channel
    spec = make_spec(layout)
    for opts in variants(eff, layout):
        inst = _inst(layout, eid, options=opts)
        applied = eff.apply(spec, inst.values, inst.options)
        delays = eff.channel_delays(inst.values, inst.options)
        assert set(delays) <= set(CHANNELS) and all(d >= 0 for d in delays.values()), (eid, delays)
        if eff.output_only:
            assert eff.apply is no_physics and applied is spec and delays, eid
        else:
            assert repr(applied) != repr(spec), (eid, opts, "the effect changes nothing")


@pytest.mark.parametrize("eid", list(EFFECTS))
def test_effect_declares_what_the_diagnosis_needs(layout, eid):
    eff = EFFECTS[eid]
    assert eff.fit_params, eid
    assert set(eff.fit_params) | set(eff.held_params) == {p.name for p in eff.params}
    assert free_params(eid) == list(eff.fit_params)
    for name in eff.fit_params:   # the screening grid of every fitted parameter, within bounds
        p = eff.param(name)
        assert p.grid and all(p.lower <= g <= p.upper for g in p.grid), (eid, name)
    grid = screening_grid(eid)
    assert grid and all(set(vals) == set(eff.fit_params) for vals in grid)
    calibration = set(nuisance_for(layout).names)
    for opts in variants(eff, layout):
        for vals in grid:
            _inst(layout, eid, vals, opts)
        taken = eff.replaces_nuisance(opts)
        assert set(taken) <= calibration, (eid, opts, taken)
        if eff.nuisance is None:
            assert not taken and eff.values_from_nuisance([]) is None
            continue
        assert taken, (eid, opts)
        for x in (-0.5, 0.0, 0.5):   # the calibration's bounds and its start
            start = eff.values_from_nuisance([x] * len(taken))
            assert set(start) <= set(eff.fit_params), (eid, start)
            _inst(layout, eid, start, opts)


@pytest.mark.parametrize("eid", list(EFFECTS))
def test_effect_declares_its_bank_levels(layout, eid):
    eff = EFFECTS[eid]
    assert len(eff.bank_levels) == len(LEVELS), eid
    for level in eff.bank_levels:
        _inst(layout, eid, level.values, resolve_options(level.options, layout))
        assert set(level.values) <= set(eff.fit_params), (eid, "the benchmark scores the fitted parameters")


def test_bank_plan_covers_every_effect(layout):
    plan = bank_plan(layout)
    singles = [item["effects"][0].id for item in plan if item["kind"] == "single"]
    assert singles == [eid for eid in EFFECTS for _ in LEVELS]
    assert all(e in EFFECTS for pair in BANK_PAIRS for e, _, _ in pair)


def _twin_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return {m for m in out if m == "twin" or m.startswith("twin.")}


@pytest.mark.parametrize("path", sorted(EFFECTS_DIR.glob("*.py")), ids=lambda p: p.name)
def test_effects_import_only_model_errors_units(path):
    allowed = ("twin.effects", "twin.model", "twin.errors", "twin.units")
    for module in _twin_imports(path):
        assert any(module == a or module.startswith(a + ".") for a in allowed), (path.name, module)


def test_compliance_grid_screens_every_mode_near_its_own_frequency():
    """A torsional mode's frequency goes as sqrt(stiffness). With screened stiffnesses a step s
    apart, a mode at their geometric midpoint is s**(1/4) off either in frequency. At s = 5 that
    was 1.50, and a mode at 50 N m/rad (bank case_017) screened below unrelated effects; the grid
    keeps it within 1.25 (the declaration's comment and docs/diagnosis.md give the measurement)."""
    grid = sorted(EFFECTS["shaft_compliance"].param("stiffness_Nm_per_rad").grid)
    assert grid[0] <= 20.0 and grid[-1] >= 500.0   # the bank's and a drive shaft's range
    assert max((b / a) ** 0.25 for a, b in zip(grid, grid[1:])) <= 1.25
