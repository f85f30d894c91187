"""Scene description: a frozen dataclass that the simulation is built from.

A scene says only what it needs (pins, colliders, wind, tearing); the simulation compiles
only those features (ti.static), so what a scene leaves out costs nothing.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .solvers import NAMES as INTEGRATORS      # the solver registry: one list of integrators
from .tearing import MODELS as TEAR_MODELS, NAMES as TEAR_MODEL_NAMES   # and the tear models

DRAG_MODELS = ("quadratic", "linear")
SPRING_SCALINGS = ("membrane", "rope")


class SceneError(ValueError):
    """A scene or a --set value that cannot be used; the message is one line for the user."""


@dataclass(frozen=True)
class Sphere:
    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 0.3


@dataclass(frozen=True)
class Box:
    """Axis-aligned box from corner `lo` to corner `hi` (m)."""
    lo: tuple = (-0.5, -0.5, -0.5)
    hi: tuple = (0.5, 0.5, 0.5)


@dataclass(frozen=True)
class Drag:
    """A scripted drag: at time `start` grab the particle nearest grid coordinate `grab`
    (u, v in [0, 1]), move it by `offset` (m) at constant speed until `end`, then release
    (or hold, with release=False). Particles within `radius` (m) are held with it."""
    grab: tuple = (0.5, 0.5)
    radius: float = 0.0
    start: float = 0.0
    end: float = 1.0
    offset: tuple = (0.0, 0.0, 0.0)
    release: bool = True


@dataclass(frozen=True)
class Param:
    kind: type
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    help: str = ""
    lo_open: bool = False       # lo itself not allowed
    unit: str = ""              # SI unit of the value ("" for counts, ratios and names)

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        lo = "(" if self.lo_open else "["
        return f"{self.kind.__name__} in {lo}{self.lo:g}, {self.hi:g}]"

    def check(self, key, value):
        if self.choices:
            if value not in self.choices:
                raise SceneError(f"{key}: '{value}' is not {self.describe()}")
            return
        vals = value if isinstance(value, tuple) else (value,)
        for x in vals:
            if not math.isfinite(x) or x < self.lo or x > self.hi or (self.lo_open and x == self.lo):
                raise SceneError(f"{key}={value}: out of range, expected {self.describe()}")

    def parse(self, key, text, current):
        if self.choices:
            value = text
        elif key == "wind":
            value = parse_wind(text, current)
        else:
            try:
                value = self.kind(float(text)) if self.kind is float else int(text)
            except ValueError:
                raise SceneError(f"{key}={text}: not a number, expected {self.describe()}") from None
        self.check(key, value)
        return value


def param(default, lo=None, hi=None, unit="", help="", choices=(), lo_open=False):
    """A Scene field that --set may change, declared once: its default, the accepted range
    (or choices), its SI unit ("" for counts, ratios and names) and meaning, all read by
    validation, --set and --list-params (PARAMS)."""
    kind = str if choices else type(default[0] if isinstance(default, tuple) else default)
    spec = Param(kind, lo, hi, tuple(choices), help, lo_open, unit)
    return dataclasses.field(default=default, metadata={"param": spec})


@dataclass(frozen=True)
class Scene:
    name: str
    summary: str
    # material and resolution
    n: int = param(32, 2, 2048, help="particles along each side")
    size: float = param(1.0, 0, 100, "m", "side length (m)", lo_open=True)
    mass: float = param(1.0, 0, 1e9, "kg", "total mass (kg), spread evenly over the particles",
                        lo_open=True)
    # Springs (physics.spring_stiffness). membrane, a sheet's rule: in-plane k = ks (N/m), bend
    # k = ks_bend / L^2 (N m); rope (and any 1-D chain): k = ks / L for every family (N on strain)
    spring_scaling: str = param("membrane", choices=SPRING_SCALINGS,
                                help="membrane: k = ks, bend ks_bend/L^2 (a sheet); rope: k = ks/L")
    ks: float = param(1e3, 0, 1e12, "N/m", "structural stiffness (k = ks; rope: ks/L)")
    ks_shear: float = param(1e2, 0, 1e12, "N/m", "shear stiffness (as ks)")
    ks_bend: float = param(1e-1, 0, 1e12, "N m",
                           "bend stiffness (k = ks_bend/L^2; rope: ks_bend/L); 0 drops them")
    kd: float = param(0.05, 0, 1e9, "N s/m", "spring damper (N s/m), seed eq. 4")
    drag: float = param(0.1, 0, 1e4, "1/s or 1/m", "air drag per unit mass")  # unit: unit_of
    drag_model: str = param("quadratic", choices=DRAG_MODELS, help="quadratic (seed eq. 3) or linear")
    gravity: float = param(9.81, -1e4, 1e4, "m/s^2", "gravity (m/s^2) along -y")
    wind: tuple = param((0.0, 0.0, 0.0), -1e4, 1e4, "m/s", "wind speed or x,y,z (m/s)")
    wind_coeff: float = param(1.0, 0, 1e6, "kg/(m^2 s)",
                              "wind constant wc of seed eq. 3 (kg/(m^2 s)): force per area per m/s along n")
    # time stepping
    integrator: str = param("symplectic_euler", choices=INTEGRATORS, help="time integrator")
    dt: float = param(1.0 / 60 / 32, 0, 1, "s", "substep length (s)", lo_open=True)
    substeps: int = param(32, 1, 100000, help="substeps per frame")
    strain_limit: float = param(0.1, 0, 10, help="Provot's limit on stretch, 0.1 = 10 %; 0 = off")
    strain_iters: int = param(4, 0, 1000, help="strain-limiting sweeps per substep")
    tethers: int = param(0, 0, 1, help="1: tether each particle to its nearest pin at its rest "
                                       "distance (Kim et al. 2012); a tear cuts them")
    tear_strain: float = param(0.0, 0, 100, help="strain at which a spring breaks; 0 = off")
    tear_max_per_step: int = param(8, 1, 100000, help="spring breaks a substep at most, worst first")
    tear_capacity: float = param(0.5, 0, 10, help="spare particles for tearing, fraction of n^2")
    tear_model: str = param("split", choices=TEAR_MODEL_NAMES, help="; ".join(
        f"{t.name}: {t.summary}" for t in TEAR_MODELS.values()))
    # fraying (tear_model=fray, Metaaphanon et al. 2009; cloth/tearing/fray.py)
    yarn_thickness: float = param(0.0, 0, 1, "m", "fray: thread thickness T, the warp-weft gap "
                                                  "(m); 0 = a quarter of the spacing")
    bind_strain: float = param(0.5, 0, 100, help="fray: a crossing's binding releases past this "
                                                 "stretch of T", lo_open=True)
    yarn_break_strain: float = param(1.0, 0, 100, help="fray: strain at which a yarn segment "
                                                       "breaks", lo_open=True)
    fray_radius: int = param(1, 0, 8, help="fray: crossings within this many grid steps of a torn "
                                           "spring become yarns")
    fray_ease: float = param(0.6, 0, 1, help="fray: sheet springs next to a broken yarn tear at "
                                             "fray_ease x tear_strain", lo_open=True)
    draw_yarns: int = param(0, 0, 1, help="1: draw the whole cloth as yarns (key Y)")
    tear_force: float = param(0.0, 0, 1e12, "N", "xpbd: constraint force (N, lambda / h^2) that "
                                                 "breaks a spring; 0 = off")
    cg_tol: float = param(1e-4, 0, 1, help="implicit_euler, bdf2, bridson: relative CG tolerance",
                          lo_open=True)
    cg_iters: int = param(100, 1, 100000, help="implicit_euler, bdf2, bridson: CG iterations a "
                                               "solve at most")
    xpbd_iters: int = param(1, 1, 10000, help="xpbd: constraint sweeps a substep (small steps: 1)")
    # placement: grid point (i, j) sits at origin + i*h*axis_u + j*h*axis_v, h = size/(n-1)
    origin: tuple = (-0.5, 1.0, 0.0)
    axis_u: tuple = (1.0, 0.0, 0.0)
    axis_v: tuple = (0.0, -1.0, 0.0)
    jitter: float = param(0.0, 0, 100, "m", "random offset of the cloth in the u-v plane at start "
                                            "(m, seeded)")
    pins: tuple = ()            # (u, v) grid coordinates in [0, 1]; the nearest particle is pinned
    pinned_edges: tuple = ()    # any of "u0", "u1", "v0", "v1": every particle with u (or v) = 0 or 1
    # collisions (Mueller et al. 2007): ground height or None, spheres, boxes
    ground: float | None = None
    spheres: tuple = ()
    boxes: tuple = ()
    friction: float = param(0.3, 0, 10, help="Coulomb friction against colliders")
    thickness: float = param(0.002, 0, 1, "m", "collision margin (m)")
    self_collision: int = param(0, 0, 1, help="1: the cloth collides with itself (particles kept "
                                              "self_thickness apart)")
    self_thickness: float = param(0.0, 0, 1, "m", "closest two particles not neighbours at rest "
                                                  "may come (m); 0 = the grid spacing")
    # look and script
    camera: tuple = ((0.0, 0.6, 2.6), (0.0, 0.5, 0.0))   # position, look-at
    drags: tuple = ()
    fps: int = param(60, 1, 1000, "1/s", "frames per simulated second")

    @property
    def frame_time(self) -> float:
        return 1.0 / self.fps

    @property
    def spacing(self) -> float:
        return self.size / (self.n - 1)

    @property
    def yarn_gap(self) -> float:
        """Fraying's thread thickness T: yarn_thickness, or a quarter of the spacing where 0."""
        return self.yarn_thickness or 0.25 * self.spacing

    @property
    def self_gap_target(self) -> float:
        """Self-collision's thickness: self_thickness, or the grid spacing where it is 0."""
        return self.self_thickness or self.spacing

    def validate(self) -> "Scene":
        for key, spec in PARAMS.items():
            spec.check(key, getattr(self, key))
        if self.tethers and not TEAR_MODELS[self.tear_model].cuts_tethers:
            cut = [t.name for t in TEAR_MODELS.values() if t.cuts_tethers]
            raise SceneError(f"tethers=1 needs tear_model={' or '.join(cut)} (a tear must cut the "
                             f"tethers across it; '{self.tear_model}' does not)")
        if self.tethers and not (self.pins or self.pinned_edges):
            raise SceneError(f"tethers=1 needs pins: scene {self.name} pins nothing, so there is "
                             f"nothing to tether to")
        if self.integrator not in INTEGRATORS:
            raise SceneError(f"integrator: '{self.integrator}' is not one of {', '.join(INTEGRATORS)}")
        for u, v in self.pins:
            if not (0 <= u <= 1 and 0 <= v <= 1):
                raise SceneError(f"scene {self.name}: pin ({u}, {v}) lies outside the cloth [0, 1]^2")
        for e in self.pinned_edges:
            if e not in ("u0", "u1", "v0", "v1"):
                raise SceneError(f"scene {self.name}: pinned edge '{e}' is not u0, u1, v0 or v1")
        for s in self.spheres:
            if s.radius <= 0:
                raise SceneError(f"scene {self.name}: sphere radius must be positive")
        for b in self.boxes:
            if any(h <= l for l, h in zip(b.lo, b.hi)):
                raise SceneError(f"scene {self.name}: box hi must exceed lo on every axis")
        return self

    def with_overrides(self, pairs) -> "Scene":
        """Apply KEY=VALUE strings (from --set); raises SceneError with a one-line message."""
        changes = {}
        for pair in pairs:
            if "=" not in pair:
                raise SceneError(f"--set expects KEY=VALUE, got '{pair}'")
            key, text = (s.strip() for s in pair.split("=", 1))
            if key not in PARAMS:
                raise SceneError(f"--set: unknown parameter '{key}'; known: {', '.join(PARAMS)}")
            changes[key] = PARAMS[key].parse(key, text, getattr(self, key))
        # A frame lasts 1/fps: setting only dt or only substeps derives the other.
        frame = 1.0 / changes.get("fps", self.fps)
        if "dt" in changes and "substeps" not in changes:
            changes["substeps"] = max(1, round(frame / changes["dt"]))
        elif "substeps" in changes and "dt" not in changes:
            changes["dt"] = frame / changes["substeps"]
        elif "fps" in changes and "dt" not in changes:
            changes["substeps"] = max(1, round(frame / self.dt))
        return dataclasses.replace(self, **changes).validate()


def parse_wind(text, current):
    """'5' keeps the scene's wind direction (or +x) at 5 m/s; 'x,y,z' gives the velocity."""
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise SceneError(f"wind={text}: expected a speed or x,y,z in m/s") from None
    if len(parts) == 3:
        return tuple(parts)
    if len(parts) != 1:
        raise SceneError(f"wind={text}: expected a speed or x,y,z in m/s")
    norm = math.sqrt(sum(c * c for c in current))
    d = tuple(c / norm for c in current) if norm > 0 else (1.0, 0.0, 0.0)
    return tuple(parts[0] * c for c in d)


# Every --set key, from the Scene fields that declare one (param), in their order
PARAMS = {f.name: f.metadata["param"] for f in dataclasses.fields(Scene) if "param" in f.metadata}


def unit_of(key, scene):
    """A key's unit in this scene: drag's follows the drag law, the stiffnesses the spring rule."""
    if key == "drag":
        return "1/s" if scene.drag_model == "linear" else "1/m"
    if key in ("ks", "ks_shear", "ks_bend") and scene.spring_scaling == "rope":
        return "N"
    return PARAMS[key].unit


def param_table(scene: Scene) -> list[str]:
    """--list-params: each --set key with its unit, accepted range, meaning and the scene's value."""
    def shown(v):
        if isinstance(v, float):
            return f"{v:.6g}"
        if isinstance(v, tuple):
            return ",".join(f"{c:.6g}" for c in v)
        return str(v)
    rows = [("key", "unit", "range", "value", "meaning")]
    for key, spec in PARAMS.items():
        rng = "|".join(spec.choices) if spec.choices else \
            f"{'(' if spec.lo_open else '['}{spec.lo:g}, {spec.hi:g}]"
        unit = unit_of(key, scene)
        rows.append((key, unit or "-", rng, shown(getattr(scene, key)), spec.help))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return [f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  "
            f"{r[3]:<{widths[3]}}  {r[4]}" for r in rows]
