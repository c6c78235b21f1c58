"""No module of the twin outside ``twin/effects/`` names an effect (or a parameter an effect holds
fixed in a fit) in a string literal: what differs between effects is declared by the effect's own
module and read from it, so adding an effect is adding its module.

A literal names an effect if it is the id (or starts with it, as ``"id:..."`` or ``"id[...]"``),
or, for ids with an underscore (identifiers, not words of prose), contains it as a whole word.
Docstrings are prose and are not checked; comments are not string literals.

The rig zoo (``twin/rig/zoo/``) is exempt: its rigs are written apart from the twin and build the
effects they can show with physics of their own form, so each names the effects it emulates."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import twin
from twin.effects import EFFECTS

TWIN_DIR = Path(twin.__file__).parent
NAMES = sorted(set(EFFECTS) | {name for e in EFFECTS.values() for name in e.held_params})


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                ids.add(id(first.value))
    return ids


def _names_in(text: str) -> list[str]:
    found = []
    for name in NAMES:
        word = re.compile(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])")
        stripped = text.strip()
        if stripped == name or re.match(rf"{re.escape(name)}(?![A-Za-z0-9_])", stripped) or (
                "_" in name and word.search(text)):
            found.append(name)
    return found


def effect_names_in_literals(source: str) -> list[tuple[int, str]]:
    """(line, name) of every string literal of ``source`` that names an effect."""
    tree = ast.parse(source)
    skip = _docstrings(tree)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            out += [(node.lineno, name) for name in _names_in(node.value)]
    return out


def test_the_check_finds_special_cases():
    source = '''
"""A docstring may mention backlash and sensor_delay."""
def f(i, k, eid, opts):
    """So may this one: inertia_error."""
    a = i.id == "sensor_delay"
    b = k != "rotor_fraction"
    c = {"clutch_drag": 1}
    d = f"inertia_error[{opts}]"
    e = "backlash"
    g = "free play, or backlash"   # prose: not an id
    return f"{eid} on load_viscous"
'''
    found = sorted(effect_names_in_literals(source))
    assert found == [(5, "sensor_delay"), (6, "rotor_fraction"), (7, "clutch_drag"), (8, "inertia_error"),
                     (9, "backlash"), (11, "load_viscous")], found


def test_no_module_outside_the_effects_names_an_effect():
    offenders = []
    for path in sorted(TWIN_DIR.rglob("*.py")):
        if (TWIN_DIR / "effects") in path.parents or (TWIN_DIR / "rig" / "zoo") in path.parents:
            continue
        offenders += [f"{path.relative_to(TWIN_DIR.parent)}:{line}: {name}"
                      for line, name in effect_names_in_literals(path.read_text())]
    assert not offenders, "effect ids special-cased outside twin/effects/:\n" + "\n".join(offenders)
