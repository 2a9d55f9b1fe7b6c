"""Random scenes that generalise: a rig, a gait and a terrain drawn from one seed (no Blender).

``draw_scene(seed)`` gives a :class:`SceneSpec`, the same for the same seed
(``numpy.random.default_rng(seed)``); ``spec.design`` is its walk and ``spec.terrain()`` its
terrain, laid against the walk's own plants. ``fixed_scene(...)`` gives the spec of a scene
chosen by hand (kind, rise, run, speed, fps, frames), and ``ISSUE_TABLE`` names the scenes of
issue 14's table. ``sample_scenes/build.py`` builds a spec in Blender.

Terrain kinds (``KINDS``):

- ``stairs``: up, rises 0.10-0.20 m, runs 0.25-0.35 m, walked a tread a step;
- ``stairs_updown``: up, a landing, down, a tread a step;
- ``stairs_stride``: the level stride over stairs, 2.5 treads a step (up, or up and down);
- ``slope``: 5-20 degrees up or down from a crease some plant may straddle;
- ``cross_slope``: ground tilting sideways 5-15 degrees, eased in over a metre;
- ``rubble``: boxes 5-12 cm high, 0.2-0.45 m wide, along each foot's line;
- ``rubble_narrow``: the same with boxes narrower than the foot (6-15 cm);
- ``heightfield``: five plane waves, 3-10 cm, wavelengths 0.8-2.5 m;
- ``flat``: the animation's own floor, z = 0.

The stairs' offset against the plants is drawn too (the plant after the first riser lands
0 to one run past it), so some plants land near edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import gait as gait_module
from .terrain import Boxes, Grid, Profile

KINDS = ("stairs", "stairs_updown", "stairs_stride", "slope", "cross_slope", "rubble",
         "rubble_narrow", "heightfield", "flat")
# The stairs kinds twice as often: they are the hard ones.
_WEIGHTS = np.array([2, 2, 2, 1, 1, 1, 1, 1, 1], dtype=float)
FPS_CHOICES = (24, 30, 60)
FRAME_START = 1
APPROACH_STEPS = 3  # steps on flat ground before the terrain starts
_BEHIND, _AHEAD = 2.0, 2.0  # terrain beyond the walk's ends (metres)
_TOE_ROOM = 0.005  # a fixed scene's toes at least this short of the next riser (metres)


@dataclass(frozen=True)
class SceneSpec:
    """Everything a scene is, drawn from ``seed``.

    kind : one of KINDS
    proportions, gait : the rig and the walk (:mod:`.gait`)
    frame_end : the clip is frames FRAME_START .. frame_end
    skinned : True for the character mesh (shoes whose bottoms are the sole), False for the
        bare armature
    terrain_options : the terrain's drawn parameters (metres, degrees, counts)
    """

    seed: int
    kind: str
    proportions: gait_module.Proportions
    gait: gait_module.Gait
    frame_end: int
    skinned: bool
    terrain_options: dict = field(default_factory=dict)
    name: str = ""  # a fixed scene's name (``seed`` is then its gait's seed)

    @property
    def frame_start(self) -> int:
        return FRAME_START

    @cached_property
    def design(self) -> gait_module.WalkDesign:
        return gait_module.design_walk(self.proportions, self.gait, FRAME_START, self.frame_end)

    def plant_heels(self) -> np.ndarray:
        """s (= -y) of the heels' rear edges of every plant, in order: plant k lands at
        ``k * step_length`` (left on even k)."""
        design = self.design
        heels = sorted(step.heel for steps in design.steps_all.values() for step in steps)
        return np.array(heels)

    def first_plant(self) -> int:
        """Index k of the first plant struck inside the clip."""
        design = self.design
        struck = [step for steps in design.steps_all.values() for step in steps if step.strike >= FRAME_START]
        return int(round(min(step.heel for step in struck) / self.gait.step_length))

    def terrain(self):
        return _terrain(self)

    def label(self) -> str:
        g, p = self.gait, self.proportions
        return (f"{self.name or f'seed {self.seed}'}: {self.kind}, {g.fps} fps, step {g.step_length:.2f} m at "
                f"{g.speed:.2f} m/s, leg {p.leg:.2f} m, foot {p.foot_length:.2f} m, "
                f"{'skinned' if self.skinned else 'bones only'}")


def _proportions(rng) -> gait_module.Proportions:
    leg = rng.uniform(0.7, 1.0)
    thigh = leg * rng.uniform(0.50, 0.54)
    foot = rng.uniform(0.22, 0.30)
    heel_back = foot * rng.uniform(0.20, 0.25)
    return gait_module.Proportions(
        thigh=thigh, shin=leg - thigh, hip_half_width=rng.uniform(0.08, 0.12) * leg / 0.88,
        ankle_height=rng.uniform(0.06, 0.10), ball_height=rng.uniform(0.02, 0.035),
        heel_back=heel_back, ball_ahead=foot * rng.uniform(0.72, 0.76) - heel_back,
        foot_length=foot, foot_width=foot * rng.uniform(0.35, 0.40), pelvis_up=0.04 * leg / 0.88,
        torso=0.6 * leg,
    )


def _gait(rng, fps: int, step_length: float, leg: float, period: int | None = None) -> gait_module.Gait:
    """A gait drawn from ``rng``; ``period`` (frames, even) fixes its pace instead of a step
    time of 0.5-0.65 s."""
    if period is None:
        period = 2 * max(4, round(rng.uniform(0.5, 0.65) * fps))
    plant = max(1, round(rng.uniform(0.08, 0.12) * period))
    roll = max(plant + 1, round(rng.uniform(0.30, 0.38) * period))
    lift = max(roll + 2, round(rng.uniform(0.58, 0.63) * period))
    level = float(np.clip((step_length / leg - 0.3) / 0.55, 0.0, 1.0))  # 0 short steps, 1 long
    return gait_module.Gait(
        fps=fps, step_length=step_length, period=period, strike_to_plant=plant,
        strike_to_roll=roll, strike_to_lift=lift,
        strike_pitch=math.radians(rng.uniform(0.8, 1.2) * (5.0 + 15.0 * level)),
        toe_off_knee=math.radians(rng.uniform(33.0, 40.0)),
        lift_pitch=math.radians(rng.uniform(50.0, 65.0)),
        swing_knee=math.radians(rng.uniform(55.0, 65.0)),
        stance_knee=math.radians(rng.uniform(5.0, 10.0)),
        swing_peak=rng.uniform(0.25, 0.35), thigh_peak=rng.uniform(0.7, 0.8),
        thigh_overshoot=math.radians(rng.uniform(2.0, 6.0)), level_at=rng.uniform(0.3, 0.4),
        bob=rng.uniform(0.01, 0.02) + 0.015 * level, mid_stance=0.23 * period,
        first_strike=-int(rng.integers(0, period)),
    )


def _draw_kind(rng) -> str:
    return str(rng.choice(KINDS, p=_WEIGHTS / _WEIGHTS.sum()))


def kind_of(seed: int) -> str:
    """The terrain kind ``draw_scene(seed)`` draws (its first draw), without the rest."""
    return _draw_kind(np.random.default_rng(int(seed)))


def draw_scene(seed: int) -> SceneSpec:
    """The scene of ``seed``. Gaits whose knees would not move like a real walk's
    (:func:`gait.design_problems`) are drawn again from the same generator."""
    rng = np.random.default_rng(int(seed))
    kind = _draw_kind(rng)
    fps = int(rng.choice(FPS_CHOICES))
    skinned = bool(rng.random() < 0.5)
    options: dict = {}
    if kind in ("stairs", "stairs_updown", "stairs_stride"):
        options["rise"] = rng.uniform(0.10, 0.20)
        options["offset"] = rng.uniform(0.0, 1.0)  # of a run: the first plant up lands this far on
    for _ in range(100):
        proportions = _proportions(rng)
        if kind in ("stairs", "stairs_updown"):
            run = rng.uniform(0.25, 0.35)
            step_length = run
        elif kind == "stairs_stride":
            # Stairs as built (runs 0.25-0.35 m) under a level-ground stride of 2.5 treads a
            # step: a leg long enough for that stride.
            run = rng.uniform(0.25, 0.35)
            step_length = 2.5 * run
            # ... and steps a leg can climb: each one half a leg's length at most.
            if not 0.68 <= step_length / proportions.leg <= 0.85 or 2.5 * options["rise"] > 0.5 * proportions.leg:
                continue
        else:
            step_length = rng.uniform(0.68, 0.85) * proportions.leg
            run = step_length / 2.5
        gait = _gait(rng, fps, step_length, proportions.leg)
        steps = _terrain_steps(kind, rng, run, step_length, options)
        frame_end = FRAME_START + (steps + APPROACH_STEPS + 3) * gait.period // 2
        try:
            design = gait_module.design_walk(proportions, gait, FRAME_START, frame_end)
        except ValueError:
            continue
        if not gait_module.design_problems(design):
            break
    else:
        raise RuntimeError(f"seed {seed}: no gait fits after 100 draws")
    options["run"] = run
    _draw_terrain_details(kind, rng, options, proportions)
    return SceneSpec(int(seed), kind, proportions, gait, int(frame_end), skinned, options)


def fixed_scene(name: str, kind: str, *, speed: float, rise: float | None = None, run: float | None = None,
                step_length: float | None = None, fps: int = 24, frame_end: int = 240, skinned: bool = True,
                proportions: gait_module.Proportions = gait_module.Proportions(), offset: float | None = None,
                count_up: int = 9, landing: int = 1, count_down: int | None = None,
                rubble_seed: int = 0, boxes=None, gait_seed: int = 0) -> SceneSpec:
    """A scene chosen by hand, named ``name``: frames ``FRAME_START .. frame_end`` at ``fps``.

    Stairs (``rise``, ``run``, m) are walked a tread a step (``step_length = run``), or 2.5
    treads a step for ``stairs_stride``; ``count_up`` risers up and, with ``count_down``, a top
    ``landing`` treads longer than one and that many down. ``offset`` (of a run) is how far past
    the first riser the plant after the approach lands; by default the footprint is centred on
    its tread, or its toes 5 mm short of the next riser where the tread is too short for that
    (the heel then hangs over the edge). Other kinds take ``step_length``; rubble's boxes are drawn from ``rubble_seed``,
    or given as ``boxes`` (K, 6) ``x0, x1, y0, y1, 0, height`` (:class:`terrain.Boxes`).
    The cycle is the even number of frames nearest to ``speed`` (m/s) at that step length;
    the rest of the gait is drawn from ``default_rng(gait_seed)`` until the generator's rules
    accept it (:func:`gait.design_problems`), as :func:`draw_scene` does.
    """
    options: dict = {}
    if kind in ("stairs", "stairs_updown", "stairs_stride"):
        step_length = 2.5 * run if kind == "stairs_stride" else run
        # The footprint centred on its tread; on a tread too short for that, the toes 5 mm short
        # of the next riser and the heel over the edge, as people stand on steep stairs.
        slack = run - proportions.foot_length
        placed = min(slack / 2, slack - _TOE_ROOM) / run
        options.update(rise=rise, run=run, offset=placed if offset is None else offset, count_up=count_up)
        if count_down is not None:
            options.update(landing=landing, count_down=count_down)
    elif kind in ("rubble", "rubble_narrow"):
        options.update({"seed": rubble_seed} if boxes is None else
                       {"boxes": tuple(tuple(map(float, box)) for box in boxes)})
    period = 2 * max(2, round(step_length * fps / speed))
    rng = np.random.default_rng(gait_seed)
    for _ in range(100):
        gait = _gait(rng, fps, step_length, proportions.leg, period)
        try:
            design = gait_module.design_walk(proportions, gait, FRAME_START, frame_end)
        except ValueError:
            continue
        if not gait_module.design_problems(design):
            return SceneSpec(int(gait_seed), kind, proportions, gait, int(frame_end), skinned, options, name)
    raise RuntimeError(f"{name}: no gait of {period} frames a cycle fits after 100 draws")


@dataclass(frozen=True)
class TableRow:
    """A scene of issue 14's table: ``fixed_scene``'s options, and the rig that walks it:
    ``character``, the sample rig with its skinned shoes (ankle 8.5 cm and toe joint 2.8 cm
    above the sole), or ``metarig``, Rigify's human metarig (bones only, its own
    proportions)."""

    title: str
    options: dict
    rig: str = "character"


_NINE_STAIRS = dict(kind="stairs", rise=0.17, run=0.27, speed=0.6)
ISSUE_TABLE = {
    "stairs": TableRow("9 stairs, rise 0.17 / run 0.27, a tread a step (0.6 m/s)", _NINE_STAIRS),
    # Up and down rows walk the whole way down: longer than the issue's 240 frames.
    "stairs_updown": TableRow("the same up and down (276 frames)",
                              {**_NINE_STAIRS, "kind": "stairs_updown", "landing": 1, "count_down": 9,
                               "frame_end": 276}),
    "metarig_stairs": TableRow("Rigify metarig, same stairs", _NINE_STAIRS, rig="metarig"),
    "steep_stairs": TableRow("stairs rise 0.20 / run 0.25 at 0.5 m/s",
                             dict(kind="stairs", rise=0.20, run=0.25, speed=0.5)),
    "shallow_stairs_updown": TableRow("stairs rise 0.15 / run 0.30 up and down at 0.7 m/s (264 frames)",
                                      dict(kind="stairs_updown", rise=0.15, run=0.30, speed=0.7, landing=1,
                                           count_down=9, frame_end=264)),
    "rubble": TableRow("rubble (boxes 5-12 cm high, 0.2-0.45 m wide)",
                       dict(kind="rubble", step_length=0.65, speed=1.2)),
    "stairs_stride": TableRow("the level stride over stairs (2.5 treads a step), up and down",
                              {**_NINE_STAIRS, "kind": "stairs_stride", "speed": 1.25, "landing": 3,
                               "count_down": 9}),
}


def table_scene(name: str, proportions: gait_module.Proportions | None = None) -> SceneSpec:
    """The scene of ``ISSUE_TABLE[name]``, walked by a rig of ``proportions`` (by default the
    sample rig's)."""
    row = ISSUE_TABLE[name]
    return fixed_scene(name, **row.options, skinned=row.rig == "character",
                       **({} if proportions is None else {"proportions": proportions}))


def _terrain_steps(kind, rng, run, step_length, options) -> int:
    """Steps the terrain itself takes (the approach and a few after it come on top)."""
    if kind == "stairs":
        options["count_up"] = int(rng.integers(5, 10))
        return options["count_up"]
    if kind == "stairs_updown":
        options["count_up"] = int(rng.integers(3, 7))
        options["landing"] = int(rng.integers(2, 5))
        options["count_down"] = int(rng.integers(3, options["count_up"] + 1))
        return options["count_up"] + options["landing"] + options["count_down"]
    if kind == "stairs_stride":
        options["count_up"] = int(rng.integers(6, 13))
        if rng.random() < 0.5:
            options["landing"] = int(rng.integers(3, 6))
            options["count_down"] = int(rng.integers(4, options["count_up"] + 1))
        treads = options["count_up"] + options.get("landing", 0) + options.get("count_down", 0)
        return math.ceil(treads * run / step_length)
    return int(rng.integers(8, 12))


def _draw_terrain_details(kind, rng, options, proportions):
    if kind == "slope":
        options["angle_deg"] = float(rng.uniform(5.0, 20.0) * (1 if rng.random() < 0.7 else -1))
        options["crease"] = float(rng.uniform(0.0, 1.0))  # of a step: where the crease lies
    elif kind == "cross_slope":
        options["angle_deg"] = float(rng.uniform(5.0, 15.0) * rng.choice([-1, 1]))
    elif kind in ("rubble", "rubble_narrow"):
        options["seed"] = int(rng.integers(0, 2**31))
    elif kind == "heightfield":
        options["amplitude"] = float(rng.uniform(0.03, 0.10))
        options["seed"] = int(rng.integers(0, 2**31))


# --- the terrains, laid against the walk --------------------------------------------------------

def _span(spec: SceneSpec) -> tuple[float, float]:
    """(s_back, s_end): the walk's reach along s, with room behind and ahead."""
    design = spec.design
    reach = spec.gait.per_frame * (spec.frame_end - design._s_origin) + spec.proportions.foot_length
    return -_BEHIND, reach + _AHEAD


def _first_riser(spec: SceneSpec) -> float:
    """s of the first riser: the plant after the approach lands ``offset`` runs past it."""
    o = spec.terrain_options
    plant = spec.first_plant() + APPROACH_STEPS
    return plant * spec.gait.step_length - o["offset"] * o["run"]


def stair_edges(spec: SceneSpec) -> list[tuple[float, float]]:
    """(s, height after it) of every riser, in walking order: up, and where the stairs go down
    again, down by the same rise, to level ground at the height they end at (every riser a
    stair's, no drop a walk could not take)."""
    o = spec.terrain_options
    run, rise = o["run"], o["rise"]
    s = _first_riser(spec)
    edges = [(s + k * run, rise * (k + 1)) for k in range(o["count_up"])]
    if "count_down" in o:
        top = s + (o["count_up"] + o["landing"]) * run
        edges += [(top + k * run, rise * (o["count_up"] - 1 - k)) for k in range(o["count_down"])]
    return edges


def stairs_profile(edges, s_back: float, s_end: float, kind: str, half_width: float = 1.0,
                   centre_x: float = 0.0) -> Profile:
    """A :class:`Profile` of floor at z = 0 from ``s_back``, a riser at each (s, height after
    it) of ``edges`` and level ground to ``s_end`` (s = -y)."""
    points, z = [(-s_back, 0.0)], 0.0
    for s, height in edges:
        points += [(-s, z), (-s, height)]
        z = height
    points.append((-s_end, z))
    return Profile(kind, np.array(points, dtype=float), half_width, centre_x)


def _terrain(spec: SceneSpec):
    o, kind = spec.terrain_options, spec.kind
    s_back, s_end = _span(spec)
    if kind in ("stairs", "stairs_updown", "stairs_stride"):
        return stairs_profile(stair_edges(spec), s_back, s_end, kind)
    if kind == "flat":
        return Profile(kind, np.array([(-s_back, 0.0), (-s_end, 0.0)]))
    start = (spec.first_plant() + APPROACH_STEPS) * spec.gait.step_length
    if kind == "slope":
        crease = start - o["crease"] * spec.gait.step_length
        rise = (s_end - crease) * math.tan(math.radians(o["angle_deg"]))
        return Profile(kind, np.array([(-s_back, 0.0), (-crease, 0.0), (-s_end, rise)]))
    if kind in ("rubble", "rubble_narrow"):
        boxes = o["boxes"] if "boxes" in o else _rubble(spec, start - 0.3, s_end - _AHEAD)
        return Boxes(kind, np.asarray(boxes, dtype=float).reshape(-1, 6), (-1.0, 1.0, -s_end, -s_back))
    # Grids 3 cm apart over a 1.2 m wide band.
    half, spacing = 0.6, 0.03
    nx, ny = round(2 * half / spacing), math.ceil((s_end - s_back) / spacing)
    gx, gy = np.meshgrid(-half + spacing * np.arange(nx + 1), -s_end + spacing * np.arange(ny + 1))
    s = -gy
    if kind == "cross_slope":
        ease = np.clip((s - (start - 0.5)) / 1.0, 0.0, 1.0)
        z = math.tan(math.radians(o["angle_deg"])) * gx * ease * ease * (3 - 2 * ease)
    else:  # heightfield, eased in over the approach
        ease = np.clip((s - (start - 1.0)) / 1.0, 0.0, 1.0)
        z = _waves(gx, gy, o["amplitude"], o["seed"]) * ease * ease * (3 - 2 * ease)
    return Grid(kind, -half, -s_end, spacing, spacing, z)


def _waves(x, y, amplitude, seed):
    """A sum of five plane waves, wavelengths 0.8-2.5 m, random directions and phases, weights
    0.5-1; ``|z| <= amplitude``."""
    rng = np.random.default_rng(int(seed))
    wavelength, direction = rng.uniform(0.8, 2.5, 5), rng.uniform(0.0, math.pi, 5)
    phase, weight = rng.uniform(0.0, 2 * math.pi, 5), rng.uniform(0.5, 1.0, 5)
    z = sum(w * np.cos(2 * math.pi / lam * (math.cos(th) * x + math.sin(th) * y) + ph)
            for lam, th, ph, w in zip(wavelength, direction, phase, weight))
    return amplitude * z / weight.sum()


def _rubble(spec: SceneSpec, s_from: float, s_to: float) -> np.ndarray:
    """Boxes along each foot's line from ``s_from`` to ``s_to``: gaps of 5-40 cm, 5-12 cm
    high; 0.2-0.45 m long and wide (``rubble``) or 6-15 cm (``rubble_narrow``), centred up to
    half their width off the foot's line and never across x = 0."""
    narrow = spec.kind == "rubble_narrow"
    size = (0.06, 0.15) if narrow else (0.20, 0.45)
    boxes = []
    for line, sign in enumerate((1.0, -1.0)):
        rng = np.random.default_rng([spec.terrain_options["seed"], line])
        s = s_from + rng.uniform(0.0, 0.3)
        while s < s_to:
            length, width = rng.uniform(*size), rng.uniform(*size)
            centre = sign * (spec.proportions.hip_half_width + rng.uniform(-0.5, 0.5) * width)
            x0, x1 = sorted((centre - width / 2, centre + width / 2))
            x0, x1 = (max(x0, 0.005), x1) if sign > 0 else (x0, min(x1, -0.005))
            boxes.append((x0, x1, -(s + length), -s, 0.0, rng.uniform(0.05, 0.12)))
            s += length + rng.uniform(0.05, 0.40)
    return np.array(boxes, dtype=float).reshape(-1, 6)
