"""The sample walk and its terrains, built from nothing in the open file: a walking armature
"Walker" (its action "Walk"), optionally dressed as a character, and a terrain.

The walk is a flat-ground FK walk (per-bone local rotations, root motion on the ``hips``
location) generated procedurally with numpy; the terrain (stairs, a slope, flat ground, stairs
up and down again, rubble boxes on a floor or a smooth random heightfield; see
``TERRAIN_KINDS`` and ``build_walk_scene``) lives in the collection "Terrain". Baking the walk
onto the terrain is Footfall's job, not this module's: on the stairs the FK feet sink into the
treads. ``terrain_height`` gives the height of each terrain in numpy, without Blender meshes.

*Add › Footfall Stairs Sample* (``footfall.add_sample``) builds it with the character and
stores its steps; the tests, the demo and the benchmark build it from Python::

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = walk_scene.build_walk_scene("stairs")
    scene.steps["foot.L"]        # [(19, 32), (43, 56), ...]: (plant, lift)

Conventions (the README's *Steps* says what each event is):

- The character faces -Y, its left side is +X, the rest pose stands on z = 0 (the toe tips).
- Sole points: heel = the ankle (foot head) projected onto the rest sole plane z = 0, ball = the
  ball joint (foot tail) projected onto it, toe tip = the toe tail projected onto it. Heel and
  ball are rigidly attached to ``foot.*``, the toe tip to ``toe.*``.
- A step is ``plant <= f < lift``: ``plant`` is the first frame the foot stands flat and still,
  ``lift`` the first frame the heel rises again.

Gait (a 24-frame cycle at 24 fps, 1.2 m/s; see ``plan_walk``): per foot 13 planted frames, a
3-frame roll about the ball (heel-off, the toes flex so the toe tip stays on the floor), a
7-frame swing (ankle up to ~0.195 m, i.e. ~11.5 cm of lift), a 2-frame roll about the heel
(heel strike) and the next plant 24 frames later, 1.2 m further. The two feet plant 12 frames
and 0.60 m apart. The clip is frames 1 .. 1 + 24 * cycles; frame 1 (and the last frame) is
the left foot's mid-stance with the right foot mid-swing. Left plants: 19, 43, 67, ...; right
plants: 7, 31, 55, ...; lift = plant + 13. The hips head moves 0.05 m/frame towards -Y and bobs
between 0.88 and 0.93 m (the rest pose has it at 0.96 m: a foot that stays flat for 13 frames
while the body travels 0.60 m needs that much reach), with a 1.5 cm sway and a 3 degree twist.
"""

import math
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix

from ..addon import compat
from ..addon.core import steps as core_steps
from . import character as character_mesh

__all__ = [
    "TERRAIN_KINDS",
    "WalkScene",
    "build_armature",
    "build_walk_scene",
    "evaluation_error",
    "foot_phase",
    "key_pose",
    "plan_walk",
    "rubble_boxes",
    "stairs_risers",
    "stairs_updown_risers",
    "terrain_height",
]

TERRAIN_KINDS = ("stairs", "slope", "flat", "stairs_updown", "rubble", "heightfield")

# --- timing -------------------------------------------------------------------------------------
FPS = 24
CYCLE = 24  # frames per gait cycle (two steps)
SPEED = 1.2  # m/s
FRAME_START = 1
DEFAULT_CYCLES = 6
V = SPEED / FPS  # 0.05 m per frame
STRIDE = V * CYCLE  # 1.2 m: one foot's advance per cycle
STEP_LENGTH = STRIDE / 2  # 0.6 m between consecutive plants of the two feet
PLANTED = 13  # frames flat and still per cycle: lift = plant + 13
T_HEEL_OFF = PLANTED - 1.0  # the heel starts to rise right after the last planted frame
TOE_ROLL_FRAMES, HEEL_STRIKE_FRAMES = 3, 2
T_TOE_OFF = T_HEEL_OFF + TOE_ROLL_FRAMES  # 3 frames rolling about the ball
T_HEEL_STRIKE = CYCLE - HEEL_STRIKE_FRAMES  # 2 frames rolling about the heel
T_TOE_RELAX = 19.0  # the flexed toes are back at rest by then

# Left foot plants at FIRST_PLANT_L + 24 n (frame 1 is its mid-stance), the right 12 frames later.
FIRST_PLANT_L = FRAME_START - 6

# --- rig geometry (metres) ----------------------------------------------------------------------
HIPS_Z = 0.96
HIP_X = 0.10
THIGH = 0.45
SHIN = 0.43
REST_KNEE_BEND = math.radians(3.0)
ANKLE_Z = 0.08
BALL_FWD, BALL_Z = 0.14, 0.02  # ball joint: forward of the ankle, height
TIP_FWD, TIP_Z = 0.20, 0.0  # toe tip: forward of the ankle, height (the rest floor)
HIPS_LEN = 0.12
SPINE_TOP = 1.45

# --- gait shape ---------------------------------------------------------------------------------
HEEL_OFF_PITCH = math.radians(40.0)  # heel-up pitch when the ball leaves the floor
HEEL_STRIKE_PITCH = math.radians(25.0)  # toe-up pitch when the heel touches down
SWING_BUMP = 0.07  # extra ankle lift in the middle of the swing (peak ankle height ~0.20 m)
PLANT_AHEAD = 0.27  # heel ahead of the hip joints at the plant frame
HIP_HEIGHT = 0.905  # mean hip-joint height while walking (rest: 0.96)
HIP_BOB = 0.025  # vertical bob amplitude (highest at mid-stance, twice per cycle)
HIP_BOB_PEAK = 5.0  # frames after a plant where the bob peaks
HIP_SWAY = 0.015  # lateral sway towards the stance foot
HIP_YAW = math.radians(3.0)  # pelvis twist: the swinging leg's hip goes forward
SPINE_COUNTER_YAW = 0.6  # the spine turns back this fraction of the pelvis twist

FOOT_BONES = ("foot.L", "foot.R")
_SIDES = {"L": 1.0, "R": -1.0}


@dataclass(frozen=True)
class WalkScene:
    armature: bpy.types.Object  # the armature object "Walker"
    terrain: bpy.types.Collection  # collection "Terrain" holding the ground mesh(es)
    steps: dict[str, list[tuple[int, int]]]  # foot bone name -> [(plant, lift), ...]
    fps: int

    def heel_toe_steps(self) -> core_steps.StepsByFoot:
        """The steps with their whole heel-toe cycle, as an animator marks them: the heel
        strikes 2 frames before the plant, rises on the first frame after the flat ones (the
        pair's ``lift``) and the toe leaves the floor 3 frames later."""
        return core_steps.from_steps({
            foot: [core_steps.Step(plant, heel_off + TOE_ROLL_FRAMES, strike=plant - HEEL_STRIKE_FRAMES,
                                   roll=heel_off) for plant, heel_off in pairs]
            for foot, pairs in self.steps.items()
        })


# ================================================================================================
# Rest geometry
# ================================================================================================


def _leg_rest():
    """Hip joint height and knee position offset for the rest leg (ankle straight below the hip)."""
    inner = math.pi - REST_KNEE_BEND
    d = math.sqrt(THIGH**2 + SHIN**2 - 2 * THIGH * SHIN * math.cos(inner))
    alpha = math.asin(SHIN * math.sin(inner) / d)  # thigh angle off the hip-ankle line
    hip_z = ANKLE_Z + d
    knee_fwd = THIGH * math.sin(alpha)
    knee_z = hip_z - THIGH * math.cos(alpha)
    return hip_z, knee_fwd, knee_z


HIP_JOINT_Z, _KNEE_FWD, _KNEE_Z = _leg_rest()


def _rest_heads():
    """Armature-space head/tail of every bone (character faces -Y)."""
    b = {
        "hips": ((0, 0, HIPS_Z), (0, 0, HIPS_Z + HIPS_LEN)),
        "spine": ((0, 0, HIPS_Z + HIPS_LEN), (0, 0, SPINE_TOP)),
    }
    for side, sx in _SIDES.items():
        x = sx * HIP_X
        hip = (x, 0.0, HIP_JOINT_Z)
        knee = (x, -_KNEE_FWD, _KNEE_Z)
        ankle = (x, 0.0, ANKLE_Z)
        ball = (x, -BALL_FWD, BALL_Z)
        tip = (x, -TIP_FWD, TIP_Z)
        b[f"thigh.{side}"] = (hip, knee)
        b[f"shin.{side}"] = (knee, ankle)
        b[f"foot.{side}"] = (ankle, ball)
        b[f"toe.{side}"] = (ball, tip)
    return b


PARENTS = {"hips": None, "spine": "hips"}
for _s in _SIDES:
    PARENTS.update(
        {f"thigh.{_s}": "hips", f"shin.{_s}": f"thigh.{_s}", f"foot.{_s}": f"shin.{_s}",
         f"toe.{_s}": f"foot.{_s}"}
    )
CONNECTED = {n for n in PARENTS if n.split(".")[0] in ("spine", "shin", "foot", "toe")}
BONE_ORDER = ("hips", "spine", "thigh.L", "shin.L", "foot.L", "toe.L",
              "thigh.R", "shin.R", "foot.R", "toe.R")


# ================================================================================================
# The gait, in the sagittal plane: s = forward distance (-y), z = height
# ================================================================================================

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot2(b):
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, -s], [s, c]])


def _hermite(t0, t1, p0, v0, p1, v1, t):
    h = t1 - t0
    u = (t - t0) / h
    return ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * h * v0
            + (-2 * u**3 + 3 * u**2) * p1 + (u**3 - u**2) * h * v1)


def _ease(u):
    """0 -> 1 with zero start slope and unit end slope (2u^2 - u^3), and its derivative."""
    return 2 * u * u - u**3, 4 * u - 3 * u * u


_TOE_R = math.hypot(TIP_FWD - BALL_FWD, BALL_Z - TIP_Z)
_TOE_DELTA = math.atan2(BALL_Z - TIP_Z, TIP_FWD - BALL_FWD)


def _heel_off(t):
    """Roll about the ball sole point: ankle (s, z) from the plant heel, velocity, pitch, rate."""
    h = T_TOE_OFF - T_HEEL_OFF
    e, de = _ease((t - T_HEEL_OFF) / h)
    b, db = -HEEL_OFF_PITCH * e, -HEEL_OFF_PITCH * de / h
    arm = _rot2(b) @ np.array([-BALL_FWD, ANKLE_Z])
    return np.array([BALL_FWD, 0.0]) + arm, db * (_J @ arm), b, db


def _heel_off_toe(b, db):
    """Toe flex (relative to the foot) that keeps the toe tip on the floor, and its rate."""
    jz = BALL_Z * math.cos(b)  # ball joint height while rolling about the ball sole point
    q = -jz / _TOE_R
    phi = _TOE_DELTA + math.asin(q)
    dphi = (BALL_Z * math.sin(b) * db / _TOE_R) / math.sqrt(1 - q * q)
    return phi - b, dphi - db


def _heel_strike(t):
    """Roll about the heel sole point of the next plant (STRIDE ahead)."""
    h = CYCLE - T_HEEL_STRIKE
    e, de = _ease((CYCLE - t) / h)
    b, db = HEEL_STRIKE_PITCH * e, -HEEL_STRIKE_PITCH * de / h
    arm = _rot2(b) @ np.array([0.0, ANKLE_Z])
    return np.array([STRIDE, 0.0]) + arm, db * (_J @ arm), b, db


_A1, _VA1, _B1, _DB1 = _heel_off(T_TOE_OFF)
_A2, _VA2, _B2, _DB2 = _heel_strike(T_HEEL_STRIKE)
_P1, _DP1 = _heel_off_toe(_B1, _DB1)


def foot_phase(t: float):
    """One foot's pose at ``t`` frames after its plant (0 <= t < 24).

    Returns ``(ds, z, pitch, toe)``: the ankle's forward offset from the plant's heel position and
    its height, the foot pitch (radians, toe up positive; 0 = rest orientation) and the toe
    flex relative to the foot (radians, toe up positive).
    """
    if t <= T_HEEL_OFF:
        return 0.0, ANKLE_Z, 0.0, 0.0
    if t <= T_TOE_OFF:
        a, _va, b, db = _heel_off(t)
        return a[0], a[1], b, _heel_off_toe(b, db)[0]
    if t < T_HEEL_STRIKE:
        a = _hermite(T_TOE_OFF, T_HEEL_STRIKE, _A1, _VA1, _A2, _VA2, t)
        u = (t - T_TOE_OFF) / (T_HEEL_STRIKE - T_TOE_OFF)
        b = _hermite(T_TOE_OFF, T_HEEL_STRIKE, _B1, _DB1, _B2, _DB2, t)
        toe = _hermite(T_TOE_OFF, T_TOE_RELAX, _P1, _DP1, 0.0, 0.0, t) if t < T_TOE_RELAX else 0.0
        return a[0], a[1] + SWING_BUMP * 16 * u * u * (1 - u) ** 2, b, toe
    a, _va, b, _db = _heel_strike(t)
    return a[0], a[1], b, 0.0


def _plant_frames(side: str, frame_end: int):
    first = FIRST_PLANT_L + (0 if side == "L" else CYCLE // 2)
    # every plant whose step or swing touches the clip
    k0 = math.floor((FRAME_START - first) / CYCLE) - 1
    k1 = math.ceil((frame_end - first) / CYCLE) + 1
    return [first + CYCLE * k for k in range(k0, k1 + 1)]


def _plant_heel_s(plant: int) -> float:
    """Forward position of the heel (= ankle) for a plant at that frame."""
    return V * (plant - FRAME_START) + PLANT_AHEAD


def plan_walk(cycles: int = DEFAULT_CYCLES) -> dict:
    """The whole walk as numpy arrays, armature space (= world: the object is at the origin).

    Keys: ``frames`` (n,), ``hips_pos`` (n, 3) hips head, ``hips_yaw`` (n,), ``spine_yaw`` (n,),
    per side "L"/"R": ``ankle`` (n, 3), ``pitch`` (n,), ``toe`` (n,); ``steps`` {foot bone:
    [(plant, lift)]} (only steps fully inside the clip), ``plants`` {foot bone: [(plant, lift,
    heel_y)]} for every plant touching the clip, ``frame_start``, ``frame_end``.
    """
    if cycles < 1:
        raise ValueError("cycles must be >= 1")
    frame_end = FRAME_START + CYCLE * int(cycles)
    frames = np.arange(FRAME_START, frame_end + 1)
    n = len(frames)
    t = frames.astype(float)
    out = {"frames": frames, "frame_start": FRAME_START, "frame_end": frame_end}

    # hips: forward at constant speed, bob twice a cycle, sway and twist once a cycle
    mid_l = FIRST_PLANT_L + 6.0
    strike_l = FIRST_PLANT_L - 2.0
    hip_s = V * (t - FRAME_START)
    hip_z = HIP_HEIGHT + HIP_BOB * np.cos(2 * np.pi * (t - FIRST_PLANT_L - HIP_BOB_PEAK) / 12.0)
    sway = HIP_SWAY * np.cos(2 * np.pi * (t - mid_l) / CYCLE)
    yaw = -HIP_YAW * np.cos(2 * np.pi * (t - strike_l) / CYCLE)
    out["hips_pos"] = np.stack([sway, -hip_s, hip_z + (HIPS_Z - HIP_JOINT_Z)], axis=1)
    out["hips_yaw"] = yaw
    out["spine_yaw"] = -SPINE_COUNTER_YAW * yaw

    steps, plants = {}, {}
    for side, sx in _SIDES.items():
        pl = _plant_frames(side, frame_end)
        ankle = np.zeros((n, 3))
        pitch = np.zeros(n)
        toe = np.zeros(n)
        for i, f in enumerate(frames):
            p = max(q for q in pl if q <= f)
            ds, z, b, tf = foot_phase(float(f - p))
            ankle[i] = (sx * HIP_X, -(_plant_heel_s(p) + ds), z)
            pitch[i], toe[i] = b, tf
        out[side] = {"ankle": ankle, "pitch": pitch, "toe": toe}
        name = f"foot.{side}"
        steps[name] = [(p, p + PLANTED) for p in pl if p >= FRAME_START and p + PLANTED <= frame_end]
        plants[name] = [(p, p + PLANTED, -_plant_heel_s(p)) for p in pl]
    out["steps"] = steps
    out["plants"] = plants
    return out


def stairs_risers(flat_steps: int = 4, count: int = 8) -> list[float]:
    """World y of each riser (walking towards -Y), so plants after the first riser are centred
    on a tread: the ``flat_steps + 1``-th listed plant lands on tread 1, then every second one."""
    # listed plants, in order: right foot at frame 7, left 19, right 31, ... (12 frames apart)
    first_listed = FIRST_PLANT_L + CYCLE // 2
    while first_listed - CYCLE // 2 >= FRAME_START:
        first_listed -= CYCLE // 2
    plant = first_listed + (CYCLE // 2) * int(flat_steps)
    run = STEP_LENGTH / 2
    margin = (run - TIP_FWD) / 2
    s1 = _plant_heel_s(plant) - margin
    return [-(s1 + run * k) for k in range(int(count))]


# ================================================================================================
# Terrain geometry in numpy (shared by the Blender meshes and ``terrain_height``)
# ================================================================================================

RUN = STEP_LENGTH / 2  # 0.30 m: the stairs' run, so plants land on every second tread
TERRAIN_BACK = 4.0  # the terrain starts this far behind the start (+Y) ...
TERRAIN_AHEAD = 2.0  # ... and ends this far ahead (-Y) of the furthest point the walk reaches

# Terrain options and their defaults (documented in ``build_walk_scene``). The builders of
# "stairs_updown", "rubble" and "heightfield" and ``terrain_height`` read them from here;
# "stairs", "slope" and "flat" keep their own copies in ``_build_terrain`` (the tests check
# that ``terrain_height`` agrees with ray casts on every kind).
_OPTION_DEFAULTS = {
    "stairs": {"rise": 0.16, "count": 8, "flat_steps": 4, "half_width": 1.0},
    "slope": {"angle_deg": 12.0, "start": 1.0, "half_width": 1.5},
    "flat": {"half_width": 5.0},
    "stairs_updown": {"rise": 0.16, "count_up": 4, "count_down": 4, "landing": 1.2,
                      "flat_steps": 4, "half_width": 1.0},
    "rubble": {"seed": 7, "half_width": 1.0},
    "heightfield": {"amplitude": 0.10, "seed": 3, "resolution": 0.03, "half_width": 1.0},
}


def _options(kind, opts):
    if kind not in TERRAIN_KINDS:
        raise ValueError(f"terrain must be one of {TERRAIN_KINDS}, not {kind!r}")
    unknown = set(opts) - set(_OPTION_DEFAULTS[kind])
    if unknown:
        raise TypeError(f"unknown options for terrain {kind!r}: {sorted(unknown)}")
    return {**_OPTION_DEFAULTS[kind], **opts}


def stairs_updown_risers(flat_steps: int = 4, count_up: int = 4, count_down: int = 4,
                         landing: float = 1.2) -> tuple[list[float], list[float]]:
    """World y of the risers of the "stairs_updown" terrain, ``(up, down)``, in walking order.

    ``up`` is ``stairs_risers(flat_steps, count_up)``: the ``flat_steps + 1``-th listed plant is
    centred on tread 1, then every second plant on a tread or the top landing. The landing is
    ``landing`` metres long, rounded to whole 0.30 m runs (at least one) so that the plants stay
    centred; the ``count_down`` risers going down follow it, one run apart, and the floor
    (z = 0) after the last one."""
    count_up, count_down = int(count_up), int(count_down)
    if count_up < 1 or not 1 <= count_down <= count_up:
        raise ValueError("stairs_updown needs 1 <= count_down <= count_up")
    up = stairs_risers(flat_steps, count_up)
    runs = max(1, int(round(float(landing) / RUN)))
    first_down = up[-1] - RUN * runs
    return up, [first_down - RUN * k for k in range(count_down)]


def _updown_steps(rise, count_up, up, down):
    """Riser y's in walking order and the tread height just past each (the last one is 0)."""
    heights = [rise * (k + 1) for k in range(len(up))]
    heights += [rise * (count_up - 1 - k) for k in range(len(down) - 1)] + [0.0]
    return list(up) + list(down), heights


def rubble_boxes(cycles: int = DEFAULT_CYCLES, *, seed: int = 7) -> np.ndarray:
    """The boxes of the "rubble" terrain: an ``(n, 6)`` array of ``x0, x1, y0, y1, z0, z1``
    (z0 = 0, the floor), the left foot's line first, each line in walking order.

    Each box is 0.10-0.25 m long (Y) and wide (X), 0.05-0.12 m high, and covers its foot's
    line (x = +-0.10) with >= 2 cm to spare in X while keeping >= 5 mm off x = 0, so boxes of
    the two lines never overlap; along a line they are >= 3 cm apart. The layout follows the
    plants (``plan_walk(cycles)["plants"]``, heel..toe tip = 0.20 m): every plant 0.3 m or
    more ahead of the start gets one of three cases, in a random order within each run of
    three plants of a foot:

    - "on": a box 0.24-0.25 m long under the whole sole (heel, ball and toe tip on top);
    - "straddle": a box edge 3-11 cm ahead of the heel (so >= 3 cm from the heel and the
      ball), the box behind it (under the heel only) or ahead of it (under the ball);
    - "floor": no box within 4 cm of the sole.

    Between the plants, boxes only the swings pass over: gaps of 0.10-0.30 m, as many as fit.
    Boxes run to 0.5 m past the furthest point the walk reaches; the start pose (the left
    foot planted at frame -5, heel at y = 0.03) stands on the floor. Each line draws from its
    own ``numpy.random.default_rng([seed, line])``.
    """
    plan = plan_walk(cycles)
    s_end = -_clip_extent(plan) + 0.5
    boxes = []
    for line, (side, sx) in enumerate(_SIDES.items()):
        rng = np.random.default_rng([int(seed), line])
        spans = []  # (s0, s1) along the walk (s = -y)
        free = 0.25  # swing boxes may start from here (the start pose ends at s = 0.17)
        cases = []
        heels = sorted(-y for _p, _l, y in plan["plants"][f"foot.{side}"])
        for a in [h for h in heels if 0.3 <= h < s_end] + [None]:
            if a is None:  # past the last plant: swing boxes up to the end
                lo, hi, own = s_end, s_end, None
            else:
                if not cases:
                    cases = [str(c) for c in rng.permutation(["on", "straddle", "floor"])]
                case = cases.pop()
                if case == "on":
                    length = rng.uniform(0.24, 0.25)
                    s0 = a - rng.uniform(0.02, length - 0.22)
                    own = (s0, s0 + length)
                elif case == "straddle":
                    length = rng.uniform(0.10, 0.25)
                    edge = a + rng.uniform(0.03, 0.11)
                    own = (edge - length, edge) if rng.random() < 0.5 else (edge, edge + length)
                else:
                    own = None
                lo = min(a - 0.04, own[0] if own else a)  # the plant's zone: no swing boxes
                hi = max(a + 0.24, own[1] if own else a)
            s = free
            while True:  # swing boxes in [free, lo - 0.03]
                s0 = s + rng.uniform(0.10, 0.30)
                length = rng.uniform(0.10, 0.25)
                if s0 + length > lo - 0.03:
                    break
                spans.append((s0, s0 + length))
                s = s0 + length
            if own:
                spans.append(own)
            free = hi + 0.03
            if a is None:
                break
        for s0, s1 in spans:
            width = rng.uniform(0.10, 0.25)
            inner = rng.uniform(max(0.005, 0.12 - width), 0.08)  # the edge nearer x = 0
            height = rng.uniform(0.05, 0.12)
            xa, xb = sorted((sx * inner, sx * (inner + width)))
            boxes.append((xa, xb, -s1, -s0, 0.0, height))
    return np.array(boxes, dtype=float).reshape(-1, 6)


def _heightfield(x, y, amplitude, seed):
    """A sum of five plane waves, wavelengths 0.8-2.5 m, random directions and phases, weights
    0.5-1; scaled by ``amplitude`` over the sum of the weights, so ``|z| <= amplitude``."""
    rng = np.random.default_rng(int(seed))
    n = 5
    wavelength = rng.uniform(0.8, 2.5, n)
    direction = rng.uniform(0.0, math.pi, n)
    phase = rng.uniform(0.0, 2.0 * math.pi, n)
    weight = rng.uniform(0.5, 1.0, n)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    z = np.zeros(np.broadcast(x, y).shape)
    for lam, th, ph, w in zip(wavelength, direction, phase, weight):
        z += w * np.cos(2.0 * math.pi / lam * (math.cos(th) * x + math.sin(th) * y) + ph)
    return float(amplitude) * z / weight.sum()


def _step_height(y, edges, heights):
    """Height of a step profile: 0 before ``edges[0]`` (walking towards -Y), ``heights[i]``
    from ``edges[i]`` on."""
    order = -np.asarray(edges, dtype=float)  # increasing
    k = np.searchsorted(order, -np.asarray(y, dtype=float), side="right")
    return np.concatenate([[0.0], np.asarray(heights, dtype=float)])[k]


def terrain_height(kind: str, x, y, *, cycles: int = DEFAULT_CYCLES, **options) -> np.ndarray:
    """Height of the terrain ``build_walk_scene(kind, cycles=cycles, **options)`` builds, at
    world ``(x, y)`` (numpy arrays, broadcast), straight from the design: what a ray cast down
    from above hits. NaN where there is no terrain (beyond its ends or its ``half_width``).
    Exactly on a riser or a box wall the higher side counts."""
    o = _options(kind, options)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    y_back, y_end = _terrain_span(plan_walk(cycles))
    inside_x = np.abs(x) <= o["half_width"] + 1e-9
    if kind == "flat":
        z = np.zeros(x.shape)
        y_lo, y_hi = y_end - 3.0, y_back + 1.0
    elif kind == "slope":
        tan = math.tan(math.radians(float(o["angle_deg"])))
        z = np.maximum(0.0, (-float(o["start"]) - y) * tan)
        y_lo, y_hi = y_end, y_back
    elif kind == "stairs":
        risers = stairs_risers(o["flat_steps"], o["count"])
        heights = [o["rise"] * (k + 1) for k in range(int(o["count"]))]
        z = _step_height(y, risers, heights)
        y_lo, y_hi = min(y_end, risers[-1] - 1.5), y_back
    elif kind == "stairs_updown":
        up, down = stairs_updown_risers(o["flat_steps"], o["count_up"], o["count_down"],
                                        o["landing"])
        z = _step_height(y, *_updown_steps(float(o["rise"]), int(o["count_up"]), up, down))
        y_lo, y_hi = min(y_end, down[-1] - 1.5), y_back
    elif kind == "rubble":
        z = np.zeros(x.shape)
        for x0, x1, y0, y1, _z0, z1 in rubble_boxes(cycles, seed=o["seed"]):
            on = (x >= x0 - 1e-9) & (x <= x1 + 1e-9) & (y >= y0 - 1e-9) & (y <= y1 + 1e-9)
            z = np.where(on, np.maximum(z, z1), z)
        y_lo, y_hi = y_end, y_back
    else:  # heightfield
        z = _heightfield(x, y, o["amplitude"], o["seed"])
        y_lo, y_hi = y_end, y_back
    inside = inside_x & (y >= y_lo - 1e-9) & (y <= y_hi + 1e-9)
    return np.where(inside, z, np.nan)


# ================================================================================================
# Leg IK and bone matrices
# ================================================================================================

_FWD = np.array([0.0, -1.0, 0.0])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _pitch(b):
    """World rotation that pitches a forward (-Y) pointing foot toe-up by ``b``."""
    return _rx(-b)


def _unit(v):
    return v / np.linalg.norm(v)


def _hinge_frame(direction, axis):
    return np.column_stack([direction, axis, np.cross(direction, axis)])


def _two_bone(hip, target, l1, l2):
    """Knee position for a knee bending forward in the plane of hip->target and -Y."""
    d_vec = target - hip
    d = np.linalg.norm(d_vec)
    if d >= l1 + l2 - 1e-6 or d <= abs(l1 - l2):
        raise ValueError(f"ankle target out of reach (distance {d:.4f})")
    w = d_vec / d
    perp = _unit(_FWD - np.dot(_FWD, w) * w)
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    h = math.sqrt(max(l1 * l1 - a * a, 0.0))
    return hip + a * w + h * perp, np.cross(perp, w)


def _mat4(rot, pos):
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = pos
    return m


def _pose_matrices(plan, rest, lengths):
    """Armature-space pose matrices per bone, ``{bone: (N, 4, 4)}`` over the plan's N frames.

    ``rest``: bone -> 4x4 matrix_local; ``lengths``: bone -> length.
    """
    rest_inv = {k: np.linalg.inv(m) for k, m in rest.items()}
    # rest hinge frames of the legs
    hinge0 = {}
    for side in _SIDES:
        th, sh = rest[f"thigh.{side}"], rest[f"shin.{side}"]
        u0 = th[:3, 1]
        v0 = sh[:3, 1]
        n0 = _unit(np.cross(u0, v0))
        hinge0[side] = (_hinge_frame(u0, n0), _hinge_frame(v0, n0))

    worlds = []
    for i in range(len(plan["frames"])):
        world = {}

        def child(name, rot_world):
            parent = PARENTS[name]
            base = world[parent] @ rest_inv[parent] @ rest[name]
            world[name] = _mat4(rot_world, base[:3, 3])

        hips_rest = rest["hips"]
        world["hips"] = _mat4(_rz(plan["hips_yaw"][i]) @ hips_rest[:3, :3], plan["hips_pos"][i])
        child("spine", _rz(plan["spine_yaw"][i]) @ rest["spine"][:3, :3])
        for side in _SIDES:
            thigh, shin, foot, toe = (f"{b}.{side}" for b in ("thigh", "shin", "foot", "toe"))
            base = world["hips"] @ rest_inv["hips"] @ rest[thigh]
            hip = base[:3, 3]
            target = plan[side]["ankle"][i]
            knee, n = _two_bone(hip, target, lengths[thigh], lengths[shin])
            u = (knee - hip) / lengths[thigh]
            v = (target - knee) / lengths[shin]
            f0t, f0s = hinge0[side]
            child(thigh, _hinge_frame(u, n) @ f0t.T @ rest[thigh][:3, :3])
            child(shin, _hinge_frame(v, n) @ f0s.T @ rest[shin][:3, :3])
            b = plan[side]["pitch"][i]
            child(foot, _pitch(b) @ rest[foot][:3, :3])
            child(toe, _pitch(b + plan[side]["toe"][i]) @ rest[toe][:3, :3])
        worlds.append(world)
    return {name: np.array([world[name] for world in worlds]) for name in BONE_ORDER}


# ================================================================================================
# Blender data
# ================================================================================================


def _np4(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=float)


def build_armature(rest: dict, name: str = "Walker") -> bpy.types.Object:
    """An armature with the sample's bones (``BONE_ORDER``, parented as ``PARENTS``), from
    ``rest`` {bone: (head, tail)} (armature space), selected and active in the scene. Roll 0:
    every bone lies in a plane x = const, so its local X axis is world +X, about which hips,
    knees, ankles and toes flex. The development scenes (``sample_scenes/build.py``) build
    theirs with it too, from other proportions."""
    scene = bpy.context.scene
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    view_layer = bpy.context.view_layer
    for other in view_layer.objects:
        other.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit = {}
        for bone in BONE_ORDER:
            head, tail = rest[bone]
            edit[bone] = data.edit_bones.new(bone)
            edit[bone].head, edit[bone].tail, edit[bone].roll = tuple(head), tuple(tail), 0.0
        for bone, parent in PARENTS.items():
            if parent:
                edit[bone].parent = edit[parent]
                edit[bone].use_connect = bone in CONNECTED
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"
    return obj


def key_pose(obj: bpy.types.Object, frames: np.ndarray, matrices: dict, action_name: str = "Walk",
             located: frozenset = frozenset()) -> None:
    """Key every bone's quaternion (and the location of the root bones and of ``located``)
    on every frame so that Blender evaluates ``matrices`` {bone: (N, 4, 4) armature space;
    a bone's parent has them too} into the action ``action_name``. The first frame goes in
    with ``keyframe_insert`` (which makes the F-curves the same way on every Blender), the rest
    in bulk with ``foreach_set``. The development scenes key their rigs with it too."""
    bones = obj.data.bones
    values = {}
    pose_bones = obj.pose.bones
    for bone, world in matrices.items():
        parent = bones[bone].parent
        rest = _np4(bones[bone].matrix_local)
        if parent is None:
            basis = np.linalg.inv(rest) @ world
        else:
            relative = np.linalg.inv(_np4(parent.matrix_local)) @ rest
            basis = np.linalg.inv(relative) @ np.linalg.inv(matrices[parent.name]) @ world
        quats = np.array([Matrix(b[:3, :3].tolist()).to_quaternion() for b in basis])
        flips = np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0  # one hemisphere: no spins
        quats[1:] *= np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)[:, None]
        values[(f'pose.bones["{bone}"].rotation_quaternion', bone)] = quats
        pose_bones[bone].rotation_quaternion = quats[0]
        pose_bones[bone].keyframe_insert("rotation_quaternion", frame=int(frames[0]), group=bone)
        if parent is None or bone in located:
            values[(f'pose.bones["{bone}"].location', bone)] = basis[:, :3, 3]
            pose_bones[bone].location = basis[0, :3, 3]
            pose_bones[bone].keyframe_insert("location", frame=int(frames[0]), group=bone)
    action = obj.animation_data.action
    action.name = action_name
    curves = {(fc.data_path, fc.array_index): fc for fc in compat.action_fcurves(action, compat.assigned_slot(obj))}
    frames = np.asarray(frames, dtype=float)
    for (path, _bone), channel in values.items():
        for index in range(channel.shape[1]):
            points = curves[(path, index)].keyframe_points
            points.add(len(frames) - len(points))
            points.foreach_set("co", np.column_stack([frames, channel[:, index]]).ravel())
            curves[(path, index)].update()


def evaluation_error(obj: bpy.types.Object, frames, matrices: dict) -> float:
    """Largest distance (m) between the joints Blender evaluates and ``matrices`` {bone: (N, 4,
    4) armature space} on ``frames``, with the bones' axes compared as well (a unit vector off
    by e counts e)."""
    scene = bpy.context.scene
    error = 0.0
    for index, frame in enumerate(frames):
        scene.frame_set(int(frame))
        for bone, world in matrices.items():
            error = max(error, float(np.abs(_np4(obj.pose.bones[bone].matrix) - world[index]).max()))
    scene.frame_set(int(frames[0]))
    return error


def _material(name, rgba):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = rgba
    return mat


def _mesh_object(coll, name, verts, faces, mat, *, solid=False):
    """A mesh object with world-space vertices. Open surfaces must be wound to face up;
    a closed ``solid`` gets its normals pointed outwards."""
    import bmesh

    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, v)) for v in verts], [], faces)
    if solid:
        bm = bmesh.new()
        bm.from_mesh(mesh)
        bmesh.ops.recalc_face_normals(bm, faces=bm.faces)
        bm.to_mesh(mesh)
        bm.free()
    mesh.validate()
    mesh.update()
    mesh.materials.append(mat)
    obj = bpy.data.objects.new(name, mesh)
    coll.objects.link(obj)
    return obj


def _grid_object(coll, name, verts, quads, mat):
    """A mesh object from numpy vertices (n, 3) and quads (m, 4), already wound to face up."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", np.ascontiguousarray(verts, dtype=np.float32).ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(quads, dtype=np.int32).ravel())
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.validate()
    mesh.materials.append(mat)
    obj = bpy.data.objects.new(name, mesh)
    coll.objects.link(obj)
    return obj


def _quad_strip(profile, x0, x1):
    """A surface swept along X from a (y, z) polyline running towards -Y (faces up)."""
    verts = [(x0, y, z) for y, z in profile] + [(x1, y, z) for y, z in profile]
    n = len(profile)
    faces = [(i, i + 1, n + i + 1, n + i) for i in range(n - 1)]
    return verts, faces


def _swept_solid(coll, name, profile, half, mat):
    """A closed solid: the (y, z) polygon ``profile`` swept along X from -half to half, with
    its side walls."""
    n = len(profile)
    verts = [(-half, y, z) for y, z in profile] + [(half, y, z) for y, z in profile]
    faces = [(i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    faces += [tuple(range(n)), tuple(range(2 * n - 1, n - 1, -1))]
    return _mesh_object(coll, name, verts, faces, mat, solid=True)


def _clip_extent(plan):
    ys = [plan["hips_pos"][:, 1].min(), plan["L"]["ankle"][:, 1].min(),
          plan["R"]["ankle"][:, 1].min()]
    return float(min(ys))  # most negative y reached


def _terrain_span(plan):
    """(y_back, y_end): the terrain runs from y_back (behind the start) to y_end (ahead)."""
    return TERRAIN_BACK, _clip_extent(plan) - TERRAIN_AHEAD


def _build_terrain(coll, kind, plan, opts):
    y_back, y_end = _terrain_span(plan)
    if kind == "flat":
        half = float(opts.pop("half_width", 5.0))
        mat = _material("Ground", (0.55, 0.6, 0.5, 1.0))
        verts, faces = _quad_strip([(y_back + 1.0, 0.0), (y_end - 3.0, 0.0)], -half, half)
        _mesh_object(coll, "Ground", verts, faces, mat)
    elif kind == "slope":
        angle = math.radians(float(opts.pop("angle_deg", 12.0)))
        start = float(opts.pop("start", 1.0))  # metres of flat ground ahead of the start
        half = float(opts.pop("half_width", 1.5))
        mat = _material("Slope", (0.6, 0.55, 0.45, 1.0))
        y0 = -start
        profile = [(y_back, 0.0), (y0, 0.0), (y_end, (y0 - y_end) * math.tan(angle))]
        verts, faces = _quad_strip(profile, -half, half)
        _mesh_object(coll, "Slope", verts, faces, mat)
    elif kind == "stairs":
        rise = float(opts.pop("rise", 0.16))
        count = int(opts.pop("count", 8))
        flat_steps = int(opts.pop("flat_steps", 4))
        half = float(opts.pop("half_width", 1.0))
        risers = stairs_risers(flat_steps, count)
        y_land_end = min(y_end, risers[-1] - 1.5)
        floor_mat = _material("Floor", (0.5, 0.5, 0.5, 1.0))
        stair_mat = _material("Stairs", (0.7, 0.62, 0.5, 1.0))
        verts, faces = _quad_strip([(y_back, 0.0), (risers[0], 0.0)], -half, half)
        _mesh_object(coll, "Floor", verts, faces, floor_mat)
        # closed solid: the step profile swept along X, with side walls and a bottom
        prof = [(risers[0], 0.0)]
        for k, y in enumerate(risers):
            prof += [(y, rise * (k + 1))]
            nxt = risers[k + 1] if k + 1 < count else y_land_end
            prof += [(nxt, rise * (k + 1))]
        prof += [(y_land_end, 0.0)]
        _swept_solid(coll, "Stairs", prof, half, stair_mat)
    elif kind == "stairs_updown":
        o = _options(kind, opts)
        opts.clear()
        rise, half = float(o["rise"]), float(o["half_width"])
        up, down = stairs_updown_risers(o["flat_steps"], o["count_up"], o["count_down"],
                                        o["landing"])
        edges, heights = _updown_steps(rise, int(o["count_up"]), up, down)
        y_floor_end = min(y_end, down[-1] - 1.5)
        floor_mat = _material("Floor", (0.5, 0.5, 0.5, 1.0))
        stair_mat = _material("Stairs", (0.7, 0.62, 0.5, 1.0))
        verts, faces = _quad_strip([(y_back, 0.0), (up[0], 0.0)], -half, half)
        v2, f2 = _quad_strip([(down[-1], 0.0), (y_floor_end, 0.0)], -half, half)
        faces += [tuple(i + len(verts) for i in f) for f in f2]
        _mesh_object(coll, "Floor", verts + v2, faces, floor_mat)
        # one closed solid: up, the landing, down; swept along X, side walls and a bottom
        prof, z = [(edges[0], 0.0)], 0.0
        for k, (y, h) in enumerate(zip(edges, heights)):
            if k:
                prof.append((y, z))
            prof.append((y, h))
            z = h
        _swept_solid(coll, "Stairs", prof, half, stair_mat)
    elif kind == "rubble":
        o = _options(kind, opts)
        opts.clear()
        half = float(o["half_width"])
        cycles = (plan["frame_end"] - plan["frame_start"]) // CYCLE
        floor_mat = _material("Floor", (0.5, 0.5, 0.5, 1.0))
        rubble_mat = _material("Rubble", (0.62, 0.56, 0.5, 1.0))
        verts, faces = _quad_strip([(y_back, 0.0), (y_end, 0.0)], -half, half)
        _mesh_object(coll, "Floor", verts, faces, floor_mat)
        verts, faces = [], []
        for x0, x1, y0, y1, z0, z1 in rubble_boxes(cycles, seed=o["seed"]):
            b = len(verts)
            verts += [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
            # corners: index = 4 * top + 2 * (y == y1) + (x == x1); wound outwards
            faces += [(b + 0, b + 2, b + 3, b + 1), (b + 4, b + 5, b + 7, b + 6),
                      (b + 0, b + 1, b + 5, b + 4), (b + 2, b + 6, b + 7, b + 3),
                      (b + 0, b + 4, b + 6, b + 2), (b + 1, b + 3, b + 7, b + 5)]
        _mesh_object(coll, "Rubble", verts, faces, rubble_mat, solid=True)
    elif kind == "heightfield":
        o = _options(kind, opts)
        opts.clear()
        half, res = float(o["half_width"]), float(o["resolution"])
        nx = max(1, math.ceil(2 * half / res - 1e-9))
        ny = max(1, math.ceil((y_back - y_end) / res - 1e-9))
        gx, gy = np.meshgrid(np.linspace(-half, half, nx + 1), np.linspace(y_end, y_back, ny + 1))
        gz = _heightfield(gx, gy, o["amplitude"], o["seed"])
        idx = np.arange(gx.size).reshape(gx.shape)  # rows: y increasing, columns: x increasing
        quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1)
        mat = _material("Heightfield", (0.5, 0.58, 0.45, 1.0))
        _grid_object(coll, "Heightfield", np.stack([gx, gy, gz], axis=-1).reshape(-1, 3),
                     quads.reshape(-1, 4), mat)
    else:
        raise ValueError(f"terrain must be one of {TERRAIN_KINDS}, not {kind!r}")
    if opts:
        raise TypeError(f"unknown options for terrain {kind!r}: {sorted(opts)}")


def build_walk_scene(terrain: str = "stairs", *, cycles: int = DEFAULT_CYCLES,
                     verify: bool = True, character: bool = False, **terrain_options) -> WalkScene:
    """Build the walker, its "Walk" action and the terrain into the current (empty) file.

    ``terrain``: one of ``TERRAIN_KINDS``. ``cycles``: gait cycles in the clip (24 frames
    each; the clip is frames 1 .. 1 + 24 * cycles). ``verify``: check, frame by frame, that
    Blender evaluates the designed walk (skip it for very long benchmark clips).
    ``character``: also add the character mesh "Character" skinned to the walker
    (:mod:`.character`: shoes whose bottoms are the sole, 8 cm wide, their heels under the
    ankles, where this walk's heel strike turns; off by default). Terrain options:

    - stairs: ``rise=0.16``, ``count=8`` (steps; the landing is at ``rise * count``),
      ``flat_steps=4`` (listed plants on the floor before the first riser), ``half_width=1.0``;
      the run is fixed at 0.30 m (half the step length) so every plant is centred on a tread.
    - slope: ``angle_deg=12.0``, ``start=1.0`` (metres of flat ground ahead of the start),
      ``half_width=1.5``.
    - flat: ``half_width=5.0``.
    - stairs_updown: ``rise=0.16``, ``count_up=4`` (risers up; the top landing is at
      ``rise * count_up``), ``landing=1.2`` (metres of top landing, rounded to whole 0.30 m
      runs), ``count_down=4`` (risers down, ``<= count_up``; the last one drops to the floor),
      ``flat_steps=4``, ``half_width=1.0``. Floor (object "Floor", z = 0), the solid "Stairs",
      floor again; the run is 0.30 m up and down, and every plant lies on one tread, the
      landing or the floor with 5 cm to spare at heel and toe (see ``stairs_updown_risers``).
      With the defaults the listed plants from frame 55 on stand at 0.16, 0.48, 0.64, 0.64,
      0.32, 0 and 0 m; ``cycles=6`` (the default) is enough: its last whole steps, at frames
      115 and 127, are on the floor after the stairs (``cycles=5`` ends with the one at 103,
      on the 0.32 m tread going down).
    - rubble: ``seed=7``, ``half_width=1.0``. A floor ("Floor", z = 0) and, in the object
      "Rubble", closed axis-aligned boxes (6 faces each) 0.05-0.12 m high and 0.10-0.25 m
      across, about one every 0.45 m along each foot's line (31 boxes with the defaults); see
      ``rubble_boxes``. Plants land on a box, on the floor or across a box edge (with the
      defaults 4, 3 and 4 of the 11 listed plants), and most boxes are only under a swing.
    - heightfield: ``amplitude=0.10`` (``|z| <= amplitude``), ``seed=3``, ``resolution=0.03``
      (grid spacing in metres), ``half_width=1.0``. One grid mesh "Heightfield": a sum of
      five plane waves, wavelengths 0.8-2.5 m, random directions and phases.

    Every terrain is ``2 * half_width`` wide in X, centred on x = 0, and runs from 4 m behind
    the start to 2 m past the furthest point the walk reaches (flat: 1 m and 3 m further; the
    stairs end at most 1.5 m past their last riser); ``terrain_height`` gives its height.
    """
    if terrain not in TERRAIN_KINDS:
        raise ValueError(f"terrain must be one of {TERRAIN_KINDS}, not {terrain!r}")
    scene = bpy.context.scene
    plan = plan_walk(cycles)

    coll = bpy.data.collections.new("Terrain")
    scene.collection.children.link(coll)
    _build_terrain(coll, terrain, plan, dict(terrain_options))

    scene.render.fps = FPS
    scene.render.fps_base = 1.0
    scene.frame_start = plan["frame_start"]
    scene.frame_end = plan["frame_end"]

    obj = build_armature(_rest_heads())
    bones = obj.data.bones
    matrices = _pose_matrices(plan, {n: _np4(bones[n].matrix_local) for n in BONE_ORDER},
                              {n: bones[n].length for n in BONE_ORDER})
    key_pose(obj, plan["frames"], matrices)
    err = evaluation_error(obj, plan["frames"], matrices) if verify else 0.0
    if character:
        character_mesh.add_character(obj, heel_back=0.0, width=0.08)
    if err > 1e-4:
        raise RuntimeError(f"Blender evaluates the walk {err:.2e} m away from the design")
    return WalkScene(armature=obj, terrain=coll, steps=plan["steps"], fps=FPS)
