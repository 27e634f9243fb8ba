"""Pinhole camera matrices (numpy, column-vector convention: clip = P @ V @ p) and the fly camera.

Conventions match baker/scene.py Camera and the Mitsuba reference: up is +Y, the field of view
is vertical, aspect = width / height, OpenGL clip space (right-handed eye space looking down -Z,
NDC depth in [-1, 1]). Image row 0 is the top of the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baker.scene import Camera

UP = np.array([0.0, 1.0, 0.0])
MAX_PITCH = math.radians(89.0)  # keeps forward away from UP, where look_at is undefined
NEAR_FRACTION = 1e-4  # near plane as a fraction of the far plane (24-bit depth keeps ~1e-4)
NEAR_RANGE = (1e-3, 0.05)  # metres: bounds of the near plane


def _normalize(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("cannot normalise a zero vector")
    return v / n


@dataclass
class View:
    """What a frame is rendered from: eye position (3,), unit forward (3,), vertical fov."""

    position: np.ndarray
    forward: np.ndarray
    fov_y_deg: float = 60.0

    @classmethod
    def from_camera(cls, cam: Camera) -> View:
        pos = np.asarray(cam.position, np.float64)
        return cls(pos, _normalize(np.asarray(cam.target, np.float64) - pos), float(cam.fov_y_deg))

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward) unit vectors, right-handed with up toward +Y."""
        f = _normalize(np.asarray(self.forward, np.float64))
        r = np.cross(f, UP)
        if np.linalg.norm(r) < 1e-9:
            raise ValueError("view looks straight up or down: its right vector is undefined")
        r = _normalize(r)
        return r, np.cross(r, f), f

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world -> eye."""
        r, u, f = self.basis()
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, -f
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.position, np.float64)
        return m

    def ray_basis(self, aspect: float) -> np.ndarray:
        """(3, 3) columns right*tan(fov_x/2), up*tan(fov_y/2), forward: ray = B @ (ndc_x, ndc_y, 1)."""
        r, u, f = self.basis()
        t = math.tan(math.radians(self.fov_y_deg) / 2)
        return np.stack([r * t * aspect, u * t, f], axis=1)


def look_at(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) view matrix of a camera at `position` looking at `target`, up +Y."""
    pos = np.asarray(position, np.float64)
    return View(pos, _normalize(np.asarray(target, np.float64) - pos)).view_matrix()


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL projection (gluPerspective): eye -Z in [near, far] -> NDC z in [-1, 1]."""
    if not (0 < near < far and aspect > 0 and 0 < fov_y_deg < 180):
        raise ValueError(f"bad projection: fov {fov_y_deg}, aspect {aspect}, near {near}, far {far}")
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def clip_range(position: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    """(near, far) that keep the whole scene box in front of a camera at `position` in range."""
    lo, hi = bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    far = float(np.linalg.norm(corners - position, axis=1).max()) * 1.05 + 0.1
    near = min(max(far * NEAR_FRACTION, NEAR_RANGE[0]), NEAR_RANGE[1])
    return near, far


def pixel_rays(view: View, size: tuple[int, int]) -> np.ndarray:
    """Unit ray directions through the pixel centres: (h, w, 3), row 0 = top of the image."""
    w, h = size
    x = (np.arange(w) + 0.5) / w * 2 - 1
    y = 1 - (np.arange(h) + 0.5) / h * 2  # row 0 at the top: ndc y = +1
    ndc = np.stack(np.broadcast_arrays(x[None, :], y[:, None], np.ones((h, w))), axis=-1)
    rays = ndc @ view.ray_basis(w / h).T
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


@dataclass
class FlyCamera:
    """Free-fly state for walk: yaw about +Y (0 looks down -Z, positive turns right), pitch up."""

    position: np.ndarray
    yaw: float = 0.0  # radians
    pitch: float = 0.0  # radians, |pitch| <= MAX_PITCH
    fov_y_deg: float = 60.0

    @classmethod
    def from_view(cls, view: View) -> FlyCamera:
        f = _normalize(np.asarray(view.forward, np.float64))
        pitch = math.asin(float(np.clip(f[1], -1.0, 1.0)))
        return cls(np.array(view.position, np.float64), math.atan2(f[0], -f[2]),
                   float(np.clip(pitch, -MAX_PITCH, MAX_PITCH)), view.fov_y_deg)

    @property
    def forward(self) -> np.ndarray:
        cp = math.cos(self.pitch)
        return np.array([cp * math.sin(self.yaw), math.sin(self.pitch), -cp * math.cos(self.yaw)])

    def view(self) -> View:
        return View(self.position.copy(), self.forward, self.fov_y_deg)

    def look(self, dx: float, dy: float, radians_per_pixel: float = 0.0025) -> None:
        """Mouse delta in pixels (y down on screen): right turns right, down looks down."""
        self.yaw = (self.yaw + dx * radians_per_pixel) % (2 * math.pi)
        self.pitch = float(np.clip(self.pitch - dy * radians_per_pixel, -MAX_PITCH, MAX_PITCH))

    def move(self, forward: float, right: float, up: float, distance: float) -> None:
        """Move by `distance` metres along the normalised sum of forward/right/world-up inputs."""
        r, _, f = self.view().basis()
        d = forward * f + right * r + up * UP
        n = float(np.linalg.norm(d))
        if n > 1e-9:
            self.position = self.position + d / n * distance


def start_view(scene, camera: str | None = None) -> View:
    """The named camera, else the scene's first, else an overview of the scene box from +z."""
    if camera is not None:
        return View.from_camera(scene.camera(camera))
    if scene.cameras:
        return View.from_camera(scene.cameras[0])
    lo, hi = scene.bounds()
    centre, diag = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    eye = centre + np.array([0.0, 0.25, 1.0]) * max(diag, 1e-3)
    return View(eye, _normalize(centre - eye), 60.0)
