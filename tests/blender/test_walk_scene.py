"""The sample walk scene (sample/walk_scene.py) measured the way Blender evaluates it.

Every terrain kind is built in a fresh empty file, then every frame is evaluated with
``scene.frame_set`` and the pose bone matrices are read back: sole points (heel, ball, toe tip,
per the sole convention of the README's Sole paragraph), hip, knee and ankle positions.
"""

import functools
import math
import os
import pathlib
import subprocess
import sys
import tempfile

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="footfall-test-"))

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "sample_scene.py"
KINDS = ("stairs", "slope", "flat", "stairs_updown", "rubble", "heightfield")
SOLIDS = ("Stairs", "Rubble")  # closed meshes: their bottoms, at z = 0, face down
FEET = ("foot.L", "foot.R")


from harness import load_walk_scene  # noqa: E402

ws = load_walk_scene()


def _np(m):
    return np.array([list(r) for r in m], dtype=float)


def _ray_down(scene, depsgraph, x, y):
    hit, loc, normal, _i, obj, _m = scene.ray_cast(
        depsgraph, (x, y, 5.0), (0.0, 0.0, -1.0), distance=20.0)
    return (loc.z, obj.name) if hit else (None, None)


@functools.lru_cache(maxsize=None)
def measure(kind, cycles=None):
    """Build ``kind`` in an empty file and read everything the tests need into numpy."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    kwargs = {} if cycles is None else {"cycles": cycles}
    built = ws.build_walk_scene(kind, **kwargs)
    scene = bpy.context.scene
    obj = built.armature
    bones = obj.data.bones
    mw = _np(obj.matrix_world)

    info = {
        "kind": kind,
        "steps": {k: list(v) for k, v in built.steps.items()},
        "fps": built.fps,
        "frame_start": scene.frame_start,
        "frame_end": scene.frame_end,
        "scene_fps": scene.render.fps / scene.render.fps_base,
        "armature_name": obj.name,
        "armature_type": obj.type,
        "matrix_world": mw,
        "action": obj.animation_data.action.name if obj.animation_data
        and obj.animation_data.action else None,
        "bones": {b.name: (b.parent.name if b.parent else None, b.use_connect,
                           np.array(b.head_local), np.array(b.tail_local), b.length)
                  for b in bones},
        "rotation_modes": {pb.name: pb.rotation_mode for pb in obj.pose.bones},
        "bone_x_axes": {b.name: np.array(b.matrix_local.col[0][:3]) for b in bones},
        "terrain_name": built.terrain.name,
        "terrain_linked": built.terrain.name in scene.collection.children,
        "terrain_objects": [(o.name, o.type, len(o.data.polygons) if o.type == "MESH" else 0)
                            for o in built.terrain.all_objects],
        "armature_in_terrain": obj.name in built.terrain.all_objects,
    }

    # sole points in each bone's rest space (the sole plane: the lowest of the foot's joints)
    sole = {}
    for foot in FEET:
        side = foot.split(".")[1]
        fb, tb = bones[foot], bones[f"toe.{side}"]
        floor = min(fb.head_local.z, fb.tail_local.z, tb.tail_local.z)
        pts = {"heel": (fb, (fb.head_local.x, fb.head_local.y, floor)),
               "ball": (fb, (fb.tail_local.x, fb.tail_local.y, floor)),
               "tip": (tb, (tb.tail_local.x, tb.tail_local.y, floor))}
        sole[foot] = {k: (b.name, np.linalg.inv(_np(b.matrix_local)) @ np.array([*p, 1.0]))
                      for k, (b, p) in pts.items()}
    info["rest_floor"] = min(bones["toe.L"].tail_local.z, bones["toe.R"].tail_local.z)

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    n = len(frames)
    soles = {foot: np.zeros((n, 3, 3)) for foot in FEET}  # frame, (heel, ball, tip), xyz
    legs = {s: np.zeros((n, 3, 3)) for s in "LR"}  # frame, (hip, knee, ankle), xyz
    hips = np.zeros((n, 3))
    pbs = obj.pose.bones
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        mats = {pb.name: mw @ _np(pb.matrix) for pb in pbs}
        for foot in FEET:
            for j, key in enumerate(("heel", "ball", "tip")):
                bone, local = sole[foot][key]
                soles[foot][i, j] = (mats[bone] @ local)[:3]
        for s in "LR":
            legs[s][i, 0] = (mw @ np.array([*pbs[f"thigh.{s}"].head, 1.0]))[:3]
            legs[s][i, 1] = (mw @ np.array([*pbs[f"shin.{s}"].head, 1.0]))[:3]
            legs[s][i, 2] = (mw @ np.array([*pbs[f"foot.{s}"].head, 1.0]))[:3]
        hips[i] = (mw @ np.array([*pbs["hips"].head, 1.0]))[:3]
    info.update(frames=frames, soles=soles, legs=legs, hips=hips)

    # terrain: faces of the meshes (world space) and the ground under every planted sole point
    depsgraph = bpy.context.evaluated_depsgraph_get()
    polys, verts = [], {}
    for o in built.terrain.all_objects:
        m, me = _np(o.matrix_world), o.data
        co = np.empty(3 * len(me.vertices))
        me.vertices.foreach_get("co", co)
        co = verts[o.name] = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        start, total = (np.empty(len(me.polygons), dtype=np.int64) for _ in range(2))
        me.polygons.foreach_get("loop_start", start)
        me.polygons.foreach_get("loop_total", total)
        loop_vert = np.empty(len(me.loops), dtype=np.int64)
        me.loops.foreach_get("vertex_index", loop_vert)
        nrm = np.empty(3 * len(me.polygons))
        me.polygons.foreach_get("normal", nrm)
        nrm = nrm.reshape(-1, 3) @ np.linalg.inv(m[:3, :3])
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]
        polys += [(o.name, co[loop_vert[a:a + n]], nv) for a, n, nv in zip(start, total, nrm)]
    info["polygons"] = polys
    info["terrain_vertices"] = verts
    ground = {}
    for foot in FEET:
        for plant, _lift in built.steps[foot]:
            i = plant - scene.frame_start
            ground[(foot, plant)] = [_ray_down(scene, depsgraph, x, y)
                                     for x, y, _z in soles[foot][i]]
    info["ground_under_plants"] = ground
    return info


def _frame_index(info, f):
    return int(f - info["frame_start"])


def _planted_mask(info, foot):
    mask = np.zeros(len(info["frames"]), dtype=bool)
    for plant, lift in info["steps"][foot]:
        mask[_frame_index(info, plant):_frame_index(info, lift)] = True
    return mask


# ------------------------------------------------------------------------------------------------


def test_terrain_kinds():
    assert tuple(ws.TERRAIN_KINDS) == KINDS
    with pytest.raises(ValueError):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        ws.build_walk_scene("moon")


@pytest.mark.parametrize("kind", KINDS)
def test_scene_structure(kind):
    info = measure(kind)
    assert info["armature_name"] == "Walker" and info["armature_type"] == "ARMATURE"
    assert np.allclose(info["matrix_world"], np.eye(4))
    assert info["action"] == "Walk"
    assert info["fps"] == 24 and info["scene_fps"] == 24
    assert (info["frame_start"], info["frame_end"]) == (1, 145)

    bones = info["bones"]
    expected = {"hips": (None, False), "spine": ("hips", True)}
    for s in "LR":
        expected.update({f"thigh.{s}": ("hips", False), f"shin.{s}": (f"thigh.{s}", True),
                         f"foot.{s}": (f"shin.{s}", True), f"toe.{s}": (f"foot.{s}", True)})
    assert {k: v[:2] for k, v in bones.items()} == expected
    assert set(info["rotation_modes"].values()) == {"QUATERNION"}

    # proportions and the rest pose: the toe tips are the lowest joints, at z = 0
    head, tail = bones["hips"][2], bones["hips"][3]
    assert abs(head[2] - 0.96) < 0.01 and tail[2] > head[2]
    for s, sx in (("L", 1), ("R", -1)):
        assert abs(bones[f"thigh.{s}"][2][0] - sx * 0.10) < 1e-6
        assert abs(bones[f"thigh.{s}"][4] - 0.45) < 1e-6
        assert abs(bones[f"shin.{s}"][4] - 0.43) < 1e-6
        ankle, ball, tip = bones[f"foot.{s}"][2], bones[f"foot.{s}"][3], bones[f"toe.{s}"][3]
        assert abs(ankle[2] - 0.08) < 1e-6 and abs(ball[2] - 0.02) < 1e-6 and abs(tip[2]) < 1e-6
        assert 0.12 < ankle[1] - ball[1] < 0.16 and 0.04 < ball[1] - tip[1] < 0.08
        knee = bones[f"shin.{s}"][2]
        hip = bones[f"thigh.{s}"][2]
        assert knee[1] < min(hip[1], ankle[1]) - 0.005  # knee bent forward (-Y) in the rest pose
    lowest = min(min(b[2][2], b[3][2]) for b in bones.values())
    assert abs(lowest - info["rest_floor"]) < 1e-7 and abs(lowest) < 1e-6

    assert info["terrain_name"] == "Terrain" and info["terrain_linked"]
    assert not info["armature_in_terrain"]
    assert info["terrain_objects"] and all(t == "MESH" and n > 0
                                           for _name, t, n in info["terrain_objects"])
    # walkable faces face up (only the undersides of the solids, the stairs and the rubble
    # boxes, face down)
    for name, co, nrm in info["polygons"]:
        assert nrm[2] > -0.5 or (name in SOLIDS and np.abs(co[:, 2]).max() < 1e-6), name
    # every bone's local X axis is world +X in the rest pose
    for name, x_axis in info["bone_x_axes"].items():
        assert np.allclose(x_axis, (1, 0, 0), atol=1e-5), name


@pytest.mark.parametrize("kind", KINDS)
def test_steps_alternate(kind):
    info = measure(kind)
    steps = info["steps"]
    assert set(steps) == set(FEET)
    merged = sorted((p, l, foot) for foot in FEET for p, l in steps[foot])
    assert len(merged) >= 10
    for (p0, l0, f0), (p1, l1, f1) in zip(merged, merged[1:]):
        assert f0 != f1  # feet alternate
        assert p1 - p0 == 12  # half a 24-frame cycle
    for p, l, _f in merged:
        assert p < l and l - p == 13  # 13 planted frames per cycle
        assert info["frame_start"] <= p and l <= info["frame_end"]
    # step length: consecutive plants 0.60 m apart along -Y, each foot 1.2 m per cycle
    heel_y = [info["soles"][f][_frame_index(info, p), 0, 1] for p, _l, f in merged]
    assert np.allclose(np.diff(heel_y), -0.60, atol=1e-4)


def test_cycles_option():
    info = measure("flat", 2)
    assert (info["frame_start"], info["frame_end"]) == (1, 49)
    merged = sorted((p, l) for foot in FEET for p, l in info["steps"][foot])
    assert merged == [(7, 20), (19, 32), (31, 44)]


@pytest.mark.parametrize("kind", KINDS)
def test_planted_feet_flat_and_still(kind):
    info = measure(kind)
    for foot in FEET:
        sole = info["soles"][foot]
        for plant, lift in info["steps"][foot]:
            a, b = _frame_index(info, plant), _frame_index(info, lift)
            planted = sole[a:b]
            assert np.abs(planted[:, :, 2]).max() < 1e-4, (foot, plant)  # all three on z = 0
            moves = np.linalg.norm(np.diff(planted, axis=0), axis=2)
            assert moves.max() < 1e-5, (foot, plant)
            # the annotation is tight: the frame before the plant is still rolling onto the
            # heel, and at ``lift`` the heel has started to rise
            if a > 0:
                assert sole[a - 1, 1:, 2].max() > 1e-3  # ball/toe still up: heel strike
                assert abs(sole[a - 1, 0, 2]) < 1e-4  # on the heel
            assert sole[b, 0, 2] > 1e-3 and abs(sole[b, 1, 2]) < 1e-4  # heel up, ball down


def test_walk_numbers():
    info = measure("flat")
    hips = info["hips"]
    # root motion: 1.2 m/s towards -Y at 24 fps; the bob and sway stay small
    assert np.allclose(np.diff(hips[:, 1]), -0.05, atol=1e-5)
    assert 0.02 < np.ptp(hips[:, 2]) < 0.07
    assert np.ptp(hips[:, 0]) < 0.04
    for foot in FEET:
        sole = info["soles"][foot]
        for _plant, lift in info["steps"][foot]:
            a = _frame_index(info, lift)
            swing = sole[a:a + 11]
            if len(swing) < 11:
                continue
            s = foot.split(".")[1]
            ankle = info["legs"][s][a:a + 11, 2]
            assert 0.09 < ankle[:, 2].max() - 0.08 < 0.13  # ankle lift ~10-12 cm
            mid = swing[4:7]  # the middle of the swing, 4-6 frames after lift
            assert mid[:, :, 2].min() >= 0.03  # toe clearance over flat ground


def test_gait_curves_are_c1():
    """The designed foot curves (ankle s/z, pitch, toe flex) have no velocity jumps anywhere in
    the cycle, phase boundaries (12, 15, 22, 24 frames after the plant) included."""
    h = 1e-3
    t = np.arange(0.0, 24.0 + h / 2, h)
    ch = np.array([ws.foot_phase(float(x)) for x in t])  # (n, 4): ds, z, pitch, toe
    assert np.allclose(ch[0], [0.0, 0.08, 0.0, 0.0]) and np.allclose(ch[-1], [1.2, 0.08, 0, 0])
    second = np.abs(np.diff(ch, 2, axis=0)) / h  # ~ h * |f''| where smooth, ~ |jump| at a kink
    assert second.max() < 2e-3, (t[1:-1][second.argmax(axis=0)], second.max(axis=0))
    # periodic: the planted start of the next cycle continues the heel strike smoothly
    assert np.abs(np.diff(ch[-3:], axis=0)).max() < 1e-5
    # the plan is what the tests above measure: ball on the floor while rolling off, heel on
    # the floor while rolling on
    for x in np.arange(12.0, 15.0, 0.25):
        ds, z, b, _toe = ws.foot_phase(x)
        assert abs(z - 0.08 * math.cos(b) + 0.14 * math.sin(b)) < 1e-9


@pytest.mark.parametrize("kind", KINDS)
def test_swing_never_below_flat_floor(kind):
    info = measure(kind)
    for foot in FEET:
        z = info["soles"][foot][:, :, 2]
        assert z.min() > -1e-4, foot
        # no pops: the sole points' frame-to-frame acceleration stays bounded (the swing
        # peaks at ~0.11 m/frame^2; see test_gait_curves_are_c1 for the smoothness itself)
        acc = np.linalg.norm(np.diff(info["soles"][foot], 2, axis=0), axis=2)
        assert acc.max() < 0.15, foot


@pytest.mark.parametrize("kind", KINDS)
def test_knees_bend_forward_and_smoothly(kind):
    info = measure(kind)
    for s in "LR":
        hip, knee, ankle = (info["legs"][s][:, j] for j in range(3))
        thigh, shin = knee - hip, ankle - knee
        assert np.allclose(np.linalg.norm(thigh, axis=1), 0.45, atol=1e-5)
        assert np.allclose(np.linalg.norm(shin, axis=1), 0.43, atol=1e-5)
        cos = np.einsum("ij,ij->i", thigh, shin) / (0.45 * 0.43)
        bend = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        line = (ankle - hip) / np.linalg.norm(ankle - hip, axis=1)[:, None]
        off = thigh - np.einsum("ij,ij->i", thigh, line)[:, None] * line
        assert off[:, 1].max() < -0.01  # the knee is always in front (-Y): never backwards
        assert bend.min() > 5.0 and bend.max() < 75.0
        assert np.abs(np.diff(bend)).max() < 30.0  # degrees per frame
        assert np.abs(np.diff(bend, 2)).max() < 35.0
        # the knee's hinge axis stays put (no flips between frames)
        axis = np.cross(thigh, shin)
        axis /= np.linalg.norm(axis, axis=1)[:, None]
        turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", axis[1:], axis[:-1]), -1, 1)))
        assert turn.max() < 10.0


def _stairs_geometry(info):
    polys = [(co, n) for name, co, n in info["polygons"] if name == "Stairs"]
    treads = [co for co, n in polys if n[2] > 0.99 and co[:, 2].min() > 1e-3]
    risers = sorted((co for co, n in polys if n[1] > 0.99), key=lambda c: c[:, 2].min())
    return treads, risers


def test_stairs_geometry():
    info = measure("stairs")
    treads, risers = _stairs_geometry(info)
    assert len(risers) == 8 and len(treads) == 8  # 7 treads and the landing
    ys = [co[:, 1].mean() for co in risers]
    assert np.allclose(np.diff(ys), -0.30, atol=1e-6)  # run 0.30 m, going up towards -Y
    for k, co in enumerate(risers):
        assert np.allclose(sorted(set(np.round(co[:, 2], 6))), [0.16 * k, 0.16 * (k + 1)])
        assert co[:, 0].min() <= -1.0 + 1e-6 and co[:, 0].max() >= 1.0 - 1e-6
    heights = sorted(co[:, 2].mean() for co in treads)
    assert np.allclose(heights, 0.16 * np.arange(1, 9), atol=1e-6)
    assert np.allclose(ys, ws.stairs_risers(), atol=1e-6)


def test_stairs_plants_centred_on_treads_and_sunk():
    info = measure("stairs")
    treads, risers = _stairs_geometry(info)
    first_riser_y = risers[0][:, 1].mean()
    on_stairs = []
    for foot in FEET:
        for plant, _lift in info["steps"][foot]:
            pts = info["soles"][foot][_frame_index(info, plant)]
            ground = info["ground_under_plants"][(foot, plant)]
            if pts[:, 1].max() > first_riser_y:  # before the stairs: on the floor at z = 0
                assert pts[:, 1].min() > first_riser_y + 0.05  # not touching the first riser
                assert all(g == (pytest.approx(0.0, abs=1e-5), "Floor") for g in ground)
                continue
            inside = [co for co in treads
                      if co[:, 1].min() + 0.04 <= pts[:, 1].min()
                      and pts[:, 1].max() <= co[:, 1].max() - 0.04
                      and co[:, 0].min() + 0.5 <= pts[:, 0].min()
                      and pts[:, 0].max() <= co[:, 0].max() - 0.5]
            assert len(inside) == 1, (foot, plant, pts)
            z = inside[0][:, 2].mean()
            assert all(abs(g - z) < 1e-5 and name == "Stairs" for g, name in ground)
            assert pts[:, 2].max() < z - 0.1  # the FK sole is inside the stairs: bake needed
            on_stairs.append((plant, round(z, 3)))
    on_stairs.sort()
    heights = [z for _p, z in on_stairs]
    assert heights[:4] == [0.16, 0.48, 0.8, 1.12]  # treads 1, 3, 5, 7
    assert 2 <= len(heights) - 4 <= 3 and set(heights[4:]) == {1.28}  # then the landing


def test_slope_and_flat_ground_under_plants():
    slope = measure("slope")
    tan = math.tan(math.radians(12.0))
    sunk = 0
    for (_foot, _plant), ground in slope["ground_under_plants"].items():
        pts = slope["soles"][_foot][_frame_index(slope, _plant)]
        for (x, y, _z), (g, name) in zip(pts, ground):
            assert name == "Slope"
            assert g == pytest.approx(max(0.0, (-1.0 - y) * tan), abs=1e-5)
            sunk += g > 0.01
    assert sunk >= 20  # most plants are below the slope surface
    flat = measure("flat")
    for ground in flat["ground_under_plants"].values():
        assert all(g == pytest.approx(0.0, abs=1e-5) and name == "Ground" for g, name in ground)


def test_command_line(tmp_path):
    out = tmp_path / "flat.blend"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "res"))
    proc = subprocess.run([sys.executable, str(SCRIPT), "flat", str(out)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and out.stat().st_size > 0
    # strike/plant-roll/lift: the heel strikes 2 frames before the plant, the toe leaves 3
    # frames after the heel rises
    assert "foot.L: 17/19-32/35" in proc.stdout and "foot.R: 5/7-20/23" in proc.stdout


# --- the terrains added for the bake tests: stairs up and down, rubble, a heightfield ---------


def _sole_points(info, foot, plant):
    return info["soles"][foot][_frame_index(info, plant)]


def _listed_plants(info):
    return sorted((p, foot) for foot in FEET for p, _l in info["steps"][foot])


@pytest.mark.parametrize("kind", KINDS)
def test_ground_under_plants_matches_terrain_height(kind):
    """Every planted heel, ball and toe tip is over the terrain, where ``terrain_height`` says."""
    info = measure(kind)
    tol = 2e-3 if kind == "heightfield" else 1e-5  # the grid's facets vs the smooth design
    for (foot, plant), ground in info["ground_under_plants"].items():
        pts = _sole_points(info, foot, plant)
        want = ws.terrain_height(kind, pts[:, 0], pts[:, 1])
        for (g, name), w in zip(ground, want):
            assert g is not None and name is not None, (foot, plant)
            assert abs(g - w) < tol, (foot, plant, g, w)


def test_terrain_height_edges_and_options():
    assert np.isnan(ws.terrain_height("flat", 5.5, 0.0))
    assert np.isnan(ws.terrain_height("heightfield", 0.0, 4.5))
    assert np.isnan(ws.terrain_height("rubble", 1.01, -1.0))
    assert ws.terrain_height("heightfield", [0.0, 0.5], -1.0).shape == (2,)
    assert ws.terrain_height("stairs_updown", 0.0, -4.0, rise=0.2) == pytest.approx(0.8)
    with pytest.raises(TypeError):
        ws.terrain_height("rubble", 0.0, 0.0, amplitude=0.1)
    with pytest.raises(ValueError):
        ws.terrain_height("moon", 0.0, 0.0)
    for kind, bad in (("stairs_updown", {"count": 3}), ("rubble", {"rise": 0.1}),
                      ("heightfield", {"count_up": 2})):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        with pytest.raises(TypeError):
            ws.build_walk_scene(kind, **bad)
    with pytest.raises(ValueError):
        ws.stairs_updown_risers(count_up=2, count_down=3)


def test_stairs_updown_geometry():
    info = measure("stairs_updown")
    up, down = ws.stairs_updown_risers()
    polys = [(co, n) for name, co, n in info["polygons"] if name == "Stairs"]
    up_risers = sorted((co for co, n in polys if n[1] > 0.99), key=lambda c: -c[:, 1].mean())
    down_risers = sorted((co for co, n in polys if n[1] < -0.99), key=lambda c: -c[:, 1].mean())
    assert len(up_risers) == 4 and len(down_risers) == 4
    assert np.allclose([c[:, 1].mean() for c in up_risers], up, atol=1e-6)
    assert np.allclose([c[:, 1].mean() for c in down_risers], down, atol=1e-6)
    assert np.allclose(np.diff(up), -0.30) and np.allclose(np.diff(down), -0.30)
    assert up[-1] - down[0] == pytest.approx(1.2)  # the top landing
    assert np.allclose(up, ws.stairs_risers(4, 4))
    for k, co in enumerate(up_risers):
        assert np.allclose(sorted(set(np.round(co[:, 2], 6))), [0.16 * k, 0.16 * (k + 1)])
    for k, co in enumerate(down_risers):
        assert np.allclose(sorted(set(np.round(co[:, 2], 6))), [0.16 * (3 - k), 0.16 * (4 - k)])
    for co in up_risers + down_risers:
        assert co[:, 0].min() <= -1.0 + 1e-6 and co[:, 0].max() >= 1.0 - 1e-6
    treads = [co for co, n in polys if n[2] > 0.99 and co[:, 2].min() > 1e-3]
    by_y = sorted(treads, key=lambda c: -c[:, 1].mean())
    assert np.allclose([c[:, 2].mean() for c in by_y], [0.16, 0.32, 0.48, 0.64, 0.48, 0.32, 0.16])
    floors = [co for name, co, n in info["polygons"] if name == "Floor"]
    assert len(floors) == 2 and all(np.abs(co[:, 2]).max() < 1e-9 for co in floors)
    assert all(n[2] > 0.99 for name, _co, n in info["polygons"] if name == "Floor")
    assert {round(co[:, 1].min(), 6) for co in floors} >= {round(up[0], 6)}
    assert {round(co[:, 1].max(), 6) for co in floors} >= {round(down[-1], 6)}


def test_stairs_updown_plants_on_one_flat_surface():
    info = measure("stairs_updown")
    surfaces = [(name, co) for name, co, n in info["polygons"]
                if n[2] > 0.99 and (name == "Floor" or co[:, 2].min() > 1e-3)]
    heights = []
    for plant, foot in _listed_plants(info):
        pts = _sole_points(info, foot, plant)
        inside = [(name, co) for name, co in surfaces
                  if co[:, 1].min() + 0.04 <= pts[:, 1].min()
                  and pts[:, 1].max() <= co[:, 1].max() - 0.04
                  and co[:, 0].min() + 0.5 <= pts[:, 0].min()
                  and pts[:, 0].max() <= co[:, 0].max() - 0.5]
        assert len(inside) == 1, (foot, plant, pts)
        name, co = inside[0]
        z = co[:, 2].mean()
        assert all(abs(g - z) < 1e-5 and gn == name
                   for g, gn in info["ground_under_plants"][(foot, plant)])
        heights.append(round(z, 3))
    # 4 plants on the floor, 2 up, 2 on the landing, 1 down, then the floor after the stairs
    assert heights == [0.0] * 4 + [0.16, 0.48, 0.64, 0.64, 0.32, 0.0, 0.0]
    top = heights.index(0.64)
    assert all(a < b for a, b in zip(heights[3:top], heights[4:top + 1]))
    assert all(a >= b for a, b in zip(heights[top:], heights[top + 1:]))


def test_rubble_boxes_mesh():
    info = measure("rubble")
    boxes = ws.rubble_boxes()
    n = len(boxes)
    assert 25 <= n <= 45
    faces = [(co, nrm) for name, co, nrm in info["polygons"] if name == "Rubble"]
    verts = info["terrain_vertices"]["Rubble"]
    assert len(faces) == 6 * n and len(verts) == 8 * n
    for k, (x0, x1, y0, y1, z0, z1) in enumerate(boxes):
        v = verts[8 * k:8 * k + 8]
        assert np.allclose(v.min(axis=0), (x0, y0, z0), atol=1e-6)
        assert np.allclose(v.max(axis=0), (x1, y1, z1), atol=1e-6)
        assert z0 == 0.0 and 0.05 <= z1 <= 0.12
        assert 0.10 <= x1 - x0 <= 0.25 and 0.10 <= y1 - y0 <= 0.25
        assert x0 < -0.12 < -0.08 < x1 or x0 < 0.08 < 0.12 < x1  # across a foot's line
        # closed: six faces, normals pointing out; the top one up
        box = faces[6 * k:6 * k + 6]
        centre = v.mean(axis=0)
        assert all(np.dot(co.mean(axis=0) - centre, nrm) > 0 for co, nrm in box)
        assert sum(nrm[2] > 0.99 and np.allclose(co[:, 2], z1) for co, nrm in box) == 1
    for i in range(n):  # no two boxes overlap
        for j in range(i + 1, n):
            a, b = boxes[i], boxes[j]
            assert a[1] <= b[0] or b[1] <= a[0] or a[3] <= b[2] or b[3] <= a[2], (i, j)
    for sx in (1, -1):  # about one box every 0.3-0.5 m along each foot's line
        ys = np.sort(boxes[np.sign(boxes[:, 0] + boxes[:, 1]) == sx, 2:4].mean(axis=1))
        assert 0.3 <= np.diff(ys).mean() <= 0.55
        assert np.diff(ys).max() < 1.0
    floor = [co for name, co, _n in info["polygons"] if name == "Floor"]
    assert len(floor) == 1 and np.abs(floor[0][:, 2]).max() < 1e-9
    assert floor[0][:, 0].min() <= -1.0 and floor[0][:, 0].max() >= 1.0
    assert np.array_equal(ws.rubble_boxes(), boxes)  # deterministic


def test_rubble_under_plants_and_swings():
    info = measure("rubble")
    boxes = ws.rubble_boxes()
    cases = {}
    for plant, foot in _listed_plants(info):
        ground = info["ground_under_plants"][(foot, plant)]
        names = {name for _g, name in ground}
        assert names <= {"Floor", "Rubble"}
        zs = [g for g, _name in ground]
        if names == {"Floor"}:
            case = "floor"
        elif names == {"Rubble"} and np.ptp(zs) < 1e-6:
            case = "on"
        else:
            case = "straddle"
        cases.setdefault(case, []).append((foot, plant))
    assert {k: len(v) >= 2 for k, v in cases.items()} == {"floor": True, "on": True,
                                                          "straddle": True}, cases
    # boxes under a planted sole (heel..toe tip) and boxes only a swing passes over
    under, swing_only = 0, 0
    for x0, x1, y0, y1, _z0, _z1 in boxes:
        foot = "foot.L" if x0 > 0 else "foot.R"
        planted = [_sole_points(info, foot, p) for p, _l in info["steps"][foot]]
        hit = any(x0 <= pts[0, 0] <= x1 and y0 <= pts[0, 1] and pts[2, 1] <= y1
                  for pts in planted)
        swing_path = info["soles"][foot][:, :, 1]
        under += hit
        swing_only += not hit and swing_path.min() < y0 and y1 < swing_path.max()
    assert under >= 6 and swing_only >= 10, (under, swing_only)


def test_heightfield_surface():
    info = measure("heightfield")
    amp = 0.10
    v = info["terrain_vertices"]["Heightfield"]
    z = v[:, 2]
    assert np.abs(z).max() <= amp + 1e-6
    assert z.max() > 0.6 * amp and z.min() < -0.6 * amp  # about +-10 cm
    xs, ys = np.unique(np.round(v[:, 0], 6)), np.unique(np.round(v[:, 1], 6))
    assert len(xs) * len(ys) == len(v)  # a grid
    for u in (xs, ys):
        assert 0.02 <= np.diff(u).min() and np.diff(u).max() <= 0.04
    assert xs[0] <= -1.0 and xs[-1] >= 1.0
    soles = np.concatenate([info["soles"][f].reshape(-1, 3) for f in FEET])
    assert ys[0] < soles[:, 1].min() - 1.0 and ys[-1] > soles[:, 1].max() + 1.0
    nz = np.array([n[2] for _name, _co, n in info["polygons"]])
    assert len(nz) == (len(xs) - 1) * (len(ys) - 1) and nz.min() > 0.7  # all face up
    # smooth: no feature under ~0.8 m; a 0.8 m wave of amplitude ``amp`` bounds the curvature
    grid = z.reshape(len(ys), len(xs))
    h = np.diff(ys).mean()
    bound = amp * (2 * math.pi / 0.8) ** 2 * h * h
    assert np.abs(np.diff(grid, 2, axis=0)).max() <= bound * 1.01
    assert np.abs(np.diff(grid, 2, axis=1)).max() <= bound * 1.01
    # not flat either under the feet: the planted soles meet heights a few cm apart
    ground = [g for gs in info["ground_under_plants"].values() for g, _n in gs]
    assert np.ptp(ground) > 0.08
    assert {n for gs in info["ground_under_plants"].values() for _g, n in gs} == {"Heightfield"}
