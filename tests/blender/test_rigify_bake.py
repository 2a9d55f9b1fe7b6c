"""A generated Rigify control rig baked onto its controls (issue 5, part 4).

The rig is generated from the basic human metarig in a Blender of its own (see
``test_real_characters``: Rigify enabled in the 4.2 wheel crashes the interpreter's exit). A
flat walk is keyed on its FK controls (the IK/FK switch at FK); Footfall samples and solves
the ORG chain over stairs, and :mod:`addon.rigify` turns the solution into keys on the IK
foot controls, the knee poles, the switches and the torso. The lead's wiring into the bake is
simulated here: the keys go into a copy of the action with ``keys.write_channel``.
"""

import json
import numpy as np

from harness import bpy, ground_height, world_matrices
from test_real_characters import HIP_HEIGHT, WALK_STEP, _append, _stairs, key_leg_walk

STEPS = {"ORG-foot.L": [(19, 32), (43, 56)], "ORG-foot.R": [(7, 20), (31, 44), (55, 68)]}
FRAMES = np.arange(5, 66)


def _key_fk_walk(obj, frames):
    """The metarig test's walk, keyed on the generated rig's FK controls and torso."""
    bones = obj.data.bones
    torso_rest = np.array(bones["torso"].matrix_local)
    for side in "LR":
        switches = obj.pose.bones[f"thigh_parent.{side}"]
        switches["IK_FK"] = 1.0
        switches.keyframe_insert('["IK_FK"]', frame=int(frames[0]))
    key_leg_walk(obj, frames, "{part}_fk.{side}", lambda hip: hip[1])
    hip_rest = np.array(bones["thigh_fk.L"].head_local)
    for frame in frames:
        move = np.array([0.0, -WALK_STEP * (frame - 1), HIP_HEIGHT - hip_rest[2]])
        torso = obj.pose.bones["torso"]
        torso.location = torso_rest[:3, :3].T @ move
        torso.keyframe_insert("location", frame=int(frame))


def _soles(rest, obj, frames):
    bones = sorted({point.bone for leg in rest.legs for point in leg.sole})
    matrices = world_matrices(obj, bones, frames)
    return {
        leg.foot: np.stack([(matrices[p.bone] @ p.local)[:, :3] for p in leg.sole], axis=1)
        for leg in rest.legs
    }


def _planted(foot, frames):
    return np.any([(frames >= p) & (frames < l) for p, l in STEPS[foot]], axis=0)


def test_generated_rigify_rig_bakes_onto_its_controls(footfall, rigify_file):
    addon = footfall.addon
    import importlib

    rig = addon.rig
    rigify = importlib.import_module(addon.__name__ + ".rigify")
    obj = _append(rigify_file, "GeneratedRig")
    scene = bpy.context.scene
    _key_fk_walk(obj, np.arange(1, 74))
    assert rigify.is_generated_rigify(obj)

    legs = rig.find_legs(obj.data, obj)
    assert [(l.side, l.thigh, l.shin, l.foot, l.toe) for l in legs] == [
        (s, f"ORG-thigh.{s}", f"ORG-shin.{s}", f"ORG-foot.{s}", f"ORG-toe.{s}") for s in "LR"
    ]
    controls = [rigify.leg_controls(obj, leg) for leg in legs]
    assert [(c.foot_ik, c.pole, c.switches) for c in controls] == [
        (f"foot_ik.{s}", f"thigh_ik_target.{s}", f"thigh_parent.{s}") for s in "LR"
    ]
    rest = rig.rig_rest(obj, legs, obj.footfall.sole_height, allow_constraints=True)
    assert rest.pelvis == "ORG-spine"

    # Stairs with a riser between each pair of footprints (FK soles on their plants).
    flat = _soles(rest, obj, FRAMES)
    prints = []
    for foot, sole in flat.items():
        assert np.abs(sole[_planted(foot, FRAMES), :, 2]).max() < 2e-3, foot
        for plant, _ in STEPS[foot]:
            ys = sole[max(plant, FRAMES[0]) - FRAMES[0], :, 1]
            prints.append((ys.max(), ys.min()))
    prints.sort(reverse=True)
    risers = [0.5 * (a[1] + b[0]) for a, b in zip(prints, prints[1:])]
    terrain = _stairs(0.0, risers, half_width=0.5)

    # The lead's bake, simulated: sample the ORG chain through the depsgraph, solve...
    bones = rig.bones_to_sample(rest)
    rotated = [n for leg in rest.legs for n in (leg.thigh, leg.shin, leg.foot)]
    samples, _ = addon.sampling.sample_pose(scene, obj, bones, rotated, [rest.pelvis], FRAMES)
    settings = obj.footfall.bake_settings()
    tracer = addon.tracing.TerrainTracer(terrain, obj, bpy.context.evaluated_depsgraph_get(), settings)
    steps = addon.core.steps.from_pairs(STEPS)
    solution = addon.core.solve.solve_clip(samples, rest, steps, tracer, settings, keep_poses=True)
    # ... key the controls into a copy of the action, and check what the rig does with them.
    channels = rigify.control_channels(obj, solution, rest)
    source = obj.animation_data.action
    slot = addon.compat.assigned_slot(obj)
    output = source.copy()
    out_slot = addon.compat.matching_slot(output, slot)
    for path, index, group, values in channels:
        addon.keys.write_channel(output, out_slot, path, index, group, FRAMES, values)
    addon.compat.assign_action(obj, output, out_slot)

    error = rigify.verify(obj, solution, FRAMES)
    print(f"rigify {bpy.app.version_string}: ORG ankle vs solution max {error * 1000:.3f} mm")
    assert error < 1e-3

    baked = _soles(rest, obj, FRAMES)
    objects = set(terrain.all_objects)
    fk_worst = 0.0
    for foot, sole in baked.items():
        planted = _planted(foot, FRAMES)
        height = sole[..., 2] - ground_height(sole, objects)
        fk_height = flat[foot][..., 2] - ground_height(flat[foot], objects)
        fk_worst = max(fk_worst, float(np.nanmax(np.abs(fk_height[planted]))))
        worst = float(np.nanmax(np.abs(height[planted])))
        print(f"rigify {foot}: planted sole {worst * 1000:.2f} mm from the terrain")
        assert worst < 0.005, foot
    assert fk_worst > 0.05  # the walk did not fit the stairs before

    # The controls carry the keys; no ORG (or DEF/MCH) bone is keyed.
    keyed = {
        fc.data_path for fc in addon.compat.action_fcurves(output, out_slot)
        if len(fc.keyframe_points)
    }
    for c in controls:
        for path in (
            f'pose.bones["{c.foot_ik}"].location', f'pose.bones["{c.foot_ik}"].rotation_quaternion',
            f'pose.bones["{c.pole}"].location', f'pose.bones["{c.switches}"]["IK_FK"]',
            f'pose.bones["{c.switches}"]["pole_vector"]',
        ):
            assert path in keyed, path
    assert 'pose.bones["torso"].location' in keyed
    assert not [p for p in keyed if p.startswith(('pose.bones["ORG-', 'pose.bones["DEF-', 'pose.bones["MCH-'))]
    # In IK from the first baked frame to the last.
    for frame in FRAMES[[0, -1]]:
        scene.frame_set(int(frame))
        assert obj.pose.bones["thigh_parent.L"]["IK_FK"] == 0.0
        assert bool(obj.pose.bones["thigh_parent.L"]["pole_vector"])


def walking_rig(footfall, rigify_file):
    """The generated rig walking on its FK controls, annotated, over stairs with a riser
    between each pair of its footprints, active; with its legs' rest and the terrain."""
    addon = footfall.addon
    obj = _append(rigify_file, "GeneratedRig")
    _key_fk_walk(obj, np.arange(1, 74))
    legs = addon.rig.find_legs(obj.data, obj)
    rest = addon.rig.rig_rest(obj, legs, obj.footfall.sole_height, allow_constraints=True)
    flat = _soles(rest, obj, FRAMES)
    prints = sorted(
        ((sole[max(p, FRAMES[0]) - FRAMES[0], :, 1].max(), sole[max(p, FRAMES[0]) - FRAMES[0], :, 1].min())
         for foot, sole in flat.items() for p, _ in STEPS[foot]),
        reverse=True,
    )
    terrain = _stairs(0.0, [0.5 * (a[1] + b[0]) for a, b in zip(prints, prints[1:])], half_width=0.5)
    addon.step_storage.write_steps(obj.animation_data.action, addon.core.steps.from_pairs(STEPS))
    obj.footfall.terrain = terrain
    bpy.context.view_layer.objects.active = obj
    return obj, rest, terrain


def test_bake_operator_keys_the_rigify_controls(footfall, rigify_file):
    """The same through ``bpy.ops.footfall.bake``: the controls are keyed, the rig's own IK
    reproduces the solved legs (checked by the bake, in the report), the feet meet the stairs."""
    obj, rest, terrain = walking_rig(footfall, rigify_file)
    assert bpy.ops.footfall.bake(frame_start=int(FRAMES[0]), frame_end=int(FRAMES[-1])) == {'FINISHED'}
    report = json.loads(obj.footfall.last_report)
    assert report["rigify_controls_error_mm"] < 1.0
    assert obj.animation_data.action.name.endswith(".footfall")
    objects = set(terrain.all_objects)
    for foot, sole in _soles(rest, obj, FRAMES).items():
        planted = _planted(foot, FRAMES)
        height = sole[..., 2] - ground_height(sole, objects)
        assert np.nanmax(np.abs(height[planted])) < 0.005, foot


def test_legs_panel_and_its_operators_treat_the_rig_as_the_bake_does(footfall, rigify_file):
    """The Legs panel lists the ORG chains the bake solves and the controls it keys; *Edit
    Legs* stores those chains and *Find Legs Automatically* forgets them again."""
    import panel_layout

    ui = footfall.addon.ui
    obj = _append(rigify_file, "GeneratedRig")
    _key_fk_walk(obj, np.arange(1, 74))
    labels = [text for kind, text in panel_layout.draw(ui.FOOTFALL_PT_legs, bpy.context).calls
              if kind == "label"]
    for side, name in (("L", "Left"), ("R", "Right")):
        assert f"{name}: ORG-thigh.{side} > ORG-shin.{side} > ORG-foot.{side} > ORG-toe.{side}" in labels
        assert (f"{name} keys: foot_ik.{side} (IK foot), thigh_ik_target.{side} (knee pole), "
                f"thigh_parent.{side} (IK/FK switch)") in labels
    assert "Body keys: torso" in labels
    assert not [text for text in labels if "cannot key" in text or "Rigify control rig:" in text]

    assert bpy.ops.footfall.store_legs.poll()
    assert bpy.ops.footfall.store_legs() == {'FINISHED'}
    stored = [(l.thigh, l.shin, l.foot, l.toe) for l in obj.footfall.legs]
    assert stored == [(f"ORG-thigh.{s}", f"ORG-shin.{s}", f"ORG-foot.{s}", f"ORG-toe.{s}") for s in "LR"]
    edited = panel_layout.draw(ui.FOOTFALL_PT_legs, bpy.context)
    assert [b.idname for b in edited.buttons] == ["footfall.clear_legs"]
    assert [text.split(":")[0] for kind, text in edited.calls if kind == "label" and "keys: " in text] == [
        "Left keys", "Right keys", "Body keys"]
    # The bake takes the stored chains as the legs it found: the same rig, the same controls.
    assert [leg.foot for leg in footfall.addon.subject.leg_bones(obj)] == ["ORG-foot.L", "ORG-foot.R"]
    assert footfall.addon.subject.Subject(bpy.context.scene, obj).rig.pelvis == "ORG-spine"
    assert bpy.ops.footfall.clear_legs() == {'FINISHED'}
    assert len(obj.footfall.legs) == 0 and not bpy.ops.footfall.clear_legs.poll()
