"""The shared PyBullet world: pool, gate and props in one headless (DIRECT) client.

Every call passes ``physicsClientId``, so several worlds live in one process (each
worker of the dataset generator and each navigation env owns one).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from gatevision.sim import shell
from gatevision.sim.camera import CameraConfig, gl_list, view_matrix
from gatevision.sim.gate import GateSpec
from gatevision.sim.geometry import Pose
from gatevision.sim.pool import PoolSpec
from gatevision.sim.props import PROPS, prop_parts
from gatevision.sim.shapes import Part

HIDDEN = Pose((0.0, 0.0, -500.0))
"""Where hidden bodies wait: far below the floor, beyond every camera's far plane."""


@dataclass(frozen=True)
class Light:
    """Directional light of PyBullet's TinyRenderer (sun through the surface)."""

    direction: tuple[float, float, float] = (0.2, 0.1, 1.0)
    """Towards the light, world frame (z up)."""
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.55
    diffuse: float = 0.45
    specular: float = 0.05


@dataclass
class Frame:
    """One rendered view at the render size."""

    rgb: np.ndarray
    """uint8 (H, W, 3) as the renderer lit it, before any water."""
    range: np.ndarray
    """float32 (H, W), metres from the camera along each pixel's ray."""
    segmentation: np.ndarray
    """int32 (H, W), body id per pixel (-1: the pool shell or nothing)."""
    shell: np.ndarray | None = None
    """int8 (H, W), the pool-shell surface id per pixel (``shell.SURFACE``, ``FLOOR``, ...;
    -1 where an object is in front)."""
    ray_up: np.ndarray | None = None
    """float32 (H, W), the world-up component of each pixel's unit ray (> 0: looking up)."""
    points: np.ndarray | None = None
    """float32 (H, W, 3), the world point each pixel sees (camera + range * ray)."""


class PoolWorld:
    """A pool with one gate and the distractor props, all static, posed on demand."""

    def __init__(self, pool: PoolSpec | None = None, gate: GateSpec | None = None,
                 props: tuple[str, ...] | None = None, collisions: bool = True) -> None:
        self.pool = pool or PoolSpec()
        self.gate_spec = gate or GateSpec()
        self._collisions = collisions
        self.client = pb.connect(pb.DIRECT)
        self._closed = False
        pb.setGravity(0, 0, 0, physicsClientId=self.client)
        # The pool shell is not a PyBullet body: TinyRenderer would draw collision-only
        # shapes, at a third of the frame rate. It is ray-cast by gatevision.sim.shell and
        # its collisions are analytic planes (PoolSpec).
        self.gate_parts = self.gate_spec.parts()
        self.gate_id = self._body(self.gate_parts, HIDDEN)
        names = tuple(PROPS) if props is None else props
        self.prop_ids = {name: self._body(prop_parts(name), HIDDEN) for name in names}
        self.gate_pose: Pose | None = None

    # -- construction -------------------------------------------------------

    def _shape(self, part: Part, framed: bool) -> tuple[int, int]:
        """Visual and collision shape of a part; ``framed`` bakes the part's offset into the
        shape (for a body's base, whose shape otherwise sits at the body origin)."""
        c = self.client
        frame = Pose.from_matrix(part.position, part.rotation) if framed else Pose((0.0, 0.0, 0.0))
        vkw = dict(rgbaColor=part.rgba, visualFramePosition=frame.position,
                   visualFrameOrientation=frame.quaternion, physicsClientId=c)
        ckw = dict(collisionFramePosition=frame.position, collisionFrameOrientation=frame.quaternion,
                   physicsClientId=c)
        if part.shape == "box":
            half = [s / 2.0 for s in part.size]
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, **vkw)
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, **ckw) if self._collisions else -1
        elif part.shape == "cylinder":
            r, length = part.size
            vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=r, length=length, **vkw)
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=length, **ckw) if self._collisions else -1
        elif part.shape == "sphere":
            vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=part.size[0], **vkw)
            col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=part.size[0], **ckw) if self._collisions else -1
        elif part.shape == "mesh":
            verts = part.vertices.tolist()
            idx = [int(i) for i in part.faces.reshape(-1)]
            vis = pb.createVisualShape(pb.GEOM_MESH, vertices=verts, indices=idx, **vkw)
            col = (pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, indices=idx,
                                           flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, **ckw)
                   if self._collisions else -1)
        else:
            raise ValueError(f"unknown part shape {part.shape!r}")
        if vis < 0:
            raise RuntimeError(f"PyBullet could not create a {part.shape} visual shape")
        return vis, col

    def _body(self, parts: list[Part], pose: Pose) -> int:
        shapes = [self._shape(p, framed=(i == 0)) for i, p in enumerate(parts)]
        links = parts[1:]
        base_vis, base_col = shapes[0]
        n = len(links)
        body = pb.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=base_col,
            baseVisualShapeIndex=base_vis,
            basePosition=pose.position,
            baseOrientation=pose.quaternion,
            baseInertialFramePosition=[0, 0, 0],
            linkMasses=[0.0] * n,
            linkCollisionShapeIndices=[s[1] for s in shapes[1:]],
            linkVisualShapeIndices=[s[0] for s in shapes[1:]],
            linkPositions=[p.position for p in links],
            linkOrientations=[Pose.from_matrix(p.position, p.rotation).quaternion for p in links],
            linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=self.client,
        )
        if body < 0:
            raise RuntimeError("PyBullet could not create a body")
        return body

    # -- posing -------------------------------------------------------------

    def _place(self, body: int, pose: Pose) -> None:
        pb.resetBasePositionAndOrientation(body, pose.position, pose.quaternion, physicsClientId=self.client)

    def set_gate(self, pose: Pose | None) -> None:
        """Place the gate (its frame: origin at the opening's centre), or hide it (None)."""
        self.gate_pose = pose
        self._place(self.gate_id, pose or HIDDEN)

    def set_props(self, poses: dict[str, Pose] | None) -> None:
        """Place the named props; every prop not named is hidden."""
        poses = poses or {}
        unknown = set(poses) - set(self.prop_ids)
        if unknown:
            raise ValueError(f"unknown props {sorted(unknown)}; this world has {sorted(self.prop_ids)}")
        for name, body in self.prop_ids.items():
            self._place(body, poses.get(name, HIDDEN))

    # -- queries (collisions and positions; the env never calls PyBullet itself) --

    def box_probe(self, size: tuple[float, float, float]) -> int:
        """A collision box of full extents ``size`` (x, y, z; m) to test poses with ``touches``."""
        return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[s / 2 for s in size], physicsClientId=self.client)

    def obstacles(self) -> list[int]:
        """Body ids of the gate and the props."""
        return [self.gate_id, *self.prop_ids.values()]

    def obstacle_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (N, 3) and radii (N,) of spheres around each obstacle's placed AABB (over all
        its links), in ``obstacles()`` order: a cheap prefilter for ``touches``."""
        centres, radii = [], []
        for body in self.obstacles():
            lo, hi = pb.getAABB(body, physicsClientId=self.client)
            for link in range(pb.getNumJoints(body, physicsClientId=self.client)):
                llo, lhi = pb.getAABB(body, link, physicsClientId=self.client)
                lo, hi = np.minimum(lo, llo), np.maximum(hi, lhi)
            centres.append((np.asarray(lo) + np.asarray(hi)) / 2)
            radii.append(np.linalg.norm(np.asarray(hi) - np.asarray(lo)) / 2)
        return np.array(centres), np.array(radii)

    def touches(self, probe: int, pose: Pose, bodies) -> bool:
        """Whether the ``probe`` shape at ``pose`` touches (or overlaps) any of ``bodies``."""
        for body in bodies:
            hits = pb.getClosestPoints(bodyA=-1, bodyB=int(body), distance=0.0, collisionShapeA=probe,
                                       collisionShapePositionA=list(pose.position),
                                       collisionShapeOrientationA=pose.quaternion, physicsClientId=self.client)
            if hits:
                return True
        return False

    def body_position(self, body: int) -> np.ndarray:
        """World position of a body's base."""
        pos, _ = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return np.asarray(pos)

    def set_gate_spec(self, spec: GateSpec) -> None:
        """Replace the gate body by one built from ``spec`` (hidden until ``set_gate``): a gate
        family draws a new gate per image. ``gate_id`` changes."""
        pb.removeBody(self.gate_id, physicsClientId=self.client)
        self.gate_spec = spec
        self.gate_parts = spec.parts()
        self.gate_id = self._body(self.gate_parts, HIDDEN)
        self.gate_pose = None

    def gate_corners(self) -> np.ndarray:
        """World corners (8, 3) of the placed gate's 3-D bounding box."""
        if self.gate_pose is None:
            raise ValueError("the gate is hidden: place it with set_gate() first")
        from gatevision.sim.shapes import bounding_corners

        return self.gate_pose.transform(bounding_corners(self.gate_parts))

    # -- rendering ----------------------------------------------------------

    def render(self, camera: Pose, config: CameraConfig, light: Light = Light(), extras: bool = False) -> Frame:
        """Render the camera's view: gate and props with TinyRenderer (CPU, headless), the
        pool shell ray-cast analytically, composited by range. ``extras``: also the shell ids,
        ray directions and world points per pixel (for the light and texture effects; off by
        default, the env's frames need none of them)."""
        w, h = config.render_size
        _, _, rgba, zbuf, seg = pb.getCameraImage(
            w, h,
            viewMatrix=gl_list(view_matrix(camera)),
            projectionMatrix=gl_list(config.projection_matrix),
            lightDirection=list(light.direction),
            lightColor=list(light.color),
            lightDistance=100.0,
            shadow=0,
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        depth = config.linear_depth(np.asarray(zbuf, dtype=np.float32).reshape(h, w))
        segmentation = np.asarray(seg, dtype=np.int32).reshape(h, w)
        obj_range = depth * config.ray_length
        # rays in the world frame, one component at a time (a (N, 3) @ (3, 3) numpy matmul
        # would start BLAS threads that fight the other generator workers for the cores)
        r = camera.matrix
        ux, uy, uz = config.unit_ray_components
        dirs = [cv2.scaleAdd(ux, float(r[k, 0]), cv2.scaleAdd(uy, float(r[k, 1]), uz * np.float32(r[k, 2])))
                for k in range(3)]
        t, ids = shell.raycast(self.pool, np.asarray(camera.position), dirs, shape=(h, w))
        t = np.minimum(t, np.float32(config.far)).reshape(h, w)
        shell_wins = (segmentation < 0) | (t < obj_range)
        lut = np.zeros((256, 1, 3), dtype=np.uint8)
        lut[:shell.N_IDS, 0] = shell.palette(light.direction, light.ambient, light.diffuse)
        ids8 = ids.reshape(h, w).view(np.uint8)
        composite = cv2.LUT(cv2.merge([ids8, ids8, ids8]), lut)
        np.copyto(composite, rgb, where=~shell_wins[..., None])
        rgb = composite
        segmentation = np.where(shell_wins, np.int32(-1), segmentation)
        rng = np.where(shell_wins, t, obj_range)
        if not extras:
            return Frame(rgb=rgb, range=rng, segmentation=segmentation)
        shell_ids = np.where(shell_wins, ids.reshape(h, w), np.int8(-1)).astype(np.int8)
        origin = np.asarray(camera.position, dtype=np.float32)
        points = np.stack([origin[k] + rng * dirs[k].reshape(h, w) for k in range(3)], axis=-1).astype(np.float32)
        return Frame(rgb=rgb, range=rng, segmentation=segmentation, shell=shell_ids, ray_up=dirs[2].reshape(h, w),
                     points=points)

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        if not self._closed:
            self._closed = True
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass

    def __enter__(self) -> "PoolWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.close()
        except Exception:
            pass
