"""The scenario the plant is built from, in SI units and radians.

Two sources: a scenario file as `tactool` reads it (TOML, angles in degrees,
the object and tool written out; library names are not resolved here), or
the resolved `ScenarioSpec` as JSON (what `tactool bench paper --plant
mujoco` writes for each trial).
"""
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

DEFAULT = Path(__file__).resolve().parents[2] / "scenarios" / "box_stick.toml"


class SpecError(ValueError):
    """A scenario this plant cannot build; the message names the field."""


@dataclass(frozen=True)
class Spec:
    name: str
    g: float
    polygon: list  # [[x, y], ...] counter-clockwise, W axes at θ_O = 0
    pivot: int  # A
    contact: int  # B
    com: tuple
    mass: float
    p_a: tuple
    tool_tip: tuple  # ^T r_B
    tool_com: tuple  # ^T r_T
    tool_mass: float
    mu_a: float
    mu_b: float
    mu_c: float
    start: tuple  # (θ_O, θ_T, θ_G), rad

    @property
    def r_b_o(self):
        """^O r_B: B from A in the object's frame."""
        a, b = self.polygon[self.pivot], self.polygon[self.contact]
        return (b[0] - a[0], b[1] - a[1])

    @property
    def r_o_o(self):
        """^O r_O: the centre of mass from A."""
        a = self.polygon[self.pivot]
        return (self.com[0] - a[0], self.com[1] - a[1])


def _pair(v, field):
    if not (isinstance(v, (list, tuple)) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)):
        raise SpecError(f"{field} = {v!r}: must be [x, y]")
    return (float(v[0]), float(v[1]))


def _number(v, field, positive=False):
    if not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        raise SpecError(f"{field} = {v!r}: must be a {'positive ' if positive else ''}number")
    return float(v)


def _build(name, g, obj, tool, fr, start):
    if isinstance(obj, str) or isinstance(tool, str):
        raise SpecError(
            "object/tool by library name: the MuJoCo server takes them written out "
            "(or a resolved spec, --spec FILE.json)"
        )
    poly = [_pair(p, f"object.polygon[{i}]") for i, p in enumerate(obj.get("polygon", []))]
    if len(poly) < 3:
        raise SpecError("object.polygon: needs at least 3 vertices")
    n = len(poly)
    for key in ("pivot", "contact"):
        if not isinstance(obj.get(key), int) or not 0 <= obj[key] < n:
            raise SpecError(f"object.{key} = {obj.get(key)!r}: must be a vertex index below {n}")
    return Spec(
        name=str(name),
        g=_number(g, "g", positive=True),
        polygon=poly,
        pivot=obj["pivot"],
        contact=obj["contact"],
        com=_pair(obj.get("com"), "object.com"),
        mass=_number(obj.get("mass"), "object.mass", positive=True),
        p_a=_pair(obj.get("p_a", [0.0, 0.0]), "object.p_a"),
        tool_tip=_pair(tool.get("tip"), "tool.tip"),
        tool_com=_pair(tool.get("com"), "tool.com"),
        tool_mass=_number(tool.get("mass"), "tool.mass", positive=True),
        mu_a=_number(fr.get("mu_a"), "friction.mu_a", positive=True),
        mu_b=_number(fr.get("mu_b"), "friction.mu_b", positive=True),
        mu_c=_number(fr.get("mu_c"), "friction.mu_c", positive=True),
        start=tuple(_number(x, "start", False) for x in start),
    )


def load(path=None):
    """A scenario file (TOML) or a resolved spec (JSON, by its suffix)."""
    path = Path(path) if path else DEFAULT
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"{path}: {e.strerror}") from e
    if path.suffix == ".json":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise SpecError(f"{path}: {e}") from e
        start = d.get("start", [])
        if len(start) != 3:
            raise SpecError(f"{path}: start must be [θ_O, θ_T, θ_G] (rad)")
        return _build(d.get("name", "spec"), d.get("g", 9.81), d.get("object", {}),
                      d.get("tool", {}), d.get("friction", {}), start)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: {e}") from e
    task = d.get("task", {})
    start_deg = task.get("start_deg", [])
    if len(start_deg) != 3:
        raise SpecError(f"{path}: task.start_deg must be [θ_O, θ_T, θ_G] (degrees)")
    fr = d.get("friction", {})
    if isinstance(fr, str):
        raise SpecError(f"{path}: friction by surface name: write mu_a, mu_b, mu_c out")
    return _build(d.get("name", path.stem), d.get("g", 9.81), d.get("object", {}),
                  d.get("tool", {}), fr, [math.radians(x) for x in start_deg])
