"""A parametric flat-ground walk, designed in numpy (no Blender): rig proportions, the heel-toe
cycle of every step, and the pose of every bone at any time.

The walk has the sample rig's bones and layout (``hips``, ``spine``, ``thigh.L``, ``shin.L``,
``foot.L``, ``toe.L`` and the R side; the character faces -Y, its left is +X, the FK walk is on
flat ground z = 0) and every joint moves in the leg's own vertical plane ``x = +-hip_half_width``.
Positions along the walk are ``s = -y`` (forward), heights ``z``.

Each step of a foot runs through the heel-toe cycle, each event an integer frame,
``strike <= plant <= roll <= lift``:

- ``strike .. plant``: the heel touches and the foot turns down about the heel's bottom edge
  (the pivot stays put) until it is flat;
- ``plant .. roll``: the foot stands flat and still;
- ``roll .. lift``: the heel rises, the foot turns about the toe (ball) joint and the toe bone
  keeps still, so the toe pad stays put on the ground;
- ``lift .. next strike``: the swing.

Stance legs are solved exactly (two bones, the knee forward) from the foot and the pelvis;
during the roll the knee flexes to the toe-off flexion and the foot turns about the toe joint
as far as that takes the ankle (the push-off). Swing legs are planned in joint angles (thigh,
knee, foot pitch, toe flex) by cubic Hermite curves that meet the stance's angles and rates at
toe-off and heel strike, the knee through its swing peak. The pelvis is the highest smooth
curve (a few harmonics of the step) that keeps the stance knees flexed. Every joint path has
continuous rates: no corners.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SIDES = {"L": 1.0, "R": -1.0}
BONE_ORDER = ("hips", "spine", "thigh.L", "shin.L", "foot.L", "toe.L",
              "thigh.R", "shin.R", "foot.R", "toe.R")
PARENTS = {"hips": None, "spine": "hips"}
for _side in SIDES:
    PARENTS.update({f"thigh.{_side}": "hips", f"shin.{_side}": f"thigh.{_side}",
                    f"foot.{_side}": f"shin.{_side}", f"toe.{_side}": f"foot.{_side}"})
CONNECTED = frozenset(n for n in PARENTS if n.split(".")[0] in ("spine", "shin", "foot", "toe"))
EVENTS = ("strike", "plant", "roll", "lift")
# Real walks turn the knee at most this fast (degrees per frame at 24 fps; CMU walks measured
# 7-12): the generator's gaits stay inside it.
KNEE_SPEED_RANGE_24FPS = (7.0, 12.0)
# A slightly bent stance knee: no more than this while the foot is flat (degrees).
STANCE_KNEE_MAX = 25.0
_DERIVATIVE_STEP = 1e-3  # frames, for the numerical derivatives at the swing's ends


@dataclass(frozen=True)
class Proportions:
    """The rig, in metres. The sole is the rest floor z = 0.

    thigh, shin : bone lengths (hip to knee, knee to ankle)
    hip_half_width : hip joints at x = +-this (and the feet under them)
    ankle_height, ball_height : ankle and toe (ball) joint above the sole
    heel_back : the sole's rear edge behind the ankle
    ball_ahead : the toe joint ahead of the ankle
    foot_length : heel to toe tip
    foot_width : the sole's width, the same at heel, ball and toe tip
    pelvis_up : the hips bone's head above the hip joints
    torso : hips head to the spine's tail (the top of the torso)
    """

    thigh: float = 0.45
    shin: float = 0.43
    hip_half_width: float = 0.10
    ankle_height: float = 0.085
    ball_height: float = 0.028
    heel_back: float = 0.06
    ball_ahead: float = 0.15
    foot_length: float = 0.26
    foot_width: float = 0.10
    pelvis_up: float = 0.04
    torso: float = 0.55

    @property
    def leg(self) -> float:
        return self.thigh + self.shin

    @property
    def tip_ahead(self) -> float:
        """The toe tip ahead of the ankle."""
        return self.foot_length - self.heel_back

    def rest(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Bone -> (head, tail), armature space, the rest pose: legs straight under the hips
        with the knee bent 2 degrees forward, feet flat on z = 0."""
        bend = math.radians(2.0)
        inner = math.pi - bend
        reach = math.sqrt(self.thigh**2 + self.shin**2 - 2 * self.thigh * self.shin * math.cos(inner))
        off_line = math.asin(self.shin * math.sin(inner) / reach)
        hip_z = self.ankle_height + reach
        hips = np.array([0.0, 0.0, hip_z + self.pelvis_up])
        bones = {"hips": (hips, hips + [0.0, 0.0, 0.12]),
                 "spine": (hips + [0.0, 0.0, 0.12], hips + [0.0, 0.0, self.torso])}
        for side, sign in SIDES.items():
            x = sign * self.hip_half_width
            hip = np.array([x, 0.0, hip_z])
            knee = np.array([x, -self.thigh * math.sin(off_line), hip_z - self.thigh * math.cos(off_line)])
            ankle = np.array([x, 0.0, self.ankle_height])
            ball = np.array([x, -self.ball_ahead, self.ball_height])
            tip = np.array([x, -self.tip_ahead, 0.0])
            bones[f"thigh.{side}"] = (hip, knee)
            bones[f"shin.{side}"] = (knee, ankle)
            bones[f"foot.{side}"] = (ankle, ball)
            bones[f"toe.{side}"] = (ball, tip)
        return bones

    def footprint(self, side: str) -> list[tuple[str, np.ndarray]]:
        """The sole's outline at rest: heel, ball and toe tip, each at both sides (-X first),
        as (bone, armature-space point). The heel belongs to the foot; the ball and the toe
        tip to the toe, which stays still while the foot turns about the toe joint."""
        x = SIDES[side] * self.hip_half_width
        half = self.foot_width / 2
        points = []
        for bone, ahead in ((f"foot.{side}", -self.heel_back), (f"toe.{side}", self.ball_ahead),
                            (f"toe.{side}", self.tip_ahead)):
            for dx in (-half, half):
                points.append((bone, np.array([x + dx, -ahead, 0.0])))
        return points


@dataclass(frozen=True)
class Gait:
    """The walk's timing and shape. Frames are the clip's; a cycle is two steps.

    fps : frames per second
    step_length : metres between consecutive plants of the two feet (a stride is two)
    period : frames per cycle (even, so the two feet's events are whole frames)
    strike_to_plant, strike_to_roll, strike_to_lift : the heel-toe cycle's events after the
        strike, whole frames (``0 <= plant <= roll <= lift``, lift is the end of the stance)
    strike_pitch : the foot's toe-up pitch when the heel touches (radians)
    toe_off_knee : the knee's flexion at toe-off (radians): during the roll the knee flexes
        to it, which raises the heel about the toe joint (the push-off)
    lift_pitch : the largest heel-up pitch of the rolling foot (radians): the pelvis is low
        enough that the push-off needs no more
    swing_knee : the swing's largest knee flexion (radians)
    stance_knee : the stance knee's smallest flexion (radians): the pelvis height follows
    swing_peak : where in the swing the knee flexes most (fraction of the swing)
    thigh_peak, thigh_overshoot : where in the swing the thigh flexes most (fraction of the
        swing), and how far past its strike angle (radians)
    level_at : where in the swing the foot is level (fraction of the swing)
    bob : the pelvis's vertical bob (metres, amplitude; highest at each mid-stance)
    first_strike : the left foot's first heel strike (frame; the right's is half a period on)
    """

    fps: int = 24
    step_length: float = 0.7
    period: int = 28
    strike_to_plant: int = 2
    strike_to_roll: int = 11
    strike_to_lift: int = 17
    strike_pitch: float = math.radians(18.0)
    toe_off_knee: float = math.radians(35.0)
    lift_pitch: float = math.radians(50.0)
    swing_knee: float = math.radians(60.0)
    stance_knee: float = math.radians(8.0)
    swing_peak: float = 0.3
    thigh_peak: float = 0.75
    thigh_overshoot: float = math.radians(4.0)
    level_at: float = 0.35
    bob: float = 0.02
    mid_stance: float = 6.5
    first_strike: int = -10

    @property
    def speed(self) -> float:
        """Metres per second."""
        return 2 * self.step_length * self.fps / self.period

    @property
    def per_frame(self) -> float:
        return 2 * self.step_length / self.period

    def __post_init__(self):
        if self.period % 2:
            raise ValueError("the period must be an even number of frames")
        if not 0 <= self.strike_to_plant <= self.strike_to_roll <= self.strike_to_lift < self.period:
            raise ValueError("the events must come in order: strike <= plant <= roll <= lift")


# --- small numerical helpers ------------------------------------------------------------------

def _hermite(t, t0, t1, start, end):
    """Cubic Hermite from ``start`` to ``end`` (each (value, rate per frame)) over ``t0 .. t1``."""
    h = t1 - t0
    u = (np.asarray(t, dtype=float) - t0) / h
    (p0, v0), (p1, v1) = start, end
    return ((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * h * v0
            + (-2 * u**3 + 3 * u**2) * p1 + (u**3 - u**2) * h * v1)


def _rate(function, t):
    """(value, rate per frame) of a function of time at ``t`` (central difference)."""
    h = _DERIVATIVE_STEP
    return function(t), (function(t + h) - function(t - h)) / (2 * h)


def _strike_ease(w):
    """The strike's pitch, 1 at the strike (w = 1) to 0 at the plant (w = 0): flat at the
    plant with zero rate and curvature, turning slowly (slope 0.5) as the heel touches."""
    return w**3 * (3.5 - 2.5 * w)


def _rotate(vector, angle):
    """(s, z) vectors turned counter-clockwise (toe up) by ``angle``; broadcast."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vector[..., 0] - s * vector[..., 1], s * vector[..., 0] + c * vector[..., 1]], -1)


def _angle(vector):
    return np.arctan2(vector[..., 1], vector[..., 0])


# --- the design -------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Step:
    """One step's events (whole frames) and where its heel lands. The heel touches on frame
    ``strike`` and the foot is flat on frame ``plant``; it starts to turn half a frame before
    ``roll`` and the toes leave half a frame before ``lift``, so that ``roll`` is the first
    frame with the heel up and ``lift`` the first with the toes off."""

    side: str
    strike: int
    plant: int
    roll: int
    lift: int
    heel: float  # s of the sole's rear edge (the strike's pivot)

    @property
    def heel_off(self) -> float:
        return self.roll - 0.5

    @property
    def toe_off(self) -> float:
        return self.lift - 0.5


@dataclass
class WalkDesign:
    """The walk: the joints at any time, its steps, the rig's rest and footprint.

    Angles of the legs' bones are turns about +X from their rest orientation: the armature's
    bones keep roll 0 in planes x = const, so Blender turns them about +X too. Build it with
    :func:`design_walk`.
    """

    proportions: Proportions
    gait: Gait
    frame_start: int
    frame_end: int
    steps_all: dict = field(default_factory=dict)  # side -> [_Step], every step touching the clip
    _s_origin: float = 0.0
    _pelvis: tuple = (0.0, 0.0, 1.0, np.zeros((0, 2)))  # start, half period, mean, harmonics
    _roll_knee: dict = field(default_factory=dict)  # _Step -> (flexion, rate) at its roll

    # -- the pelvis ---------------------------------------------------------------------------
    def hip_s(self, t):
        return self.gait.per_frame * (np.asarray(t, dtype=float) - self._s_origin)

    def hip_z(self, t):
        """Hip joints' height (see :func:`_fit_pelvis`)."""
        start, half, mean, harmonics = self._pelvis
        phase = 2 * np.pi * (np.asarray(t, dtype=float) - start) / half
        z = np.full(phase.shape, mean)
        for k, (a, b) in enumerate(harmonics, start=1):
            z = z + a * np.cos(k * phase) + b * np.sin(k * phase)
        return z

    def _hip(self, t):
        return np.stack([self.hip_s(t), self.hip_z(t)], -1)

    # -- one foot's stance --------------------------------------------------------------------
    def _reach(self, flexion):
        """Hip to ankle for a knee flexion (radians)."""
        p = self.proportions
        return np.sqrt(p.thigh**2 + p.shin**2 + 2 * p.thigh * p.shin * np.cos(flexion))

    def _ball_joint(self, step):
        p = self.proportions
        return np.array([step.heel + p.heel_back + p.ball_ahead, p.ball_height])

    def _flat(self, step, t):
        """Ankle (s, z) and foot pitch of the strike and flat phases (the heel's pivot)."""
        p, g = self.proportions, self.gait
        w = (step.plant - np.atleast_1d(np.asarray(t, dtype=float))) / max(step.plant - step.strike, 1e-9)
        pitch = g.strike_pitch * _strike_ease(np.clip(w, 0.0, None))
        return np.array([step.heel, 0.0]) + _rotate(np.array([p.heel_back, p.ankle_height]), pitch), pitch

    def _roll_flexion(self, step, t):
        """The knee's flexion during the roll: from the flat phase's (value and rate) to the
        toe-off flexion, a quadratic in time."""
        flexion, rate = self._roll_knee[step]
        span = max(step.toe_off - step.heel_off, 1e-9)
        tau = np.asarray(t, dtype=float) - step.heel_off
        curve = (self.gait.toe_off_knee - flexion - rate * span) / span**2
        return flexion + rate * tau + curve * tau * tau

    def _rolling(self, step, t):
        """Ankle (s, z) and foot pitch while the foot turns about the still toe joint: the
        ankle on the circle about the toe joint, at the knee's reach from the hip."""
        p = self.proportions
        joint = self._ball_joint(step)
        arm = np.array([-p.ball_ahead, p.ankle_height - p.ball_height])
        radius = float(np.linalg.norm(arm))
        to_hip = self._hip(t) - joint
        apart = np.linalg.norm(to_hip, axis=-1)
        reach = self._reach(self._roll_flexion(step, t))
        along = (radius**2 - reach**2 + apart**2) / (2 * apart)
        across = np.sqrt(np.clip(radius**2 - along**2, 0.0, None))
        unit = to_hip / apart[..., None]
        normal = np.stack([-unit[..., 1], unit[..., 0]], -1)  # the heel's side of the hip line
        ankle = joint + along[..., None] * unit + across[..., None] * normal
        return ankle, _angle(ankle - joint) - _angle(arm)

    def _stance(self, step: _Step, t):
        """Ankle (s, z), foot pitch and toe flex (relative to the foot) in ``step``'s stance;
        each phase's formula goes on smoothly a little past its ends (for the rates)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ankle, pitch = self._flat(step, t)
        rolling = (t > step.heel_off) & (step.lift > step.roll)
        if rolling.any():
            ankle[rolling], pitch[rolling] = self._rolling(step, t[rolling])
        toe = np.where(rolling, -pitch, 0.0)  # rolling: the toe bone keeps still
        return ankle, pitch, toe

    def _leg_angles(self, hip, ankle):
        """Thigh angle from straight down (forward positive) and knee flexion, two bones."""
        p = self.proportions
        d_vec = ankle - hip
        d = np.linalg.norm(d_vec, axis=-1)
        if np.any(d >= p.leg - 1e-9):
            raise ValueError(f"a stance leg out of reach ({d.max():.4f} m of {p.leg:.4f})")
        direction = np.arctan2(d_vec[..., 0], -d_vec[..., 1])
        inner = np.arccos(np.clip((p.thigh**2 + p.shin**2 - d * d) / (2 * p.thigh * p.shin), -1, 1))
        off_line = np.arccos(np.clip((p.thigh**2 + d * d - p.shin**2) / (2 * p.thigh * d), -1, 1))
        return direction + off_line, np.pi - inner

    def _stance_angles(self, step, t):
        ankle, pitch, toe = self._stance(step, t)
        thigh, knee = self._leg_angles(self._hip(t), ankle)
        return np.stack([thigh, knee, pitch, toe], -1)

    def _swing_angles(self, step: _Step, after: _Step, t):
        """(thigh, knee, foot pitch, toe flex) from ``step``'s lift to ``after``'s strike:
        values and rates met at both ends, each through a waypoint (see :class:`Gait`); the
        toes at rest from mid-swing."""
        t0, t1 = step.toe_off, after.strike
        start, end = (np.array(_rate(lambda x, s=s: self._stance_angles(s, x), float(time)))[:, 0]
                      for s, time in ((step, t0), (after, t1)))
        t = np.asarray(t, dtype=float)
        # The thigh flexes to a little past its strike angle early in the swing and settles
        # back onto it; the knee flexes to the swing peak early on and extends to the strike.
        g = self.gait
        thigh_time = t0 + g.thigh_peak * (t1 - t0)
        thigh_peak = (end[0, 0] + g.thigh_overshoot, 0.0)
        thigh = np.where(t < thigh_time, _hermite(t, t0, thigh_time, start[:, 0], thigh_peak),
                         _hermite(t, thigh_time, t1, thigh_peak, end[:, 0]))
        knee_time = t0 + g.swing_peak * (t1 - t0)
        knee_peak = (g.swing_knee, 0.0)
        knee = np.where(t < knee_time, _hermite(t, t0, knee_time, start[:, 1], knee_peak),
                        _hermite(t, knee_time, t1, knee_peak, end[:, 1]))
        # The foot levels out by ``level_at`` of the swing (from toe-off's pitch, still turning
        # heel-up), then turns toe-up onto the strike.
        level_time = t0 + g.level_at * (t1 - t0)
        level = (0.0, 0.0)
        pitch = np.where(t < level_time, _hermite(t, t0, level_time, start[:, 2], level),
                         _hermite(t, level_time, t1, level, end[:, 2]))
        rested = t0 + 0.5 * (t1 - t0)
        toe = np.where(t < rested, _hermite(t, t0, rested, start[:, 3], (0.0, 0.0)), 0.0)
        return np.stack([thigh, knee, pitch, toe], -1)

    # -- everything at once -------------------------------------------------------------------
    def leg_angles(self, side: str, t) -> np.ndarray:
        """(thigh, knee, foot pitch, toe flex) of one leg at times ``t``, shape (T, 4), radians:
        the thigh from straight down (forward positive), the knee's flexion, the foot's pitch
        (toe up positive, 0 flat), the toe's flex relative to the foot (up positive)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.full((len(t), 4), np.nan)
        steps = self.steps_all[side]
        for index, step in enumerate(steps):
            in_stance = (t >= step.strike) & (t <= step.toe_off)
            if in_stance.any():
                out[in_stance] = self._stance_angles(step, t[in_stance])
            if index + 1 < len(steps):
                after = steps[index + 1]
                in_swing = (t > step.toe_off) & (t < after.strike)
                if in_swing.any():
                    out[in_swing] = self._swing_angles(step, after, t[in_swing])
        if np.isnan(out).any():
            raise ValueError("times outside the designed steps")
        return out

    def joints(self, t) -> dict:
        """World joint positions and bone turns at times ``t`` (T,).

        Keys: ``hips`` (T, 3), the hips bone's head; per side ("L", "R") a dict of ``hip``,
        ``knee``, ``ankle``, ``ball`` (the toe joint), ``tip`` (the toe bone's tail, on the
        sole), ``heel_sole`` and ``ball_sole`` (the sole's centre line at the heel's rear edge
        and under the toe joint), each (T, 3); ``turn``: {bone: (T,)} radians about +X from the bone's rest orientation;
        ``flexion``: {side: (T,)} the knee's flexion (radians, bent forward positive).
        """
        p = self.proportions
        t = np.atleast_1d(np.asarray(t, dtype=float))
        rest = p.rest()
        s, z = self.hip_s(t), self.hip_z(t)
        out = {"hips": np.stack([np.zeros_like(t), -s, z + p.pelvis_up], -1), "flexion": {},
               "turn": {"hips": np.zeros_like(t), "spine": np.zeros_like(t)}}
        for side, sign in SIDES.items():
            thigh, knee, pitch, toe = self.leg_angles(side, t).T
            shin = thigh - knee
            hip2 = np.stack([s, z], -1)
            knee2 = hip2 + p.thigh * np.stack([np.sin(thigh), -np.cos(thigh)], -1)
            ankle2 = knee2 + p.shin * np.stack([np.sin(shin), -np.cos(shin)], -1)
            ball2 = ankle2 + _rotate(np.array([p.ball_ahead, p.ball_height - p.ankle_height]), pitch)
            tip2 = ball2 + _rotate(np.array([p.tip_ahead - p.ball_ahead, -p.ball_height]), pitch + toe)
            heel2 = ankle2 + _rotate(np.array([-p.heel_back, -p.ankle_height]), pitch)
            under_ball2 = ball2 + _rotate(np.array([0.0, -p.ball_height]), pitch + toe)
            x = np.full_like(t, sign * p.hip_half_width)
            out[side] = {name: np.stack([x, -point[:, 0], point[:, 1]], -1) for name, point in
                         (("hip", hip2), ("knee", knee2), ("ankle", ankle2), ("ball", ball2), ("tip", tip2),
                          ("heel_sole", heel2), ("ball_sole", under_ball2))}
            # A bone's turn about +X from rest: minus its direction's change in the (s, z) plane.
            for bone, now in (("thigh", knee2 - hip2), ("shin", ankle2 - knee2),
                              ("foot", ball2 - ankle2), ("toe", tip2 - ball2)):
                head, tail = rest[f"{bone}.{side}"]
                rest_angle = math.atan2(tail[2] - head[2], -(tail[1] - head[1]))
                out["turn"][f"{bone}.{side}"] = -(_angle(now) - rest_angle)
            out["flexion"][side] = knee
        return out

    # -- steps --------------------------------------------------------------------------------
    def steps(self) -> dict[str, list[dict]]:
        """Foot bone -> the steps inside the clip, as dicts with the four events, clipped to
        the clip exactly: a strike before the first frame is left out, a plant (or roll)
        before it moves to it, a lift past the last frame moves to the frame after it, a roll
        past the last frame is left out (the foot is flat to the end)."""
        out = {}
        first, last = self.frame_start, self.frame_end
        for side, steps in self.steps_all.items():
            listed = []
            for step in steps:
                if step.lift <= first or step.plant > last:
                    continue
                event = {"plant": max(step.plant, first), "lift": min(step.lift, last + 1)}
                if step.strike >= first:
                    event["strike"] = step.strike
                if step.roll <= last:
                    event["roll"] = max(step.roll, event["plant"])
                listed.append({k: event[k] for k in EVENTS if k in event})
            out[f"foot.{side}"] = listed
        return out

    def knee_speed_24fps(self) -> float:
        """FK's largest knee change per frame on the clip's frames, in degrees per frame at
        24 fps (the clip's own per-frame change scaled by fps / 24)."""
        frames = np.arange(self.frame_start, self.frame_end + 1)
        flexion = self.joints(frames)["flexion"]
        largest = max(np.abs(np.diff(flexion[side])).max() for side in SIDES)
        return math.degrees(largest) * self.gait.fps / 24.0


def footprint_world(design: WalkDesign, joints: dict, side: str) -> np.ndarray:
    """The footprint (:meth:`Proportions.footprint`'s order: heel, ball, toe tip, each -X side
    first) at the times of ``joints`` (from :meth:`WalkDesign.joints`), shape (T, 6, 3)."""
    half = design.proportions.foot_width / 2
    centre = np.stack([joints[side][name] for name in ("heel_sole", "ball_sole", "tip")], 1)
    corners = np.repeat(centre, 2, axis=1)
    corners[:, 0::2, 0] -= half
    corners[:, 1::2, 0] += half
    return corners


def design_problems(design: WalkDesign) -> list[str]:
    """What keeps the walk from moving like a real one, on flat ground z = 0 (empty when it
    does): knee speed outside the stated range, a knee bent backwards or a stance knee more
    than slightly bent, a swing knee off its peak, a footprint point or foot joint below the
    floor."""
    g = design.gait
    problems = []
    speed = design.knee_speed_24fps()
    low, high = KNEE_SPEED_RANGE_24FPS
    if not low <= speed <= high:
        problems.append(f"knee speed {speed:.1f} deg/frame at 24 fps, not {low}-{high}")
    t = np.linspace(design.frame_start, design.frame_end, 12 * (design.frame_end - design.frame_start) + 1)
    joints = design.joints(t)
    for side in SIDES:
        flexion = np.degrees(joints["flexion"][side])
        if flexion.min() < 0.5:
            problems.append(f"{side} knee straight or backwards ({flexion.min():.1f} deg)")
        flat = np.zeros(t.shape, bool)
        for step in design.steps_all[side]:
            flat |= (t >= step.plant) & (t <= step.heel_off)
        if flexion[flat].max() > STANCE_KNEE_MAX:
            problems.append(f"{side} stance knee bent {flexion[flat].max():.0f} deg, more than slightly")
        points = np.concatenate([footprint_world(design, joints, side),
                                 np.stack([joints[side]["ankle"], joints[side]["ball"]], 1)], 1)
        if points[..., 2].min() < -1e-6:
            problems.append(f"{side} foot {-points[..., 2].min() * 1000:.1f} mm below the floor")
    if abs(np.degrees(max(joints["flexion"]["L"].max(), joints["flexion"]["R"].max()) - g.swing_knee)) > 0.5:
        problems.append("the swing knee misses its peak")
    return problems


def design_walk(proportions: Proportions, gait: Gait, frame_start: int, frame_end: int) -> WalkDesign:
    """The walk over frames ``frame_start .. frame_end``.

    The left foot strikes at ``gait.first_strike + k * period``, the right half a period
    later; the heels land ``step_length`` apart, the left's at s = 2 k step_length. The pelvis
    moves at the gait's constant speed and is above each stance ankle at its mid-stance.
    """
    p, g = proportions, gait
    design = WalkDesign(p, g, int(frame_start), int(frame_end))
    half = g.period // 2
    k0 = math.floor((frame_start - g.first_strike) / g.period) - 1
    k1 = math.ceil((frame_end - g.first_strike) / g.period) + 1
    for side, offset in (("L", 0), ("R", half)):
        design.steps_all[side] = [
            _Step(side, strike, strike + g.strike_to_plant, strike + g.strike_to_roll,
                  strike + g.strike_to_lift, (2 * k + (1 if side == "R" else 0)) * g.step_length)
            for k in range(k0, k1 + 1)
            for strike in (g.first_strike + offset + k * g.period,)
        ]
    design._s_origin = _mid_stance(g) - p.heel_back / g.per_frame
    _fit_pelvis(design)
    return design


def _mid_stance(gait: Gait) -> float:
    """The left's first mid-stance: the middle of its single support, from the other foot's
    toe-off to its strike (the hip joint is over the ankle then, and the pelvis highest)."""
    return gait.first_strike + gait.mid_stance


def _fit_pelvis(design: WalkDesign) -> None:
    """The hip joints' height: ``height + bob * cos(...)``, highest at each mid-stance, at the highest ``height`` that keeps every strike and flat knee flexed
    at least ``gait.stance_knee`` and turns no rolling foot further than ``gait.lift_pitch``
    (a bisection: both only grow with the height)."""
    p, g = design.proportions, design.gait
    steps = [step for side_steps in design.steps_all.values() for step in side_steps]
    window = design.steps_all["L"][2]
    t = np.linspace(window.strike, window.strike + g.period, 20 * g.period + 1)
    reach = design._reach(g.stance_knee)
    arm = np.array([-p.ball_ahead, p.ankle_height - p.ball_height])

    def fits(height):
        design._pelvis = (_mid_stance(g), g.period / 2, height, np.array([[g.bob, 0.0]]))
        hip = design._hip(t)
        for step in steps:
            flat = (t >= step.strike) & (t <= step.heel_off)
            if flat.any() and np.any(np.linalg.norm(design._flat(step, t[flat])[0] - hip[flat], axis=-1) > reach):
                return False
        design._roll_knee = {
            step: tuple(np.asarray(v).item() for v in _rate(lambda x, st=step: design._leg_angles(
                design._hip(x), design._flat(st, x)[0])[1], float(step.heel_off)))
            for step in steps if window.strike - g.period <= step.heel_off <= t[-1]
        }
        for step in design._roll_knee:
            rolling = (t > step.heel_off) & (t <= step.toe_off)
            if rolling.any():
                furthest = design._ball_joint(step) + _rotate(arm, -g.lift_pitch)
                if np.any(np.linalg.norm(furthest - hip[rolling], axis=-1)
                          > design._reach(design._roll_flexion(step, t[rolling]))):
                    return False
        return True

    low, high = p.ankle_height + 0.7 * p.leg, p.ankle_height + p.leg  # from a crouch up
    if not fits(low):
        raise ValueError("no pelvis height lets the legs reach: the gait does not fit the rig")
    for _ in range(50):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if fits(middle) else (low, middle)
    fits(low)
    design._roll_knee = {
        step: tuple(np.asarray(v).item() for v in _rate(lambda x, st=step: design._leg_angles(
            design._hip(x), design._flat(st, x)[0])[1], float(step.heel_off)))
        for step in steps
    }
