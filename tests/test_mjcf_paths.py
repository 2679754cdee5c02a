"""Scenes around a packaged hand: includes, pkg:// and relative paths wherever MuJoCo takes a path,
and attributes MuJoCo 4 no longer has (graspkit.scene.mjcf)."""

from __future__ import annotations

import os
import sys

import mujoco
import pytest
import trimesh

from graspkit.errors import SceneError
from graspkit.scene.mjcf import compile_mjcf, mjcf_notes

HAND = """<mujoco model="hand">
  <compiler angle="radian" meshdir="../meshes"/>
  <option apirate="50" timestep="0.002"/>
  <asset><mesh name="palm" file="palm.stl"/></asset>
  <include file="fingers.xml"/>
</mujoco>"""
FINGERS = """<mujoco><worldbody>
  <body name="palm"><geom name="palm" type="mesh" mesh="palm"/>
    <body name="finger" pos="0 0 0.1"><joint name="j1" axis="1 0 0"/><geom name="finger" size="0.01 0.03" type="capsule"/></body>
  </body></worldbody></mujoco>"""
SCENE = """<mujoco model="scene">
  <!-- a comment with -- in it, as MuJoCo's parser allows -->
  <include file="pkg://handpkg_for_tests/mjcf/hand.xml"/>
  <worldbody><body name="ball" pos="0 0.2 0"><freejoint/><geom size="0.02"/></body></worldbody>
</mujoco>"""


@pytest.fixture
def packaged_hand(tmp_path, monkeypatch):
    """An installed package 'handpkg_for_tests' that ships a hand: mjcf/hand.xml (meshdir
    ../meshes, an apirate, a relative include) and meshes/palm.stl; a scene in another folder."""
    root = tmp_path / "site" / "handpkg_for_tests"
    (root / "mjcf").mkdir(parents=True)
    (root / "meshes").mkdir()
    (root / "__init__.py").write_text("")
    (root / "mjcf" / "hand.xml").write_text(HAND)
    (root / "mjcf" / "fingers.xml").write_text(FINGERS)
    trimesh.creation.box(extents=(0.08, 0.02, 0.1)).export(root / "meshes" / "palm.stl")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    scene = tmp_path / "scenes" / "scene.xml"
    scene.parent.mkdir()
    scene.write_text(SCENE)
    monkeypatch.chdir(tmp_path)  # neither the scene's folder nor the package's
    yield scene
    sys.modules.pop("handpkg_for_tests", None)


def test_a_packaged_hand_compiles_from_any_folder_with_its_own_relative_paths(packaged_hand):
    m = compile_mjcf(packaged_hand)
    assert {m.body(b).name for b in range(m.nbody)} >= {"palm", "finger", "ball"}
    assert m.nmesh == 1 and m.mesh_vertnum[0] == 8  # ../meshes/palm.stl, relative to hand.xml
    notes = mjcf_notes(packaged_hand)
    assert notes == ["hand.xml: <option apirate> is ignored (MuJoCo 4 no longer has it; the file is not changed)"]
    assert "apirate" in (packaged_hand.parent.parent / "site" / "handpkg_for_tests" / "mjcf" / "hand.xml").read_text()
    assert m.opt.timestep == 0.002  # the rest of <option> is kept


def test_a_plain_scene_is_left_to_mujoco(tmp_path):
    scene = tmp_path / "plain.xml"
    scene.write_text("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    assert mjcf_notes(scene) == [] and compile_mjcf(scene).nbody == 2


def test_relative_includes_of_the_scene_resolve_as_mujoco_resolves_them(tmp_path, monkeypatch):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "body.xml").write_text(FINGERS)
    scene = tmp_path / "scene.xml"
    scene.write_text('<mujoco><include file="parts/body.xml"/><asset><mesh name="palm" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/>'
                     "</asset></mujoco>")
    monkeypatch.chdir(tmp_path.parent)
    assert compile_mjcf(scene).nbody == 3
    native = mujoco.MjModel.from_xml_path(str(scene))
    assert native.nbody == 3


@pytest.mark.parametrize("text, words", [
    ('<mujoco><include file="missing.xml"/></mujoco>', ["<include file='missing.xml'> names no file"]),
    ('<mujoco><include file="scene.xml"/></mujoco>', ["includes a file that includes it"]),
    ('<mujoco><include file="pkg://no_such_package_here/x.xml"/></mujoco>', ["no_such_package_here", "not installed"]),
    ("<mujoco><include file='a.xml'></mujoco>", ["not valid XML"]),
])
def test_bad_includes_are_one_line_naming_the_file(tmp_path, text, words):
    scene = tmp_path / "scene.xml"
    scene.write_text(text)
    with pytest.raises(SceneError) as info:
        compile_mjcf(scene)
    message = str(info.value)
    assert "\n" not in message and scene.name in message
    assert all(w in message for w in words), message
