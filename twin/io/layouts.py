"""Layout files: ``models/<name>/layout.toml`` read and checked into a :class:`~twin.model.layout.Layout`."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

from twin.errors import TwinInputError, near_miss
from twin.io.config import read_toml, require
from twin.io.layout_sets import derived_radii, read_clutches, read_sets
from twin.io.layout_vehicle import VEHICLE_TABLE, read_shafts, read_vehicle
from twin.io.outputs import write_text
from twin.model.controller import Controller
from twin.model.gears import FIND_ALL, MAX_FIND_CLUTCHES, find_gears
from twin.model.layout import Gear, Layout, Member, Parameter, PlanetarySet, check_params
from twin.model.mjcf import VEHICLE_BODY, build_xml
from twin.units import rad_s_from_rpm

MODELS_DIR = Path(__file__).resolve().parent.parent.parent / "models"
# The keys and tables a layout file may hold ([operating_point] is read by twin.io.operating_point)
TOP_LEVEL = ("name", "description", "input", "output", "gears", "members", "parameters", "controller", "pgs",
             "sets", "couplings", "clutches", "shafts", VEHICLE_TABLE, "operating_point")
UNITS = ("m", "kg", "kg m^2", "N m", "N m s/rad", "N m/rad", "rad/s", "rpm", "1", "teeth", "-")
# The unit a parameter must be in where the layout names it, by the key that names it (a
# coupling's coefficient takes factors of any unit); rpm is read as rad/s.
ROLE_UNITS = {"inertia": "kg m^2", "radius": "m", "damping": "N m s/rad", "capacity": "N m", "slip_window": "rad/s",
              "stiffness": "N m/rad", "n_planets": "1", "ratio": "-"}
ROLE_PREFIXES = {"I_": "kg m^2", "m_": "kg", "r_": "m", "z_": "teeth"}
_KEYS = {"members": ("gears", "damping"), "gear": ("name", "inertia", "radius"), "gears": ("closed",),
         "parameters": ("value", "unit", "source"),
         "controller": ("kp", "ki", "kd", "torque_limit_Nm", "min_torque_Nm", "source")}


def role_unit(key: str) -> str | None:
    """The unit a parameter named by ``key`` must be in (None: any)."""
    return ROLE_UNITS.get(key) or next((u for pre, u in ROLE_PREFIXES.items() if key.startswith(pre)), None)


def _table(entry, where: str, ctx: str, kind: str) -> dict:
    """``entry``, a table holding only the keys a ``kind`` table may hold."""
    if not isinstance(entry, dict):
        raise TwinInputError(where, ctx, f"expected a table, got {type(entry).__name__}")
    allowed = _KEYS[kind]
    for k in entry:
        if k not in allowed:
            raise TwinInputError(where, f"{ctx}.{k}", f"unknown key{near_miss(k, allowed)}; expected "
                                 f"{', '.join(allowed)}")
    return entry


def check_name(name: str, where: str, field: str) -> str:
    """A name the model is built from (a member, gear, planet, clutch, set, shaft or the layout's):
    letters, digits and underscores, not starting with a digit, so that it is a name in MuJoCo's
    XML and on disk and nothing else."""
    if not (isinstance(name, str) and name.isidentifier()):
        raise TwinInputError(where, field, f"expected a name of letters, digits and underscores, not starting with "
                             f"a digit, got {name!r}")
    return name


def list_models() -> list[str]:
    """The shipped models: every folder of ``models/`` with a ``layout.toml``."""
    return sorted(p.parent.name for p in MODELS_DIR.glob("*/layout.toml"))


def load_layout(name_or_path: str | Path) -> Layout:
    """Load ``models/<name>/layout.toml`` (or a path to a layout file) and check it. With
    ``gears = "all"`` the gears are found (:func:`twin.model.gears.find_gears`) at the nominal
    parameters."""
    path = Path(name_or_path)
    if not path.suffix:
        path = MODELS_DIR / str(name_or_path) / "layout.toml"
        if not path.exists() and len(Path(name_or_path).parts) == 1:
            models = list_models()
            raise TwinInputError(str(path), "model", f"unknown model '{name_or_path}'"
                                 f"{near_miss(str(name_or_path), models)}; expected one of the models in models/: "
                                 f"{', '.join(models)}")
    where = str(path)
    raw = read_toml(path, "layout file", "models/<name>/layout.toml", field="model")
    for key in raw:
        if key not in TOP_LEVEL:
            raise TwinInputError(where, key, f"unknown key or table{near_miss(key, TOP_LEVEL)}; expected one of "
                                 f"{', '.join(TOP_LEVEL)}")

    parameters = {}
    for pname, entry in require(raw, "parameters", where, dict, "a [parameters] table").items():
        f = f"parameters.{pname}"
        _table(entry, where, f, "parameters")
        value = require(entry, "value", where, (int, float), f"a number for {f}")
        unit = require(entry, "unit", where, str, f"a unit string for {f}")
        source = require(entry, "source", where, str, f"a source for {f}")
        if unit not in UNITS:
            raise TwinInputError(where, f"{f}.unit", f"unknown unit {unit!r}{near_miss(unit, UNITS)}; expected one of "
                                 f"{', '.join(UNITS)}")
        if unit == "rpm":   # speeds are rad/s inside; rpm only at the edge
            value, unit, source = rad_s_from_rpm(float(value)), "rad/s", f"{source} (given as {value:g} rpm)"
        parameters[pname] = Parameter(pname, float(value), unit, source)
    derived = derived_radii(raw, parameters, where)
    for dname in derived:
        if dname in parameters:
            raise TwinInputError(where, f"parameters.{dname}", "expected no such parameter: the name is the radius "
                                 "derived from a set's tooth count and module")

    def param_ref(table, key, ctx):
        ref = require(table, key, where, str, f"a parameter name in {ctx}")
        if ref not in parameters and ref not in derived:
            raise TwinInputError(where, f"{ctx}.{key}", f"unknown parameter '{ref}'{near_miss(ref, parameters)}")
        unit = None if ctx.endswith(".terms") else role_unit(key)
        if unit is not None and unit != "m" and ref not in parameters:
            raise TwinInputError(where, f"{ctx}.{key}", f"expected a parameter in {unit} for {key}, '{ref}' is a radius "
                                 "derived from a tooth count")
        if unit is not None and ref in parameters and parameters[ref].unit != unit:
            raise TwinInputError(where, f"{ctx}.{key}", f"expected a parameter in {unit}"
                                 f"{' or rpm' if unit == 'rad/s' else ''} for {key}, '{ref}' is in "
                                 f"{parameters[ref].unit}")
        return ref

    members = []
    for mname, entry in require(raw, "members", where, dict, "a [members] table").items():
        check_name(mname, where, f"members.{mname}")
        _table(entry, where, f"members.{mname}", "members")
        gears = tuple(
            Gear(check_name(require(_table(g, where, f"members.{mname}.gears[{i}]", "gear"), "name", where, str,
                                    "a gear name"), where, f"members.{mname}.gears[{i}].name"),
                 param_ref(g, "inertia", f"members.{mname}"), param_ref(g, "radius", f"members.{mname}"))
            for i, g in enumerate(require(entry, "gears", where, list, f"a list of gears for members.{mname}"))
        )
        damping = param_ref(entry, "damping", f"members.{mname}") if "damping" in entry else None
        members.append(Member(mname, gears, damping))
    member_names = {m.name for m in members}

    def member_ref(table, key, ctx):
        ref = require(table, key, where, str, f"a member name in {ctx}")
        if ref not in member_names:
            raise TwinInputError(where, f"{ctx}.{key}", f"unknown member '{ref}'{near_miss(ref, member_names)}")
        return ref

    known = {m: "members" for m in member_names}
    sets = read_sets(raw, where, param_ref, member_ref, known)
    shafts = read_shafts(raw, where, param_ref, member_ref, parameters)
    vehicle = read_vehicle(raw[VEHICLE_TABLE], where) if VEHICLE_TABLE in raw else None
    clutches = read_clutches(raw, where, param_ref, member_ref, parameters)
    clutch_names = {c.name for c in clutches}
    if len(clutch_names) != len(clutches):
        raise TwinInputError(where, "clutches", "expected unique clutch names")

    raw_gears = raw.get("gears")
    found = raw_gears == FIND_ALL
    gears = {}
    if not found:
        if not isinstance(raw_gears, dict):
            raise TwinInputError(where, "gears", f"expected a [gears] table (gear = {{ closed = [...] }}) or "
                                 f"gears = \"{FIND_ALL}\" (every clutch state with one degree of freedom)")
        if not raw_gears:
            raise TwinInputError(where, "gears", "expected at least one gear (gear = { closed = [...] })")
        for gname, entry in raw_gears.items():
            check_name(gname, where, f"gears.{gname}")
            closed = tuple(require(_table(entry, where, f"gears.{gname}", "gears"), "closed", where, list,
                                   f"a list of clutches for gears.{gname}"))
            for c in closed:
                if not isinstance(c, str) or c not in clutch_names:
                    raise TwinInputError(where, f"gears.{gname}.closed", f"unknown clutch {c!r}"
                                         f"{near_miss(str(c), clutch_names)}; expected clutch names")
                if closed.count(c) > 1:
                    raise TwinInputError(where, f"gears.{gname}.closed", f"expected each clutch once, '{c}' is listed "
                                         f"{closed.count(c)} times")
            gears[gname] = closed

    ctl = _table(require(raw, "controller", where, dict, "a [controller] table"), where, "controller", "controller")
    controller = Controller(
        kp=float(require(ctl, "kp", where, (int, float), "a number")),
        ki=float(require(ctl, "ki", where, (int, float), "a number")),
        kd=float(require(ctl, "kd", where, (int, float), "a number")),
        torque_limit_Nm=float(require(ctl, "torque_limit_Nm", where, (int, float), "a number")),
        source=str(ctl.get("source", "")),
        min_torque_Nm=(float(require(ctl, "min_torque_Nm", where, (int, float), "a number"))
                       if "min_torque_Nm" in ctl else None),
    )
    lo, hi = controller.torque_range
    if not (hi > 0 and lo < hi):
        raise TwinInputError(where, "controller.min_torque_Nm" if hi > 0 else "controller.torque_limit_Nm",
                             f"expected torque_limit_Nm > 0 and min_torque_Nm below it, got {lo:g} and {hi:g}")

    layout = Layout(
        name=check_name(require(raw, "name", where, str, "a name"), where, "name"),
        description=str(raw.get("description", "")),
        input=member_ref(raw, "input", "layout"), output=member_ref(raw, "output", "layout"),
        members=tuple(members), pgs=tuple(s for s in sets if isinstance(s, PlanetarySet)), clutches=tuple(clutches),
        gears=MappingProxyType(gears), parameters=MappingProxyType(parameters),
        controller=controller, path=path, sets=tuple(sets), derived=MappingProxyType(derived), gears_found=found,
        shafts=shafts, vehicle=vehicle,
    )
    if layout.input == layout.output:
        raise TwinInputError(where, "output", f"expected a member other than the input '{layout.input}'")
    for m in members:   # MuJoCo refuses a moving body without inertia
        if not m.gears and not (vehicle is not None and m.name == layout.output):
            raise TwinInputError(where, f"members.{m.name}.gears", "expected at least one gear (name, inertia, radius): "
                                 "a member needs an inertia (only the output may take its inertia from the [vehicle])")
    bodies = set(member_names) | {g.name for m in members for g in m.gears} | set(known)
    if vehicle is not None and VEHICLE_BODY in bodies:
        raise TwinInputError(where, VEHICLE_TABLE, f"expected no member, gear or planet named '{VEHICLE_BODY}' (the "
                             "vehicle's own body in the model)")
    check_params(layout, layout.nominal(), where)
    check_model_names(layout, where)
    if found:
        if len(layout.clutches) > MAX_FIND_CLUTCHES:
            raise TwinInputError(where, "gears", f"gears = \"{FIND_ALL}\" tries every combination of the layout's "
                                 f"{len(layout.clutches)} clutches (2^{len(layout.clutches)}); expected at most "
                                 f"{MAX_FIND_CLUTCHES} clutches for it, or a [gears] table naming the gears")
        gears = find_gears(layout, layout.nominal())
        if not gears:
            raise TwinInputError(where, "gears", "no clutch state has one degree of freedom with input and output "
                                 "turning; expected a layout with at least one gear")
        layout = replace(layout, gears=MappingProxyType(gears))
    return layout


_NAMESPACES = {"body": "body", "joint": "joint", "geom": "geom", "fixed": "tendon", "spatial": "tendon",
               "equality": "equality", "actuator": "actuator"}


def check_model_names(layout: Layout, where: str) -> None:
    """Raise TwinInputError where two of the layout's names become one name in the model
    (MuJoCo refuses a name twice in one kind of element: a gear named as a member, a clutch named
    as a gear mesh's equality)."""
    import xml.etree.ElementTree as ET

    first = next(iter(layout.gears.values()), ())
    xml = build_xml(layout, layout.nominal(), gains=layout.controller, active_clutches=first)
    root = ET.fromstring(re.sub(r"<!--.*?-->", "", xml, flags=re.S))   # MuJoCo's comments may hold "--"
    seen: dict[tuple[str, str], str] = {}
    for parent in root.iter():
        for el in parent:
            space = _NAMESPACES.get(el.tag) or _NAMESPACES.get(parent.tag)
            name = el.get("name")
            if space is None or name is None:
                continue
            if (space, name) in seen:
                raise TwinInputError(where, _field_of(layout, name), f"'{name}' names two {space} elements of the "
                                     f"model ({seen[space, name]} and {el.tag}); expected names that stay apart in "
                                     "MuJoCo (members, gears and planets are bodies; clutches and gear meshes equalities)")
            seen[space, name] = el.tag


def _field_of(layout: Layout, name: str) -> str:
    """The layout field that gives ``name`` (for a message)."""
    for m in layout.members:
        if m.name == name:
            return f"members.{name}"
        for i, g in enumerate(m.gears):
            if g.name == name:
                return f"members.{m.name}.gears[{i}].name"
    for c in layout.clutches:
        if c.name == name or name in (f"slip_{c.name}", f"clutch_{c.name}"):
            return f"clutches.{c.name}"
    return "name"


def model_file(layout: Layout) -> Path:
    """The generated MJCF kept beside the layout file: ``<name>.xml`` in its folder
    (``models/<name>/<name>.xml`` for a shipped model)."""
    return Path(layout.path).parent / f"{layout.name}.xml"


def model_xml(layout: Layout) -> str:
    """The MJCF of ``layout`` at its nominal parameters, in its first gear (what :func:`model_file` holds)."""
    return build_xml(layout, layout.nominal(), gains=layout.controller,
                     active_clutches=layout.gears[next(iter(layout.gears))])


def model_file_current(layout: Layout) -> bool:
    """Whether :func:`model_file` holds what :func:`model_xml` generates now."""
    target = model_file(layout)
    return target.is_file() and target.read_text() == model_xml(layout)


def write_model_file(layout: Layout) -> Path:
    """Rewrite :func:`model_file` from the layout (whole: a failed write leaves the old file)."""
    write_text(model_file(layout), model_xml(layout))
    return model_file(layout)
