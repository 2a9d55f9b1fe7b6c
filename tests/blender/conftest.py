"""Blender test fixtures: Footfall enabled the way users have it (see tools/blender_env.py)."""

import pytest

from harness import blender_env, bpy, load_walk_scene


@pytest.fixture(scope="session")
def footfall():
    """The enabled extension's package; disabled again (all classes unregistered) at the end."""
    module = blender_env.enable_footfall()
    yield module
    blender_env.disable_footfall()


@pytest.fixture
def empty_file(footfall):
    """A new empty file with Footfall enabled."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


@pytest.fixture(scope="session")
def walk_scene_module():
    return load_walk_scene()


@pytest.fixture(scope="session")
def rigify_file(tmp_path_factory):
    """A .blend with the Rigify human metarig ("HumanMetarig") and a rig generated from the
    basic human metarig ("GeneratedRig", the same legs), written by a Blender of its own
    (``sample_scenes/metarig.py``)."""
    blender_env.load_sample_scenes()
    from sample_scenes import metarig

    path = tmp_path_factory.mktemp("rigify") / "rigs.blend"
    metarig.write_rigs(path)
    return path
