"""Footfall's data in the .blend: settings per armature (``Object.footfall``) and step
annotations per action (``Action.footfall``), so steps travel with the animation."""

from __future__ import annotations

import dataclasses
import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .core import ccd
from .core.reduction import PLANTED_TOLERANCE
from .core.clip import BakeSettings


class FOOTFALL_PG_step(bpy.types.PropertyGroup):
    """One contact of one foot: frames strike <= f < lift, flat from plant until roll."""

    foot: StringProperty(name="Foot", description="Foot bone this step belongs to")
    plant: IntProperty(name="Plant", description="First frame the foot stands flat and still on the ground")
    lift: IntProperty(name="Lift", description="First frame the toes are off the ground (toe-off)")
    has_strike: BoolProperty(
        name="Has Strike", description="The step marks its heel strike (otherwise it belongs to the swing)"
    )
    strike: IntProperty(
        name="Strike", description="First frame the heel touches down: until the plant the foot "
        "turns down about the heel"
    )
    has_roll: BoolProperty(
        name="Has Roll", description="The step marks its heel-off (otherwise the foot is flat until the lift)"
    )
    roll: IntProperty(
        name="Roll", description="First frame the heel rises: until the lift the foot turns about the ball"
    )
    suggested: BoolProperty(
        name="Suggested",
        description="Found by Detect Steps and not yet accepted: the bake refuses it until "
        "you accept it",
    )
    # Each foot's list in the Steps panel keeps its own selection, and a list's selection
    # must be an integer property of some item: the foot's first stored step holds it.
    selected: IntProperty(
        name="Selected Step",
        description="On the first step of each foot: the index of the step selected in that "
        "foot's list",
        default=-1, options={'HIDDEN'},
    )


def _custom_start_changed(settings, _context):
    # The custom frames stay in order as the scene's do: one moved past the other takes it along.
    if settings.custom_end < settings.custom_start:
        settings.custom_end = settings.custom_start


def _custom_end_changed(settings, _context):
    if settings.custom_start > settings.custom_end:
        settings.custom_start = settings.custom_end


def _bake_frames_changed(settings, _context):
    """Custom chosen for the first time starts from the action's own frames, not 0 to 0."""
    from .subject import action_range

    unset = not (settings.is_property_set("custom_start") or settings.is_property_set("custom_end"))
    if settings.bake_frames == 'CUSTOM' and unset:
        settings.custom_start, settings.custom_end = action_range(settings.id_data)


class FOOTFALL_PG_action(bpy.types.PropertyGroup):
    steps: CollectionProperty(type=FOOTFALL_PG_step, name="Steps")
    bake_frames: EnumProperty(
        name="Frames",
        description="The frames a bake covers (also step detection, the trajectories and "
        "footfall report), unless the bake is given its own",
        items=(
            ('ACTION', "Action", "The action's own frame range: its manual range where set "
             "(Action properties), else its first to last key"),
            ('SCENE', "Scene", "The scene's frame range (Start and End in the Timeline)"),
            ('CUSTOM', "Custom", "The Start and End set here"),
        ),
        default='ACTION', update=_bake_frames_changed,
    )
    custom_start: IntProperty(
        name="Start", description="First frame to bake (Frames: Custom)", update=_custom_start_changed
    )
    custom_end: IntProperty(
        name="End", description="Last frame to bake (Frames: Custom)", update=_custom_end_changed
    )
    baked: BoolProperty(
        name="Baked", description="This action is a Footfall bake (its source is kept apart)"
    )
    source: PointerProperty(
        type=bpy.types.Action,
        name="Source",
        description="The action this one was baked from (set on Footfall's output actions)",
    )
    synced: StringProperty(
        name="Synced Markers",
        description="Steps and pose markers as last kept in step (internal: tells which of "
        "the two the animator changed since)",
        options={'HIDDEN'},
    )


class FOOTFALL_PG_leg(bpy.types.PropertyGroup):
    thigh: StringProperty(name="Thigh")
    shin: StringProperty(name="Shin")
    foot: StringProperty(name="Foot")
    toe: StringProperty(name="Toe", description="Optional")


def _overlay_toggled(settings, context):
    from . import overlay

    overlay.toggled(settings.id_data, context)


class FOOTFALL_PG_settings(bpy.types.PropertyGroup):
    terrain: PointerProperty(
        type=bpy.types.Collection,
        name="Terrain",
        description="Collection of the ground meshes the feet are placed on",
    )
    legs: CollectionProperty(
        type=FOOTFALL_PG_leg,
        name="Legs",
        description="Leg bones; found automatically from the bone names when empty",
    )
    sole_height: FloatProperty(
        name="Sole Height",
        description="Height of the ankle above the sole; 0 measures it from the rest pose",
        default=0.0, min=0.0, soft_max=0.3, unit='LENGTH',
    )
    sole_width: FloatProperty(
        name="Sole Width",
        description="Width of the footprint; 0 measures it from the character's mesh, or "
        "from a heel bone, or takes a third of the foot's length",
        default=0.0, min=0.0, soft_max=0.3, unit='LENGTH',
    )
    heel_length: FloatProperty(
        name="Heel Length",
        description="How far the heel reaches behind the ankle; 0 measures it from the "
        "character's mesh, or from a heel bone, or puts the heel under the ankle",
        default=0.0, min=0.0, soft_max=0.15, unit='LENGTH',
    )
    tilt_limit: FloatProperty(
        name="Tilt Limit",
        description="Largest angle a planted foot turns to follow the ground's slope",
        default=BakeSettings.tilt_limit, min=0.0, max=math.radians(80), subtype='ANGLE',
    )
    blend_time: FloatProperty(
        name="Blend Time",
        description="Seconds over which a foot eases onto and off its planted spot",
        default=BakeSettings.blend_time, min=0.0, soft_max=0.5, unit='TIME_ABSOLUTE',
    )
    body_smoothing: FloatProperty(
        name="Body Smoothing",
        description="Seconds over which the body's climb over the terrain is smoothed",
        default=BakeSettings.body_smoothing, min=0.0, soft_max=1.0, unit='TIME_ABSOLUTE',
    )
    pelvis_smoothing: FloatProperty(
        name="Pelvis Smoothing",
        description="Seconds over which the pelvis lowers ahead of a reach it needs",
        default=BakeSettings.pelvis_smoothing, min=0.0, soft_max=1.0, unit='TIME_ABSOLUTE',
    )
    max_extension: FloatProperty(
        name="Max Extension",
        description="Longest leg, as a fraction of thigh + shin, before the pelvis is lowered",
        default=BakeSettings.max_extension, min=0.5, max=1.0, subtype='FACTOR',
    )
    swing_clearance: FloatProperty(
        name="Swing Clearance",
        description="Clearance a swinging foot keeps over terrain it would otherwise touch "
        "(never more than the animation had over its own floor)",
        default=BakeSettings.swing_clearance, min=0.0, soft_max=0.1, unit='LENGTH',
    )
    walk_speed: FloatProperty(
        name="Walk Speed",
        description="Up to this speed (m/s) the legs use full IK",
        default=BakeSettings.walk_speed, min=0.0, soft_max=10.0, unit='VELOCITY',
    )
    run_speed: FloatProperty(
        name="Run Speed",
        description="From this speed (m/s) the legs use the Run IK Weight",
        default=BakeSettings.run_speed, min=0.0, soft_max=15.0, unit='VELOCITY',
    )
    run_ik_weight: FloatProperty(
        name="Run IK Weight",
        description="IK weight at Run Speed: fast legs hide small contact errors, FK keeps "
        "their snap. Where the terrain is farther than 5 mm from FK's foot, the leg takes more IK",
        default=BakeSettings.run_ik_weight, min=0.0, max=1.0, subtype='FACTOR',
    )
    hip_limit: FloatProperty(
        name="Hip Limit",
        description="Largest angle the IK may turn a thigh away from its animated direction",
        default=ccd.JointLimits.hip_max_deviation, min=0.0, max=math.pi, subtype='ANGLE',
    )
    knee_limit: FloatProperty(
        name="Knee Limit",
        description="Largest knee bend; knees never bend backwards",
        default=ccd.JointLimits.knee_max_bend, min=math.radians(30), max=math.pi, subtype='ANGLE',
    )
    trace_above: FloatProperty(
        name="Trace Above",
        description="How far above the foot the ground is looked for (the highest step up)",
        default=BakeSettings.trace_above, min=0.01, soft_max=3.0, unit='LENGTH',
    )
    trace_below: FloatProperty(
        name="Trace Below",
        description="How far below the foot the ground is looked for (the deepest step down)",
        default=BakeSettings.trace_below, min=0.01, soft_max=5.0, unit='LENGTH',
    )
    tolerance: FloatProperty(
        name="Tolerance",
        description="Distance from its target at which a leg counts as reached",
        default=ccd.CCDSettings.tolerance, min=1e-6, soft_max=0.01, unit='LENGTH', precision=5,
    )
    max_iterations: IntProperty(
        name="Iterations",
        description="Most CCD sweeps per frame for targets that are out of reach",
        default=ccd.CCDSettings.max_iterations, min=1, max=100,
    )
    key_tolerance: FloatProperty(
        name="Key Tolerance",
        description="How far the baked legs (every joint and sole point, in world space) may "
        "move from a bake keyed on every frame, so that each channel keeps only the keys it "
        f"needs; planted feet stay within {PLANTED_TOLERANCE * 1000:g} mm. 0 keys every frame",
        default=0.0, min=0.0, soft_max=0.01, unit='LENGTH', precision=5,
    )
    last_report: StringProperty(
        name="Last Report", description="Summary of the last bake of this armature"
    )
    trajectory_curves: PointerProperty(
        type=bpy.types.Collection,
        name="Trajectory Curves",
        description="The collection of this armature's trajectories written as curve objects",
    )
    show_overlay: BoolProperty(
        name="Trajectories",
        description="Draw each foot's FK path, its baked path, its plants and the predicted "
        "landing points in the 3D View",
        update=_overlay_toggled,
    )

    def bake_settings(self) -> BakeSettings:
        """These settings as the core's :class:`BakeSettings`: each of its fields this group
        has, by name (the rest keep the core's defaults), and the IK's."""
        values = {
            field.name: getattr(self, field.name)
            for field in dataclasses.fields(BakeSettings) if field.name in self.bl_rna.properties
        }
        values["run_speed"] = max(self.run_speed, self.walk_speed)
        values["ccd"] = ccd.CCDSettings(
            tolerance=self.tolerance,
            max_iterations=self.max_iterations,
            limits=ccd.JointLimits(knee_max_bend=self.knee_limit, hip_max_deviation=self.hip_limit),
        )
        return BakeSettings(**values)


# What the armature's settings group holds besides its settings: what the panels show and
# keep elsewhere (the terrain, the legs, the last report, the trajectory overlay).
_NOT_SETTINGS = frozenset({"terrain", "legs", "last_report", "trajectory_curves", "show_overlay"})
# The settings, in the order the Settings panel shows them: as declared above.
SETTINGS = tuple(name for name in FOOTFALL_PG_settings.__annotations__ if name not in _NOT_SETTINGS)


classes = (
    FOOTFALL_PG_step,
    FOOTFALL_PG_action,
    FOOTFALL_PG_leg,
    FOOTFALL_PG_settings,
)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Object.footfall = PointerProperty(type=FOOTFALL_PG_settings)
    bpy.types.Action.footfall = PointerProperty(type=FOOTFALL_PG_action)


def unregister():
    del bpy.types.Action.footfall
    del bpy.types.Object.footfall
    _unregister_classes()
