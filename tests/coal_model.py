"""An independent clearance computation: the robot's chain built by Pinocchio from a URDF
written from the robot's numbers (general form), its collision shapes as coal geometries on
Pinocchio's joints, distances by coal (``pin.computeDistance``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

pin = __import__("pinocchio")
coal = __import__("coal")


def _origin(pl: dict[str, Any]) -> str:
    r = np.asarray(pl.get("rotation", np.eye(3)), dtype=float)
    rpy = pin.rpy.matrixToRpy(r)
    xyz = " ".join(repr(float(v)) for v in pl.get("position", [0, 0, 0]))
    return f'<origin xyz="{xyz}" rpy="{" ".join(repr(float(v)) for v in rpy)}"/>'


def _inertial(mass: float, com: Any, inertia: Any) -> str:
    i = np.asarray(inertia, dtype=float).tolist()
    c = " ".join(repr(float(v)) for v in com)
    return (f'<inertial><origin xyz="{c}"/><mass value="{float(mass)!r}"/>'
            f'<inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" '
            f'iyy="{i[1][1]!r}" iyz="{i[1][2]!r}" izz="{i[2][2]!r}"/></inertial>')


def urdf(robot: Any) -> str:
    """The robot's chain (no geometry) as URDF: link k's frame is its general-form frame, the
    root link ``base`` the base frame (origin at the base CoM)."""
    d = robot.to_general().to_dict()
    out = [f'<robot name="check"><link name="base">{_inertial(d["base"]["mass"], [0, 0, 0], d["base"]["inertia"])}</link>']
    mount = pin.SE3(np.asarray(d["mount"].get("rotation", np.eye(3))), np.asarray(d["mount"].get("position", [0, 0, 0])))
    parent = "base"
    for k, j in enumerate(d["joints"]):
        o = j.get("origin", {})
        at = pin.SE3(np.asarray(o.get("rotation", np.eye(3))), np.asarray(o.get("position", [0, 0, 0])))
        if k == 0:
            at = mount * at
        lo, hi = j["limits"]
        name = f"l{k + 1}"
        out.append(f'<joint name="j{k + 1}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
                   f'{_origin({"position": at.translation, "rotation": at.rotation})}'
                   f'<axis xyz="{" ".join(repr(float(v)) for v in j["axis"])}"/>'
                   f'<limit lower="{lo!r}" upper="{hi!r}" effort="1" velocity="1"/></joint>')
        link = j["link"]
        out.append(f'<link name="{name}">{_inertial(link["mass"], link["com"], link["inertia"])}</link>')
        parent = name
    out.append("</robot>")
    return "".join(out)


def _geometry(shape: dict[str, Any]) -> Any:
    kind = shape["type"]
    if kind == "sphere":
        return coal.Sphere(shape["radius"])
    if kind == "capsule":
        return coal.Capsule(shape["radius"], shape["length"])
    if kind == "cylinder":
        return coal.Cylinder(shape["radius"], shape["length"])
    if kind == "box":
        return coal.Box(*shape["size"])
    raise ValueError(kind)


class CoalModel:
    """Pinocchio's model and coal's geometries of a robot; ``distances(q)`` gives the least
    distance of every pair the robot checks, by body names."""

    def __init__(self, robot: Any, folder: Path) -> None:
        path = folder / "check.urdf"
        path.write_text(urdf(robot))
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.geom = pin.GeometryModel()
        d = robot.to_general().to_dict()
        bodies = [("base", d.get("base_shape", []))] + [
            (j["link"].get("name", f"link{k + 1}"), j["link"].get("shapes", [])) for k, j in enumerate(d["joints"])]
        self.parts: dict[str, list[int]] = {}
        for joint, (name, shapes) in enumerate(bodies):
            for i, s in enumerate(shapes):
                o = s.get("origin", {})
                at = pin.SE3(np.asarray(o.get("rotation", np.eye(3))), np.asarray(o.get("position", [0, 0, 0])))
                obj = pin.GeometryObject(f"{name}_{i}", joint, at, _geometry(s))
                self.parts.setdefault(name, []).append(self.geom.addGeometryObject(obj))
        self.pairs = list(robot.checked_pairs)
        self.index = {}
        for a, b in self.pairs:
            for ia in self.parts[a]:
                for ib in self.parts[b]:
                    self.geom.addCollisionPair(pin.CollisionPair(ia, ib))
                    self.index.setdefault((a, b), []).append(len(self.geom.collisionPairs) - 1)
        self.gdata = pin.GeometryData(self.geom)
        # coal's GJK stops at 1e-6 relative by default (measured: 2.8e-6 m off at 2 m).
        for req in self.gdata.distanceRequests:
            req.gjk_tolerance = 1e-12

    def distances(self, q: Any) -> dict[tuple[str, str], float]:
        pin.computeDistances(self.model, self.data, self.geom, self.gdata, np.asarray(q, dtype=float))
        res = self.gdata.distanceResults
        return {pair: min(res[k].min_distance for k in ks) for pair, ks in self.index.items()}
