"""Our engine's one scene builder: disks (free or in clumps), walls and bonds into a rockfill
Scene. A specimen's scene (Specimen.scene) and an engine-neutral case
(rockfill_case_runner.build_scene) are both built here; what each adds on top (a specimen's bond
state and material switch, a case's velocities, engines and dt) stays with it."""
from typing import NamedTuple, Optional, Sequence

import numpy as np

import rockfill as rf


class Wall(NamedTuple):
    """A wall to build: a point on it, its inward unit normal, its material (a rockfill material
    object; walls sharing one object share its material id), and optionally a velocity (m/s)
    and the lateral flag (the side walls, for effect E4)."""
    point: tuple
    normal: tuple
    material: object
    velocity: Optional[tuple] = None
    lateral: bool = False


class BuiltScene(NamedTuple):
    """What build_scene made. disk_of_input[k]: the scene's disk id of input disk k (the engine
    wants a clump's disks consecutive, so they may be reordered); bodies: the body ids;
    disk_material and wall_materials: the material ids; walls: the wall ids, in input order."""
    S: object
    disk_of_input: np.ndarray
    bodies: np.ndarray
    disk_material: int
    wall_materials: list
    walls: list


def box_walls(x0: float, y0: float, x1: float, y1: float, material, lateral: bool = False) -> list:
    """The four walls of the box [x0, x1] x [y0, y1], normals inwards: left, right, bottom, top
    (rockfill.box's order); lateral marks the left and right ones."""
    return [Wall((x0, 0.0), (1.0, 0.0), material, lateral=lateral), Wall((x1, 0.0), (-1.0, 0.0), material, lateral=lateral),
            Wall((0.0, y0), (0.0, 1.0), material), Wall((0.0, y1), (0.0, -1.0), material)]


def build_scene(x, y, r, clump, material, walls: Sequence[Wall], grains=None, bonds=None) -> BuiltScene:
    """A new Scene with the disks (centres x, y, radii r, clump labels: equal labels form one clump,
    < 0 a free disk) of `material`, then the bodies' grains (one per body, in body order:
    clumps in label order, then free disks), the walls, and the bonds (bonds: (a, b), arrays of
    input disk indices). Materials are added first: the disks', then each wall material once."""
    S = rf.Scene()
    disk_material = S.addMaterial(material)
    ids = {}
    for w in walls:
        if id(w.material) not in ids:
            ids[id(w.material)] = S.addMaterial(w.material)
    wall_materials = [ids[id(w.material)] for w in walls]
    x, y, r = (np.asarray(v, dtype=float) for v in (x, y, r))
    labels = np.asarray(clump, dtype=float)
    order = _clump_order(labels)
    bodies = S.addClumps(x[order], y[order], r[order], np.where(labels[order] < 0, -1.0, labels[order]), disk_material)
    disk_of_input = np.empty(len(r), dtype=np.int64)
    disk_of_input[order] = np.arange(len(r))
    if grains is not None:
        S.setGrains(np.asarray(grains, dtype=float))
    wall_ids = [S.addWall(float(w.point[0]), float(w.point[1]), float(w.normal[0]), float(w.normal[1]), m)
                for w, m in zip(walls, wall_materials)]
    for w, wid in zip(walls, wall_ids):
        if w.velocity is not None:
            S.setWallVelocity(wid, float(w.velocity[0]), float(w.velocity[1]))
        if w.lateral:
            S.setWallLateral(wid, True)
    if bonds is not None and len(bonds[0]):
        S.addBonds(disk_of_input[np.asarray(bonds[0], dtype=np.int64)], disk_of_input[np.asarray(bonds[1], dtype=np.int64)])
    return BuiltScene(S, disk_of_input, bodies, disk_material, wall_materials, wall_ids)


def _clump_order(labels):
    """Input order with each clump's disks together, clumps by label, free disks last (the
    identity for disks already in that order, as a specimen's are)."""
    free = np.flatnonzero(labels < 0)
    clumped = np.flatnonzero(labels >= 0)
    clumped = clumped[np.argsort(labels[clumped], kind="stable")]
    return np.concatenate([clumped, free]).astype(np.int64)
