"""The cell's static obstacles in the viewer: a box, a cylinder and a mesh at their poses."""

from __future__ import annotations

import contextlib
import io
import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser
from obstacle_scene import FIXTURE_MM, OBSTACLES, bodies_of, obstacle_cell

from pbd.bt.engine import load_cell
from pbd.cell.cell_file import static_bodies
from pbd.cell.registry import open_cell
from pbd.motion.scene import Body
from pbd.motion.shapes import Mesh
from pbd.view.poses import from_viser
from pbd.view.scene import OBSTACLE_OPACITY, CellScene


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    """A bare viser server on loopback, port chosen by the OS."""
    with contextlib.redirect_stdout(io.StringIO()):  # viser's banner
        srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    with contextlib.redirect_stdout(io.StringIO()):
        srv.stop()


def _scene(server: viser.ViserServer, root: Path, extra: tuple[Body, ...] = ()):
    """The obstacle cell's scene (sim backend) given all its static bodies (the table
    too: it is not an obstacle) after ``extra``; and its obstacles."""
    path = obstacle_cell(root)
    cell_file, objects, _ = load_cell(path)
    cell = open_cell(cell_file, objects, path.parent)
    static = [*extra, *static_bodies(cell_file, path.parent)]
    scene = CellScene(server, cell, objects=objects, obstacles=static)
    return scene, bodies_of(cell_file, path.parent), cell


def test_a_box_a_cylinder_and_a_mesh_are_drawn_at_their_poses(server, tmp_path: Path) -> None:
    scene, bodies, cell = _scene(server, tmp_path)
    try:
        names = scene.node_names()
        drawn = [n for n in names if n.startswith("/obstacles/") and n.count("/") == 2]
        assert sorted(drawn) == sorted(f"/obstacles/{o['name']}" for o in OBSTACLES)
        assert "/table" in names  # drawn from the cell's table, not as an obstacle
        for body in bodies:
            handle = server.scene.get_handle_by_name(f"/obstacles/{body.name}")
            np.testing.assert_allclose(
                from_viser(handle.wxyz, handle.position), body.pose, atol=1e-9
            )
            assert handle.opacity == OBSTACLE_OPACITY
            assert f"/obstacles/{body.name}/label" in names
        wall = server.scene.get_handle_by_name("/obstacles/wall")
        assert isinstance(wall, viser.BoxHandle)
        np.testing.assert_allclose(wall.dimensions, (1.0, 0.05, 0.6))
        post = server.scene.get_handle_by_name("/obstacles/post")
        assert isinstance(post, viser.CylinderHandle)
        assert (post.radius, post.height) == pytest.approx((0.04, 0.3))
        # the fixture: the OBJ's box, read in mm and scaled to m, from its origin up
        fixture = server.scene.get_handle_by_name("/obstacles/fixture")
        assert isinstance(fixture, viser.MeshHandle)
        assert fixture.faces.shape == (12, 3)
        np.testing.assert_allclose(fixture.vertices.min(axis=0), (0, 0, 0), atol=1e-7)
        np.testing.assert_allclose(
            fixture.vertices.max(axis=0), np.array(FIXTURE_MM) / 1000, atol=1e-7
        )
        # the fixture's far corner lands where its pose puts it in the world
        corner = bodies[2].pose @ np.array([*np.array(FIXTURE_MM) / 1000, 1.0])
        world = from_viser(fixture.wxyz, fixture.position) @ np.array(
            [*fixture.vertices.max(axis=0), 1.0]
        )
        np.testing.assert_allclose(world, corner, atol=1e-6)
    finally:
        cell.close()


def test_an_unreadable_mesh_is_logged_and_the_rest_drawn(
    server, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid nothing\n")
    broken = Body("broken", Mesh(bad), np.eye(4))
    with caplog.at_level(logging.WARNING, logger="pbd.view.scene"):
        scene, _, cell = _scene(server, tmp_path, (broken,))
    try:
        names = scene.node_names()
        assert "/obstacles/broken" not in names
        assert "/obstacles/wall" in names and "/obstacles/fixture" in names
        assert "obstacle broken not drawn" in caplog.text
    finally:
        cell.close()
