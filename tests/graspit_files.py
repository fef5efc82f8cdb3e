"""Small GraspIt!-format model files written by the tests (never GraspIt!'s own: GPL).

``write_barrett_like(dir)`` writes a robot with the structure of GraspIt!'s Barrett model
(palm, three chains with the Barrett's DH parameters and transforms, a rigid spread DOF and
three break-away finger DOFs coupled 1:3 to the distal joints, link files with materials,
an approach direction, eigengrasps and virtual contacts) and our own box-shaped link
geometry in Open Inventor ASCII. ``write_box_object(dir)`` writes an object XML.
"""

from __future__ import annotations

from pathlib import Path

ROBOT = """<?xml version="1.0" ?>
<robot type="TestBarrett" DBName="TestBarrett">
    <palm>palm.xml</palm>
    <dof type="r"><defaultVelocity>0.0</defaultVelocity><maxEffort>1</maxEffort></dof>
    <dof type="b"><defaultVelocity>1.0</defaultVelocity><breakAwayTorque>0.5</breakAwayTorque></dof>
    <dof type="b"><defaultVelocity>1.0</defaultVelocity><breakAwayTorque>0.5</breakAwayTorque></dof>
    <dof type="b"><defaultVelocity>1.0</defaultVelocity><breakAwayTorque>0.5</breakAwayTorque></dof>
    <chain>
        <transform><translation>25.0 0 -1.0</translation><rotation>180 y</rotation></transform>
        <joint type="Revolute"><theta>d0+90</theta><d>0</d><a>50</a><alpha>-90</alpha><minValue>0</minValue><maxValue>180</maxValue></joint>
        <joint type="Revolute"><theta>d1+5</theta><d>0</d><a>70</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <joint type="Revolute"><theta>d1*0.333333333+40</theta><d>0</d><a>55</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <link dynamicJointType="Revolute">knuckle.xml</link>
        <link dynamicJointType="Revolute">proximal.xml</link>
        <link dynamicJointType="Revolute">distal.xml</link>
    </chain>
    <chain>
        <transform><translation>-25.0 0 -1.0</translation></transform>
        <joint type="Revolute"><theta>d0+90</theta><d>0</d><a>50</a><alpha>90</alpha><minValue>0</minValue><maxValue>180</maxValue></joint>
        <joint type="Revolute"><theta>d2+5</theta><d>0</d><a>70</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <joint type="Revolute"><theta>d2*0.333333333+40</theta><d>0</d><a>55</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <link dynamicJointType="Revolute">knuckle.xml</link>
        <link dynamicJointType="Revolute">proximal.xml</link>
        <link dynamicJointType="Revolute">distal.xml</link>
    </chain>
    <chain>
        <transform><translation>0 -50.0 -1.0</translation><rotation>-90 y</rotation><rotation>-90 z</rotation></transform>
        <joint type="Revolute"><theta>d3+5</theta><d>0</d><a>70</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <joint type="Revolute"><theta>d3*0.333333333+40</theta><d>0</d><a>55</a><alpha>0</alpha><minValue>0</minValue><maxValue>144</maxValue></joint>
        <link dynamicJointType="Revolute">proximal.xml</link>
        <link dynamicJointType="Revolute">distal.xml</link>
    </chain>
    <approachDirection><referenceLocation>0 0 0</referenceLocation><direction>0 0 1</direction></approachDirection>
    <eigenGrasps>eigen/eigen.xml</eigenGrasps>
    <virtualContacts>virtual/contacts.xml</virtualContacts>
</robot>
"""

EIGEN = """<?xml version="1.0" ?>
<EigenGrasps dimensions="4">
  <EG><EigenValue value="0.5"/><DimVals d0="1.0"/></EG>
  <EG><EigenValue value="0.25"/><DimVals d1="1.0" d2="1.0" d3="1.0"/></EG>
  <ORIGIN><EigenValue value="0.0"/><DimVals d0="1.1" d1="0.8" d2="0.8" d3="0.8"/></ORIGIN>
</EigenGrasps>
"""


def _contact(finger: int, link: int, loc, normal, cof: float) -> str:
    return (
        f"<virtual_contact><finger_number>{finger}</finger_number><link_number>{link}</link_number>"
        f"<location>{loc[0]} {loc[1]} {loc[2]}</location><normal>{normal[0]} {normal[1]} {normal[2]}</normal>"
        f"<sCof>{cof}</sCof></virtual_contact>"
    )


# On our box links' inner faces (link frames, mm): proximal y = 14, distal y = 10.7, palm z = 0.
CONTACTS = (
    [(c, 1, (-35.0, 14.0, 0.0), (0, 1, 0), 0.2) for c in (0, 1)]
    + [(2, 0, (-35.0, 14.0, 0.0), (0, 1, 0), 0.2)]
    + [(c, 2, (-20.0, 10.7, 0.0), (0, 1, 0), 1.0) for c in (0, 1)]
    + [(2, 1, (-20.0, 10.7, 0.0), (0, 1, 0), 1.0)]
    + [(-1, 0, (x, y, 0.0), (0, 0, 1), 0.2) for x in (-20.0, 20.0) for y in (-10.0, 10.0)]
)


def virtual_contacts_xml() -> str:
    body = "".join(_contact(*c) for c in CONTACTS)
    return f'<?xml version="1.0" ?>\n<virtual_contacts><num_contacts>{len(CONTACTS)}</num_contacts>{body}</virtual_contacts>\n'


def box_iv(lo, hi, *, style: str = "indexed") -> str:
    """An axis-aligned box lo..hi (mm) in Open Inventor ASCII: as an IndexedFaceSet of quads,
    a FaceSet of triangles (GraspIt!'s own link files' node), or a Transform + Cube."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    if style == "cube":
        c = [(a + b) / 2 for a, b in zip(lo, hi)]
        return (
            f"#Inventor V2.0 ascii\n# a test box\nSeparator {{\n Material {{ diffuseColor 0.1 0.1 0.1 }}\n"
            f" Transform {{ translation {c[0]} {c[1]} {c[2]} }}\n"
            f" Cube {{ width {x1 - x0} height {y1 - y0} depth {z1 - z0} }}\n}}\n"
        )
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    pts = ",\n      ".join(f"{a} {b} {c}" for a, b, c in v)
    if style == "faceset":
        tris = [(q[0], q[1], q[2]) for q in quads] + [(q[0], q[2], q[3]) for q in quads]
        flat = ",\n      ".join(" ".join(str(x) for x in v[k]) for t in tris for k in t)
        return (
            "#Inventor V2.0 ascii\nSeparator {\n ShapeHints { vertexOrdering COUNTERCLOCKWISE shapeType SOLID }\n"
            f" Coordinate3 {{ point [ {flat} ] }}\n FaceSet {{ numVertices [ {', '.join(['3'] * len(tris))} ] }}\n}}\n"
        )
    idx = ", ".join(", ".join(str(k) for k in q) + ", -1" for q in quads)
    return (
        f"#Inventor V2.0 ascii\nSeparator {{\n Coordinate3 {{ point [ {pts} ] }}\n"
        f" IndexedFaceSet {{ coordIndex [ {idx} ] }}\n}}\n"
    )


def _body(material: str, geometry: str, extra: str = "") -> str:
    return (
        f'<?xml version="1.0" ?>\n<root><material>{material}</material><mass>100</mass>{extra}'
        f'<geometryFile type="Inventor">{geometry}</geometryFile></root>\n'
    )


def write_barrett_like(d: Path, *, materials=("plastic", "wood")) -> Path:
    """The test robot under ``d`` (``d/TestBarrett.xml``, ``d/iv/...``); returns its path."""
    d = Path(d)
    (d / "iv").mkdir(parents=True, exist_ok=True)
    (d / "eigen").mkdir(exist_ok=True)
    (d / "virtual").mkdir(exist_ok=True)
    palm_mat, finger_mat = materials
    # palm plate under the contact face (z = 0), 80 x 50 x 12 mm; clear of the finger bases
    (d / "iv" / "palm.iv").write_text(box_iv((-40, -26, -14), (40, 26, -2), style="indexed"))
    (d / "iv" / "knuckle.iv").write_text(box_iv((-60, -20, -10), (-20, -8, 10), style="cube"))
    (d / "iv" / "proximal.iv").write_text(box_iv((-70, -5, -12), (0, 14, 12), style="faceset"))
    (d / "iv" / "distal.iv").write_text(box_iv((-55, -9, -11), (2, 10.7, 11), style="indexed"))
    (d / "iv" / "palm.xml").write_text(_body(palm_mat, "palm.iv", "<cog>0 0 -8</cog>"))
    for name in ("knuckle", "proximal", "distal"):
        (d / "iv" / f"{name}.xml").write_text(_body(finger_mat, f"{name}.iv"))
    (d / "eigen" / "eigen.xml").write_text(EIGEN)
    (d / "virtual" / "contacts.xml").write_text(virtual_contacts_xml())
    path = d / "TestBarrett.xml"
    path.write_text(ROBOT)
    return path


def write_box_object(
    d: Path,
    *,
    size_mm=(60.0, 60.0, 120.0),
    cog_mm=(0.0, 0.0, 10.0),
    material="glass",
    scaling: float | None = None,
    name: str = "box",
) -> Path:
    """A GraspIt! object XML with an Inventor box centred on the origin (mm)."""
    d = Path(d)
    d.mkdir(parents=True, exist_ok=True)
    h = [s / 2 for s in size_mm]
    (d / f"{name}.iv").write_text(box_iv([-x for x in h], h, style="indexed"))
    extra = f"<cog>{cog_mm[0]} {cog_mm[1]} {cog_mm[2]}</cog>"
    if scaling is not None:
        extra += f"<geometryScaling>{scaling}</geometryScaling>"
    path = d / f"{name}.xml"
    path.write_text(_body(material, f"{name}.iv", extra))
    return path
