"""GraspIt! model files (robot XML, link/object XML, Open Inventor / VRML geometry) and world
files that round-trip the final state. Every file here is written by the tests."""

import json

import numpy as np
import pytest
import trimesh
from graspit_files import box_iv, write_barrett_like, write_box_object
from pfc_rs import graspdb, graspit_io, graspit_models, hands, objects
from pfc_rs.pipeline import GraspObject, Hand, look_at_grasp, simulate


@pytest.fixture
def robot(tmp_path):
    return write_barrett_like(tmp_path / "TestBarrett")


def test_robot_xml_loads_with_graspits_barrett_kinematics(robot):
    h = Hand.load(robot)
    b = Hand.barrett()
    assert h.name == "TestBarrett" and h.num_dofs == 4 and len(h.link_names) == 9
    assert np.allclose(
        h.dof_limits, [[0, np.pi], [0, np.radians(144)], [0, np.radians(144)], [0, np.radians(144)]], atol=1e-12
    )
    assert h._core.dof_closes == [False, True, True, True]  # defaultVelocity 0: the spread is held
    # breakaway: every finger joint after the DOF's first; coupling d1*0.333333333
    joints = h._core.joints
    assert [j[2] for j in joints] == [False, False, True, False, False, True, False, True]
    assert [j[1] for j in joints] == pytest.approx([1, 1, 0.333333333, 1, 1, 0.333333333, 1, 0.333333333], abs=0)
    # the same kinematics as the built-in Barrett (GraspIt!'s): FK agree to the file's ratio rounding
    for dofs in ([0, 0, 0, 0], [np.pi / 2, 0.5, 1.0, 1.5], [np.pi, 2.5, 2.5, 2.5]):
        assert np.allclose(h.fk(dofs), b.fk(dofs), atol=1e-8)
    assert h.link_materials == ["plastic"] + ["wood"] * 8
    assert np.allclose(h._core.approach, [0, 0, 1])


def test_robot_links_are_the_convex_hulls_of_their_inventor_geometry(robot):
    h = Hand.load(robot)
    d = h.to_dict()

    def bounds(link):
        (part,) = link["parts"]
        assert part["shape"] == "convex_hull"
        p = np.asarray(part["points_m"])
        return np.array([p.min(axis=0), p.max(axis=0)])

    # link frames, metres: the FaceSet proximal box, the Transform + Cube knuckle, the palm
    assert np.allclose(bounds(d["chains"][0]["links"][1]), [[-0.070, -0.005, -0.012], [0.0, 0.014, 0.012]], atol=1e-12)
    assert np.allclose(
        bounds(d["chains"][0]["links"][0]), [[-0.060, -0.020, -0.010], [-0.020, -0.008, 0.010]], atol=1e-12
    )
    assert np.allclose(bounds(d["palm"]), [[-0.040, -0.026, -0.014], [0.040, 0.026, -0.002]], atol=1e-12)
    for m in h.link_meshes(np.zeros(8)):
        assert trimesh.Trimesh(m.vertices, m.faces).is_convex


def test_robot_eigengrasps_and_virtual_contacts(robot):
    h = Hand.load(robot)
    d = h.to_dict()
    eg = d["eigengrasps"]
    assert eg["origin"] == [1.1, 0.8, 0.8, 0.8]
    assert np.allclose(eg["directions"][1], np.array([0, 1, 1, 1]) / np.sqrt(3))
    assert eg["amplitude_limits"] == [[-4.0, 4.0], [-4.0, 4.0]]
    vc = d["virtual_contacts"]
    # finger 2 (thumb) link 0 is global link 7; distal links 3, 6, 8; palm 0
    assert sorted(c["link"] for c in vc) == sorted([2, 5, 7, 3, 6, 8, 0, 0, 0, 0])
    assert all(abs(c["point_m"][1] - 0.014) < 1e-12 for c in vc if c["link"] in (2, 5, 7))


def test_robot_simulates_and_plans(robot):
    from pfc_rs import planner

    h = Hand.load(robot)
    obj = GraspObject.from_mesh(
        trimesh.creation.box((0.05, 0.05, 0.1)).apply_translation((0, 0, -0.05)), "box", up=[0, 0, 1]
    )
    r = simulate(h, obj, look_at_grasp([0, 0, 0], [0, 0, 1], standoff_m=0.06, dofs=[0, 0, 0, 0], hand=h))
    assert r.status == "ok" and r.n_contacts > 0
    db = planner.plan(h, obj, n_grasps=1, seed=0, options=planner.EigengraspOptions(max_steps=31_000), quiet=True)
    for g in db:
        assert g.hand == "TestBarrett" and g.metadata[graspdb.HAND_SHA256_KEY] == h.sha256
        assert planner.replay(h, obj, g)["epsilon"] == g.planned_epsilon


def test_robot_errors_name_file_and_element(tmp_path, robot):
    text = robot.read_text()
    robot.write_text(text.replace("<theta>d1+5</theta>", "<theta>q1+5</theta>", 1))
    with pytest.raises(ValueError, match=r"TestBarrett.xml: chain 0 joint 1: <theta>"):
        Hand.load(robot)
    # a prismatic joint's DOF expression is in <d> (test_grippers.py loads one)
    robot.write_text(text.replace('type="Revolute"><theta>d0+90', 'type="Prismatic"><theta>d0+90', 1))
    with pytest.raises(ValueError, match=r"chain 0 joint 0: <d> must be dN"):
        Hand.load(robot)
    robot.write_text(text.replace('type="Revolute"><theta>d0+90', 'type="Universal"><theta>d0+90', 1))
    with pytest.raises(ValueError, match="'Universal': only Revolute and Prismatic"):
        Hand.load(robot)
    robot.write_text(text)
    (robot.parent / "iv" / "distal.iv").write_text(
        "#Inventor V2.0 ascii\nSeparator { NurbsSurface { numUControlPoints 4 } }\n"
    )
    with pytest.raises(ValueError, match=r"distal.iv: node NurbsSurface: not supported"):
        Hand.load(robot)


def test_inventor_nodes(tmp_path):
    p = tmp_path / "scene.iv"
    p.write_text("""#Inventor V2.0 ascii
Separator {
  Separator {
    Translation { translation 10 0 0 }
    Cube { width 2 height 4 depth 6 }
  }
  Separator {
    Transform { translation 0 0 5 rotation 0 0 1 1.5707963267948966 scaleFactor 2 2 2 }
    Cylinder { radius 1 height 2 }
  }
  DEF S Sphere { radius 3 }
  Rotation { rotation 1 0 0 3.141592653589793 }
  Scale { scaleFactor 1 1 0.5 }
  Cone { bottomRadius 1 height 4 }
}
""")
    v, f = graspit_models.read_inventor(p)
    m = trimesh.Trimesh(v, f, process=False)
    parts = m.split(only_watertight=False)
    bounds = sorted([tuple(np.round(x.bounds, 6).ravel()) for x in parts])
    # cube 2 x 4 x 6 at x = 10 (the Translation stays inside its Separator)
    assert (9.0, -2.0, -3.0, 11.0, 2.0, 3.0) in bounds
    # cylinder: axis y turned onto -x by the rotation, scaled 2: x +-2, y,z +-2 around (0, 0, 5)
    cyl = [b for b in bounds if abs(b[2] - 3.0) < 1e-6 and abs(b[5] - 7.0) < 1e-6]
    assert cyl and np.allclose(cyl[0][:2], [-2.0, -2.0], atol=1e-6) and np.allclose(cyl[0][3:5], [2.0, 2.0], atol=1e-6)
    # the sphere radius 3 at the origin, unaffected by the later Rotation / Scale
    assert any(np.allclose(b, (-3, -3, -3, 3, 3, 3), atol=1e-6) for b in bounds)
    # cone height 4 along y, flipped by Rx(pi) (apex at y = -2), then z scaled by 0.5
    cone = [x for x in parts if np.isclose(x.bounds[0, 1], -2.0) and np.isclose(x.bounds[1, 2], 0.5)]
    assert cone and np.isclose(cone[0].vertices[:, 1].min(), -2.0)
    assert np.isclose(cone[0].vertices[np.argmin(cone[0].vertices[:, 1])][0], 0.0)
    for x in parts:
        assert x.is_watertight and x.volume > 0  # outward winding, closed primitives


def test_vrml2_transform_shape_box(tmp_path):
    p = tmp_path / "b.wrl"
    p.write_text("""#VRML V2.0 utf8
Transform { translation 0 1 0 children [
  Shape { appearance Appearance { material Material { diffuseColor 1 0 0 } } geometry Box { size 2 2 2 } }
  Shape { geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0, 1 0 0, 0 1 0 ] } coordIndex [ 0 1 2 -1 ] } }
] }
""")
    v, f = graspit_models.read_geometry(p)
    assert len(f) == 13 and np.allclose(v.min(axis=0), [-1, 0, -1]) and np.allclose(v.max(axis=0), [1, 2, 1])


def test_object_xml_uses_the_files_cog_and_material(tmp_path):
    import pfc_rs
    from conftest import reference_wrenches

    p = write_box_object(tmp_path, size_mm=(30, 30, 60), cog_mm=(0, 0, 10), material="glass", scaling=2.0)
    obj = GraspObject(objects.load_object(p, up=[0, 0, 1]))
    assert obj.material == "glass"
    # geometry in mm scaled by 2: 60 x 60 x 120 mm; CoG (0, 0, 10 mm) from the file, radius from it
    assert np.allclose(obj.loaded.mesh.extents, [0.06, 0.06, 0.12])
    assert np.allclose(obj.center_of_gravity, [0, 0, 0.01], atol=1e-15)
    corner = np.array([0.03, 0.03, -0.06])
    assert obj.max_radius_m == pytest.approx(np.linalg.norm(corner - [0, 0, 0.01]), rel=1e-12)
    # like-for-like with GraspIt!: each contact's friction from the materials (the built-in
    # Barrett's palm is plastic, its fingers wood, as GraspIt!'s files) and 0.2 mm contacts
    b = Hand.barrett()
    g = look_at_grasp([0, 0, 0], [0, 0, 1], standoff_m=0.1, dofs=[0, 0, 0, 0])
    r = simulate(b, obj, g, options={"friction": "materials", "threshold_m": hands.GRASPIT_CONTACT_THRESHOLD_M})
    assert r.status == "ok" and r.raw["contacts"]["gaps_m"].max() <= 2e-4
    mu = {0: hands.friction("plastic", "glass")}
    w = np.concatenate(
        [
            reference_wrenches(
                p_[None],
                n_[None],
                mu.get(int(k), hands.friction("wood", "glass")),
                8,
                obj.center_of_gravity,
                obj.max_radius_m,
            )
            for p_, n_, k in zip(r.contacts["points"], r.contacts["normals"], r.contacts["links"])
        ]
    )
    assert r.epsilon == pytest.approx(pfc_rs.epsilon(w), rel=1e-9, abs=1e-12)
    assert r.epsilon != simulate(b, obj, g, options={"threshold_m": 2e-4}).epsilon  # mu 2.0 differs


def test_final_world_round_trips_breakaway(tmp_path):
    # a record whose thumb broke away: proximal stopped at 0.6 rad, distal closed to 0.45 rad
    fj = [0.2, 0.8, 0.8 / 3, 0.2, 0.9, 0.3, 0.6, 0.45]
    g = graspdb.Grasp(
        grasp_id="g",
        object_id="mug",
        hand="barrett_bh8_280",
        pregrasp_position_m=(0, 0, 0.1),
        pregrasp_quaternion_wxyz=(1, 0, 0, 0),
        pregrasp_dofs=(0.2, 0, 0, 0),
        final_dofs=(0.2, 0.8, 0.9, 0.6),
        final_position_m=(0.001, 0.002, 0.09),
        final_quaternion_wxyz=(0, 1, 0, 0),
        metadata={"final_joints": fj},
    )
    path = tmp_path / "w.xml"
    graspit_io.write_world(path, g, "models/objects/mug.xml", state="final")
    text = path.read_text()
    assert "<fullTransform>(+1.0 +0.0 +0.0 +0.0)[+1000.0 +0.0 +0.0]</fullTransform>" in text  # the object 1 m away
    back = graspit_io.read_world(path)
    # GraspIt!'s state: thumb DOF follows the distal joint (3 x 0.45), proximal in break-away at 0.6
    assert back.pregrasp_dofs[3] == pytest.approx(1.35, abs=1e-12)
    assert back.metadata["graspit_breakaway_values"][3][0] == pytest.approx(0.6, abs=1e-15)
    assert back.metadata["graspit_breakaway_values"][1] == [None, None]
    assert np.allclose(back.metadata["graspit_joints"], fj, atol=1e-12)
    assert np.allclose(back.pregrasp_position_m, g.final_position_m, atol=1e-12)
    assert np.allclose(np.abs(back.pregrasp_quaternion_wxyz), [0, 1, 0, 0], atol=1e-12)
    # without the flags GraspIt! would rebuild the thumb's distal joint from the DOF as 0.6 / 3
    plain = graspit_io.graspit_joint_values(g.final_dofs, [[], [None, None], [None, None], [None, None]])
    assert plain[7] == pytest.approx(0.2) and plain[7] != pytest.approx(fj[7])


def test_box_iv_styles_agree(tmp_path):
    for style in ("indexed", "faceset", "cube"):
        p = tmp_path / f"{style}.iv"
        p.write_text(box_iv((-1, -2, -3), (1, 2, 3), style=style))
        v, f = graspit_models.read_inventor(p)
        m = trimesh.Trimesh(v, f)
        assert np.allclose(m.bounds, [[-1, -2, -3], [1, 2, 3]]) and m.is_watertight
        assert m.volume == pytest.approx(48.0)


def test_cli_plans_and_evaluates_with_a_graspit_robot_and_object(tmp_path, robot, capsys):
    import polars as pl
    from pfc_rs.cli import main

    objs = tmp_path / "objects"
    write_box_object(objs, size_mm=(50, 50, 100), cog_mm=(0, 0, 0), material="glass", name="box")
    db, run = tmp_path / "db.parquet", tmp_path / "run"
    assert (
        main(
            [
                "plan",
                str(objs / "box.xml"),
                "--hand",
                str(robot),
                "--planner",
                "sampling",
                "-k",
                "2",
                "--out",
                str(db),
                "-q",
            ]
        )
        == 0
    )
    grasps = graspdb.read_database(db)
    h = Hand.load(robot)
    assert grasps and all(g.hand == "TestBarrett" and g.metadata[graspdb.HAND_SHA256_KEY] == h.sha256 for g in grasps)
    # another hand is refused, naming the one the grasps were planned with
    assert (
        main(["evaluate", str(db), "--objects", str(objs), "--out", str(run), "--grid", "10", "10", "20", "20", "-q"])
        == 1
    )
    assert "planned with hand 'TestBarrett'" in capsys.readouterr().err
    assert (
        main(
            [
                "evaluate",
                str(db),
                "--objects",
                str(objs),
                "--hand",
                str(robot),
                "--graspit-contacts",
                "--out",
                str(run),
                "--grid",
                "10",
                "10",
                "20",
                "20",
                "-q",
            ]
        )
        == 0
    )
    res = pl.read_parquet(run / "results.parquet")
    assert res.height == len(grasps) and res["p_fc"].is_between(0, 1).all()
    info = json.loads((run / "run.json").read_text())
    assert info["hand"] == "TestBarrett" and info["sim_options"]["friction"] == "materials"
    # a saved copy of the robot is the same hand
    saved = h.save(tmp_path / "robot.json")
    assert (
        main(
            [
                "show",
                grasps[0].grasp_id,
                "--db",
                str(db),
                "--objects",
                str(objs),
                "--hand",
                str(saved),
                "--out",
                str(tmp_path / "g.png"),
            ]
        )
        == 0
    )
