"""Real characters: CMU motion capture (BVH), the glTF CesiumMan, the Rigify metarig and a
generated Rigify rig.

Their legs are found with no manual mapping, and baked onto stairs laid under each
character's path the planted soles sit on the treads, swings clear the step edges and plants
stay put. The steps are annotated by hand below, read off each clip's own foot heights and
speeds; the numbers in the comments are world-space metres after import.

Measured with Blender's own evaluation of the baked keys and scene ray casts, against the
sole Footfall uses (heel, ball, toe tip: ``rig.rig_rest``) and, for CesiumMan, against its
deformed mesh as well.
"""

from dataclasses import dataclass

import addon_utils
import numpy as np
import pytest
from mathutils import Matrix, Quaternion

from harness import ROOT, blender_env, bpy, file_state, ground_height, world_matrices

blender_env.load_sample_scenes()
from sample_scenes import bakes, metarig  # noqa: E402

DATA = ROOT / "tests" / "data" / "mocap"
BVH_SCALE = 0.056444  # one BVH unit (1/0.45 inch) in metres
RISE = 0.16  # the stairs sample's rise

# What the bake must hold (issue 5): a sole known from a mesh or a modelled foot, and a BVH
# skeleton's, whose sole is only known to about a centimetre.
EXACT_SOLE = {"planted": 0.005, "swing": 0.005, "slide": 0.001}
BVH_SOLE = {"planted": 0.015, "swing": 0.010, "slide": 0.010}
# Heel and ball are fixed to the foot bone, which the bake holds still on every planted frame
# of every character; the toe tip follows the toe bone, which keeps the clip's own flex.
FOOT_SLIDE = 0.001


# --- Scene set-up ----------------------------------------------------------------------------

@pytest.fixture(scope="module", autouse=True)
def importers(footfall):
    """The bundled BVH and glTF importers, enabled for this module and disabled again after."""
    enabled = []
    for name in ("io_anim_bvh", "io_scene_gltf2"):
        if not addon_utils.check(name)[1]:
            addon_utils.enable(name, default_set=True)
            enabled.append(name)
    yield
    for name in reversed(enabled):
        addon_utils.disable(name, default_set=True)


def _append(path, name):
    """A fresh file holding object ``name`` appended from ``path``; returns the object."""
    _new_file()
    return metarig.append_rig(path, name)


def _new_file():
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


def _import_bvh(name):
    """A CMU clip in metres at its own 120 fps (Y-up turned Z-up by the importer)."""
    _new_file()
    bpy.ops.import_anim.bvh(
        filepath=str(DATA / name), global_scale=BVH_SCALE, update_scene_fps=True
    )
    return bpy.context.active_object


def _import_cesium_man():
    return bakes.import_cesium_man(DATA / "CesiumMan.glb")


def _stairs(path_x, risers, rise=RISE, half_width=0.7):
    """Stairs climbing towards -Y under a path at ``x = path_x``: a riser at each world y in
    ``risers`` (in walking order), the floor at z = 0 before the first."""
    heights = [rise * k for k in range(len(risers) + 1)]
    profile = [(risers[0] + 1.5, 0.0)]
    for y, below, above in zip(risers, heights, heights[1:]):
        profile += [(y, below), (y, above)]
    profile.append((risers[-1] - 1.5, heights[-1]))
    vertices = [(path_x + side, y, z) for y, z in profile for side in (-half_width, half_width)]
    faces = [(2 * i, 2 * i + 1, 2 * i + 3, 2 * i + 2) for i in range(len(profile) - 1)]
    mesh = bpy.data.meshes.new("Stairs")
    mesh.from_pydata(vertices, [], faces)
    mesh.update()
    collection = bpy.data.collections.new("Terrain")
    bpy.context.scene.collection.children.link(collection)
    collection.objects.link(bpy.data.objects.new("Stairs", mesh))
    return collection


def _bake(footfall, obj, steps, frames, terrain):
    action = obj.animation_data.action
    footfall.addon.step_storage.write_steps(action, footfall.addon.core.steps.from_pairs(steps))
    obj.footfall.terrain = terrain
    bpy.context.view_layer.objects.active = obj
    result = bpy.ops.footfall.bake(frame_start=int(frames[0]), frame_end=int(frames[-1]))
    assert result == {'FINISHED'}


# --- Measuring --------------------------------------------------------------------------------

def _soles(footfall, obj, frames):
    """World sole points ``{foot: (N, 5, 3)}``: heel, ball, toe tip and the midpoints
    between them, as Blender evaluates the current action."""
    rig = footfall.addon.rig
    rest = rig.rig_rest(obj, rig.find_legs(obj.data), obj.footfall.sole_height)
    bones = sorted({point.bone for leg in rest.legs for point in leg.sole})
    matrices = world_matrices(obj, bones, frames)
    out = {}
    for leg in rest.legs:
        sole = np.stack([(matrices[p.bone] @ p.local)[:, :3] for p in leg.sole], axis=1)
        out[leg.foot] = np.concatenate([sole, 0.5 * (sole[:, 1:] + sole[:, :-1])], axis=1)
    return out


def _measure(footfall, obj, frames, steps, terrain):
    """Per foot, in metres: the worst planted sole height above the terrain (absolute), the
    deepest swing penetration, and the largest horizontal motion per frame on planted frames
    of the whole sole and of the foot bone's part of it (heel, ball and their midpoint)."""
    objects = set(terrain.all_objects)
    out = {}
    for foot, sole in _soles(footfall, obj, frames).items():
        clearance = np.nanmin(sole[..., 2] - ground_height(sole, objects), axis=1)
        planted = np.zeros(len(frames), dtype=bool)
        slide, foot_slide = [0.0], [0.0]
        for plant, lift in steps[foot]:
            frames_of_step = np.flatnonzero((frames >= plant) & (frames < lift))
            planted[frames_of_step] = True
            motion = np.linalg.norm(np.diff(sole[frames_of_step, :, :2], axis=0), axis=2)
            slide.append(motion.max(initial=0.0))
            foot_slide.append(motion[:, [0, 1, 3]].max(initial=0.0))
        out[foot] = {
            "planted": float(np.abs(clearance[planted]).max()),
            "swing": float(max(0.0, -clearance[~planted].min())),
            "slide": float(max(slide)),
            "foot_slide": float(max(foot_slide)),
        }
    return out


def _check(name, fk, baked, tolerance):
    """Assert the bake's numbers; print them (``pytest -s``) so they can be quoted."""
    for foot, numbers in baked.items():
        print(
            f"{name} {foot}: planted {numbers['planted'] * 1000:.1f} mm (FK "
            f"{fk[foot]['planted'] * 1000:.0f} mm), swing penetration "
            f"{numbers['swing'] * 1000:.1f} mm, slide {numbers['slide'] * 1000:.2f} mm/frame "
            f"(foot {numbers['foot_slide'] * 1000:.2f})"
        )
    # The clip did not fit the stairs before: the bake had work to do.
    assert max(numbers["planted"] for numbers in fk.values()) > 0.05
    for foot, numbers in baked.items():
        assert numbers["planted"] <= tolerance["planted"], (name, foot, numbers)
        assert numbers["swing"] <= tolerance["swing"], (name, foot, numbers)
        assert numbers["slide"] <= tolerance["slide"], (name, foot, numbers)
        assert numbers["foot_slide"] <= FOOT_SLIDE, (name, foot, numbers)


# --- Leg discovery ------------------------------------------------------------------------------

CMU_LEGS = [
    ("L", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
    ("R", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"),
]


def _legs(footfall, obj):
    legs = footfall.addon.rig.find_legs(obj.data)
    assert not any(leg.guessed for leg in legs)
    found = [(leg.side, leg.thigh, leg.shin, leg.foot, leg.toe) for leg in legs]
    return found, footfall.addon.rig.pelvis_of(obj.data, legs)


@pytest.mark.parametrize("clip", ["cmu_mb_02_01_walk.bvh", "cmu_mb_02_03_run_jog.bvh",
                                  "cmu_mb_03_01_walk_uneven_terrain.bvh"])
def test_bvh_legs_found(footfall, clip):
    obj = _import_bvh(clip)
    # The hip joints (LHipJoint) sit between the hips and the thighs: the pelvis is above them.
    assert _legs(footfall, obj) == (CMU_LEGS, "Hips")


def test_cesium_man_legs_found(footfall):
    obj = _import_cesium_man()
    # Numbered joints only; the fourth bone of the chain is _5 (there is no _4).
    assert _legs(footfall, obj) == (
        [("L", "leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3", "leg_joint_L_5"),
         ("R", "leg_joint_R_1", "leg_joint_R_2", "leg_joint_R_3", "leg_joint_R_5")],
        "Skeleton_torso_joint_1",
    )


def test_rigify_metarig_legs_found(footfall, rigify_file):
    obj = _append(rigify_file, "HumanMetarig")
    # heel.02 is a child of the foot beside the toe: a helper, not the toe.
    assert _legs(footfall, obj) == (
        [("L", "thigh.L", "shin.L", "foot.L", "toe.L"),
         ("R", "thigh.R", "shin.R", "foot.R", "toe.R")],
        "spine",
    )


def test_generated_rigify_rig_is_baked_through_its_controls(footfall, rigify_file):
    """A generated control rig's leg bones follow its IK/FK controls through constraints: the
    legs found are its ORG chains (the bake keys the controls, tests/blender/test_rigify_bake.py);
    the armature data alone, without the object, cannot say so and is refused."""
    obj = _append(rigify_file, "GeneratedRig")
    assert obj.data.get("rig_id") is not None
    rig = footfall.addon.rig
    with pytest.raises(footfall.addon.core.errors.RigError, match="generated Rigify control rig"):
        rig.find_legs(obj.data)
    assert [leg.foot for leg in rig.find_legs(obj.data, obj)] == ["ORG-foot.L", "ORG-foot.R"]
    obj.pose.bones["torso"].keyframe_insert("location", frame=1)
    obj.pose.bones["torso"].keyframe_insert("location", frame=10)
    obj.footfall.terrain = _stairs(0.0, [-0.5])
    bpy.context.view_layer.objects.active = obj
    before = file_state()
    with pytest.raises(RuntimeError, match="has no steps"):
        bpy.ops.footfall.bake(frame_start=1, frame_end=10)
    assert file_state() == before


# --- BVH motion capture ------------------------------------------------------------------------

@dataclass(frozen=True)
class BvhClip:
    file: str
    frames: tuple[int, int]  # baked, inclusive
    path_x: float  # the walk's line (world x)
    steps: dict  # foot bone -> [(plant, lift)]
    risers: tuple  # world y, walking order (towards -Y)
    walk_speed: float | None = None  # the Walk Speed setting, where not the default


BVH_CLIPS = {
    # 1.18 m/s. LeftFoot: ankle at 0.053-0.062 from frame 13 (foot under 0.3 m/s), up 12 mm
    # by 67 (heel-off); again 0.080-0.085 from 149, up by 200. RightFoot: 0.070-0.075 from
    # 81, up by 136; 0.091-0.095 from 214, up by 267. Plants (ankle y, toe tip y): L 1.33 /
    # 1.15, R 0.68 / 0.50, L 0.03 / -0.15, R -0.63 / -0.81.
    "walk": BvhClip(
        "cmu_mb_02_01_walk.bvh", (60, 230), 0.57,
        {"LeftFoot": [(13, 67), (149, 200)], "RightFoot": [(81, 136), (214, 267)]},
        (0.90, 0.255, -0.40),
    ),
    # 2.6 m/s: short stances. RightFoot: ankle 0.054-0.058 at frames 17-29, rising from 30;
    # 0.084-0.092 at 108-120. LeftFoot: 0.066-0.072 at 62-73 (74: 0.085); 0.097-0.105 at
    # 153-165. Plants (ankle y, toe tip y): R 1.64 / 1.46, L 0.70 / 0.52, R -0.38 / -0.56,
    # L -1.43 / -1.61. Baked with Walk Speed 3.5 m/s, well above the jog's speed: the IK
    # weight eases towards the Run IK Weight from Walk Speed, on purpose (the speed rule).
    "run": BvhClip(
        "cmu_mb_02_03_run_jog.bvh", (10, 170), 0.50,
        {"LeftFoot": [(62, 74), (153, 166)], "RightFoot": [(17, 30), (108, 121)]},
        (1.08, 0.07, -0.90), walk_speed=3.5,
    ),
    # A careful walk down off a box, 0.57 m/s, its own floor uneven: LeftFoot stands at
    # ankle 0.48 (frames 2-74, rising from 75), then 0.20 (184-223); RightFoot at 0.42
    # (88-121, rising from 122; then held in the air, ankle 0.52 at 178-190, not a plant),
    # then 0.32 (253-319). Plants (ankle y, toe tip y): L 0.42 / 0.25, R -0.08 / -0.24,
    # L -0.50 / -0.66, R -0.94 / -1.10.
    "uneven": BvhClip(
        "cmu_mb_03_01_walk_uneven_terrain.bvh", (60, 300), 0.87,
        {"LeftFoot": [(2, 75), (184, 224)], "RightFoot": [(88, 122), (253, 320)]},
        (0.08, -0.37, -0.80),
    ),
}


@pytest.mark.parametrize("name", sorted(BVH_CLIPS))
def test_bvh_clip_bakes_onto_stairs(footfall, name):
    clip = BVH_CLIPS[name]
    obj = _import_bvh(clip.file)
    assert bpy.context.scene.render.fps == 120
    if clip.walk_speed is not None:
        obj.footfall.walk_speed = clip.walk_speed
        obj.footfall.run_speed = clip.walk_speed + 2.0
    terrain = _stairs(clip.path_x, clip.risers)
    frames = np.arange(clip.frames[0], clip.frames[1] + 1)
    fk = _measure(footfall, obj, frames, clip.steps, terrain)
    _bake(footfall, obj, clip.steps, frames, terrain)
    _check(name, fk, _measure(footfall, obj, frames, clip.steps, terrain), BVH_SOLE)


def test_bvh_sole_is_the_toe_end(footfall):
    """Without a mesh, a BVH skeleton stands on its toe end site (the toe bone's tail): the
    sole plane is horizontal through it, and the heel is the ankle above that plane (the
    footprint's middle; its sides are a fraction of its length to either side)."""
    obj = _import_bvh("cmu_mb_02_01_walk.bvh")
    rig = footfall.addon.rig
    rest = rig.rig_rest(obj, rig.find_legs(obj.data), 0.0)
    for leg in rest.legs:
        bones = obj.data.bones
        points = [(np.array(bones[p.bone].matrix_local) @ p.local)[:3] for p in leg.sole]
        tip = np.array(bones[leg.toe].tail_local)
        np.testing.assert_allclose(points[7], tip, atol=1e-6)  # the toe tip row's middle
        np.testing.assert_allclose([p[2] for p in points], tip[2], atol=1e-6)
        ankle = np.array(bones[leg.foot].head_local)
        np.testing.assert_allclose(points[1][:2], ankle[:2], atol=1e-6)  # the heel row's


# --- CesiumMan: a skinned glTF character walking in place ------------------------------------

# The clip played twice and the object walking forward (sample_scenes/bakes.py). Its stance
# foot moves back (+Y) relative to the body at 0.015-0.04 m/frame, 0.03 on average over the
# plants: the object is moved forward (-Y) at that speed, so the feet plant. The steps:
# leg_joint_L_3 (ankle) at 0.082-0.087 with the ball joint at 0.022-0.027 (flat, the rest pose
# has 0.086 / 0.021) on frames 22-24, rolling down to 0.070 / 0.005 by 27, lifting from 29
# (0.085 / 0.020). leg_joint_R_3: lands on 46 (0.076 / 0.017), its toes still settling (the toe
# tip moves 2 mm from 46 to 47), flat to 51 (0.069 / 0.004), lifting from 52.
CESIUM_STEPS, CESIUM_FRAMES = bakes.CESIUM_STEPS, bakes.CESIUM_FRAMES
# Ankle y at the plants (with the object's motion): L -0.82, R -1.54, L -2.26; the mesh's
# heel is 0.075 m behind the ankle and its toe tip 0.18 m ahead: risers midway between.
CESIUM_RISERS = (-1.23, -1.95)


@pytest.fixture
def cesium_man(footfall):
    return bakes.cesium_man(footfall, DATA / "CesiumMan.glb")


def _foot_vertices(mesh_obj, bones):
    groups = {g.index for g in mesh_obj.vertex_groups if g.name in bones}
    return [
        v.index for v in mesh_obj.data.vertices
        if any(g.group in groups and g.weight >= 0.5 for g in v.groups)
    ]


def _mesh_clearance(mesh_obj, vertices, frames, terrain):
    """Lowest deformed vertex of ``vertices`` above the terrain under it, per frame (N,)."""
    scene, objects = bpy.context.scene, set(terrain.all_objects)
    out = np.empty(len(frames))
    for index, frame in enumerate(frames):
        scene.frame_set(int(frame))
        evaluated = mesh_obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        evaluated.to_mesh_clear()
        matrix = np.array(evaluated.matrix_world)
        points = co.reshape(-1, 3)[vertices] @ matrix[:3, :3].T + matrix[:3, 3]
        out[index] = np.nanmin(points[:, 2] - ground_height(points, objects))
    return out


def test_cesium_man_walking_in_place_bakes_onto_stairs(footfall, cesium_man):
    obj = cesium_man
    terrain = _stairs(0.0, CESIUM_RISERS)
    frames = np.arange(CESIUM_FRAMES[0], CESIUM_FRAMES[1] + 1)
    fk = _measure(footfall, obj, frames, CESIUM_STEPS, terrain)
    _bake(footfall, obj, CESIUM_STEPS, frames, terrain)
    _check("CesiumMan", fk, _measure(footfall, obj, frames, CESIUM_STEPS, terrain), EXACT_SOLE)
    # The skin itself: the lowest vertex of each planted foot is on the tread.
    mesh_obj = bpy.data.objects["Cesium_Man"]
    for side in "LR":
        foot = f"leg_joint_{side}_3"
        planted = [f for plant, lift in CESIUM_STEPS[foot] for f in range(plant, lift)]
        vertices = _foot_vertices(mesh_obj, {foot, f"leg_joint_{side}_5"})
        clearance = _mesh_clearance(mesh_obj, vertices, planted, terrain)
        print(f"CesiumMan {foot}: mesh sole {clearance.min() * 1000:.1f} to "
              f"{clearance.max() * 1000:.1f} mm above the tread while planted")
        assert np.abs(clearance).max() <= EXACT_SOLE["planted"], (foot, clearance)


def test_cesium_man_sole_from_its_mesh(footfall):
    """The glTF armature stands on its -Y axis under an object turned upright: the sole is
    the world-horizontal plane under the mesh's foot, from the heel's back to the toes' tip;
    the Sole Height setting moves the plane and keeps the mesh's heel and toe tip."""
    obj = _import_cesium_man()
    rig = footfall.addon.rig
    legs = rig.find_legs(obj.data)
    world = np.array(obj.matrix_world)
    mesh_obj = bpy.data.objects["Cesium_Man"]
    co = np.array([v.co for v in mesh_obj.data.vertices])
    matrix = np.array(mesh_obj.matrix_world)
    mesh_world = co @ matrix[:3, :3].T + matrix[:3, 3]

    def sole_world(sole_height):
        rest = rig.rig_rest(obj, legs, sole_height)
        rest_matrix = {b.name: world @ np.array(b.matrix_local) for b in obj.data.bones}
        return {
            leg.foot: np.array([(rest_matrix[p.bone] @ p.local)[:3] for p in leg.sole])
            for leg in rest.legs
        }

    for foot, points in sole_world(0.0).items():
        side = foot[10]
        skin = mesh_world[_foot_vertices(mesh_obj, {foot, f"leg_joint_{side}_5"})]
        below = skin[skin[:, 2] < (world @ np.array(obj.data.bones[foot].matrix_local))[2, 3]]
        # Flat, on the skin's lowest vertex.
        np.testing.assert_allclose(points[:, 2], skin[:, 2].min(), atol=1e-4)
        heel, ball, tip = points[1], points[4], points[7]  # the middle of each row
        assert heel[1] == pytest.approx(skin[:, 1].max(), abs=0.01)  # heel: rearmost (+Y)
        assert tip[1] == pytest.approx(skin[:, 1].min(), abs=0.01)  # toe tip: frontmost
        assert tip[1] < ball[1] < heel[1]
        # The outline's sides are the skin's own: each is a vertex below the ankle, seen from
        # above, and the footprint is as wide as the foot there (CesiumMan's: 7-9 cm).
        for corner in points[[0, 2, 3, 5, 6, 8]]:
            assert np.linalg.norm(below[:, :2] - corner[:2], axis=1).min() < 1e-4
        width = np.linalg.norm(points[[2, 5, 8]] - points[[0, 3, 6]], axis=1)
        assert np.all((width > 0.05) & (width < 0.12)), width
    ankle_height = (world @ np.array(obj.data.bones["leg_joint_L_3"].matrix_local))[2, 3]
    raised = sole_world(0.05)
    np.testing.assert_allclose(raised["leg_joint_L_3"][:, 2], ankle_height - 0.05, atol=1e-6)
    np.testing.assert_allclose(
        raised["leg_joint_L_3"][:, :2], sole_world(0.0)["leg_joint_L_3"][:, :2], atol=1e-6
    )


# --- The Rigify human metarig ---------------------------------------------------------------------

WALK_CYCLE, WALK_STEP, STANCE, SWING_LIFT, HIP_HEIGHT = 24, 0.05, 13, 0.10, 0.94
FIRST_PLANT = {"L": -5, "R": 7}
# The walk below: each foot flat and still for 13 frames from each plant, 24 frames apart.
METARIG_STEPS = {"foot.L": [(19, 32), (43, 56)], "foot.R": [(7, 20), (31, 44), (55, 68)]}
METARIG_FRAMES = (5, 65)


def _signed_angle(a, b):
    """Angle about +X from ``a`` to ``b``, both in the y-z plane."""
    return np.arctan2(a[1] * b[2] - a[2] * b[1], a[1] * b[1] + a[2] * b[2])


def _plant_y(plant):
    """Ankle y of a plant: the hips pass over it 6 frames in (mid-stance)."""
    return -WALK_STEP * (plant + 6)


def key_leg_walk(obj, frames, name, hip_y):
    """Key a flat-ground walk on the legs the way an animator would: thigh, shin and foot
    rotations (bones ``name.format(part=..., side=...)``), the legs in their sagittal planes,
    solved by two-bone IK for ankles that stand still 13 frames a step and swing flat over 11.
    ``hip_y(hip_rest_head)`` is the hip joint's offset along Y from the body's path."""
    bones = obj.data.bones
    for frame in frames:
        hips_y = -WALK_STEP * (frame - 1)
        for side in "LR":
            thigh_name, shin_name, foot_name = (name.format(part=p, side=side) for p in ("thigh", "shin", "foot"))
            hip, knee, ankle = (np.array(bones[n].head_local) for n in (thigh_name, shin_name, foot_name))
            thigh, shin = np.linalg.norm(knee - hip), np.linalg.norm(ankle - knee)
            hip_now = np.array([hip[0], hips_y + hip_y(hip), HIP_HEIGHT])
            plant = FIRST_PLANT[side] + WALK_CYCLE * ((frame - FIRST_PLANT[side]) // WALK_CYCLE)
            t = frame - plant
            if t < STANCE:
                ankle_now = np.array([hip[0], _plant_y(plant), ankle[2]])
            else:
                u = (t - STANCE) / (WALK_CYCLE - STANCE)
                ankle_now = np.array([
                    hip[0],
                    _plant_y(plant) - WALK_STEP * WALK_CYCLE * u * u * (3 - 2 * u),
                    ankle[2] + SWING_LIFT * np.sin(np.pi * u) ** 2,
                ])
            reach = np.linalg.norm(ankle_now - hip_now)
            assert reach < 0.97 * (thigh + shin)
            along = (ankle_now - hip_now) / reach
            ahead = np.array([0.0, -1.0, 0.0]) - np.dot([0.0, -1.0, 0.0], along) * along
            ahead /= np.linalg.norm(ahead)
            a = (thigh * thigh - shin * shin + reach * reach) / (2 * reach)
            knee_now = hip_now + a * along + np.sqrt(thigh * thigh - a * a) * ahead
            thigh_turn = _signed_angle(knee - hip, knee_now - hip_now)
            shin_turn = _signed_angle(ankle - knee, ankle_now - knee_now)
            # Each bone turns about world X; its key is that turn less its parent's, about the
            # same axis in the bone's own rest frame. The foot stays level.
            turns = {thigh_name: thigh_turn, shin_name: shin_turn - thigh_turn, foot_name: -shin_turn}
            for bone_name, turn in turns.items():
                pose_bone = obj.pose.bones[bone_name]
                axis = np.array(bones[bone_name].matrix_local)[:3, :3].T @ [1.0, 0.0, 0.0]
                pose_bone.rotation_mode = 'QUATERNION'
                pose_bone.rotation_quaternion = Quaternion(axis, turn)
                pose_bone.keyframe_insert("rotation_quaternion", frame=int(frame))


def _key_metarig_walk(obj, frames):
    """The legs keyed by :func:`key_leg_walk`, and the spine (the metarig's hips) location."""
    bones = obj.data.bones
    spine_head = np.array(bones["spine"].head_local)
    hip_offset = np.array(bones["thigh.L"].head_local) - spine_head
    key_leg_walk(obj, frames, "{part}.{side}", lambda hip: hip_offset[1])
    for frame in frames:
        spine = obj.pose.bones["spine"]
        head = np.array([0.0, -WALK_STEP * (frame - 1), HIP_HEIGHT - hip_offset[2]])
        spine.location = np.array(bones["spine"].matrix_local)[:3, :3].T @ (head - spine_head)
        spine.keyframe_insert("location", frame=int(frame))


def test_rigify_metarig_bakes_onto_stairs(footfall, rigify_file):
    obj = _append(rigify_file, "HumanMetarig")
    _key_metarig_walk(obj, np.arange(1, 74))
    frames = np.arange(METARIG_FRAMES[0], METARIG_FRAMES[1] + 1)
    # The walk is a clean one: planted soles flat on z = 0 and still.
    flat = _soles(footfall, obj, frames)
    for foot, sole in flat.items():
        planted = np.any([(frames >= p) & (frames < l) for p, l in METARIG_STEPS[foot]], axis=0)
        assert np.abs(sole[planted, :, 2]).max() < 1e-4, foot
    # Heel 0.03 m behind the ankle (heel.02), toe tip 0.177 ahead: risers between footprints.
    plants = sorted(_plant_y(plant) for steps in METARIG_STEPS.values() for plant, _ in steps)[::-1]
    risers = [0.5 * ((a - 0.177) + (b + 0.03)) for a, b in zip(plants, plants[1:])]
    terrain = _stairs(0.0, risers, half_width=0.5)
    fk = _measure(footfall, obj, frames, METARIG_STEPS, terrain)
    _bake(footfall, obj, METARIG_STEPS, frames, terrain)
    _check("metarig", fk, _measure(footfall, obj, frames, METARIG_STEPS, terrain), EXACT_SOLE)


# --- Axes: a Y-up armature turned upright by its object -------------------------------------------

def _walker_world(footfall, walk_scene_module, turn=None):
    """The stairs sample baked; world joints and soles ``(N, P, 3)``. With ``turn``, the
    armature's bones are laid out Y-up (as glTF's are) inside an object turned by ``turn``
    that stands them upright again: the same character in world space."""
    _new_file()
    scene = walk_scene_module.build_walk_scene("stairs", cycles=2, flat_steps=1)
    obj = scene.armature
    if turn is not None:
        bpy.context.view_layer.objects.active = obj
        rest = {b.name: np.array(b.matrix_local) for b in obj.data.bones}
        bpy.ops.object.mode_set(mode='EDIT')
        # Every bone's absolute placement, set from the originals (EditBone.transform would
        # move a connected child's head twice: once with its parent's tail).
        placed = {b.name: (turn.inverted() @ b.matrix, b.length) for b in obj.data.edit_bones}
        for bone in obj.data.edit_bones:
            bone.matrix, bone.length = placed[bone.name]
        bpy.ops.object.mode_set(mode='OBJECT')
        for bone in obj.data.bones:
            np.testing.assert_allclose(
                np.array(bone.matrix_local), np.array(turn.inverted()) @ rest[bone.name], atol=1e-5
            )
        obj.matrix_world = turn @ obj.matrix_world
    steps = {foot: [tuple(s) for s in foot_steps] for foot, foot_steps in scene.steps.items()}
    frames = np.arange(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1)
    _bake(footfall, obj, steps, frames, scene.terrain)
    bones = [b.name for b in obj.data.bones]
    joints = world_matrices(obj, bones, frames)
    soles = _soles(footfall, obj, frames)
    positions = np.stack([joints[b][:, :3, 3] for b in bones], axis=1)
    return np.concatenate([positions, *soles.values()], axis=1)


def test_y_up_armature_turned_upright_bakes_like_a_z_up_one(footfall, walk_scene_module):
    """The sole's floor is horizontal in world space, not in the armature's: a glTF-style
    armature (bones along its Y axis, object turned 90 degrees about X) bakes like the
    same character laid out Z-up, within 1 mm."""
    baseline = _walker_world(footfall, walk_scene_module)
    turned = _walker_world(footfall, walk_scene_module, Matrix.Rotation(np.radians(90.0), 4, "X"))
    assert np.abs(turned - baseline).max() <= 0.001, np.abs(turned - baseline).max()
