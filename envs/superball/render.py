"""Cameras for SUPERball: an offscreen image that follows the robot, and the GUI's camera."""

from __future__ import annotations

import numpy as np
import pybullet as p

#: Default image size of ``render_mode="rgb_array"`` (pixels).
DEFAULT_WIDTH, DEFAULT_HEIGHT = 480, 360
#: Camera: distance to the centre of mass (m), yaw and pitch (deg), vertical field of view (deg).
CAMERA_DISTANCE = 5.0
CAMERA_YAW = 0.0  # looks along +y: the heading (+x) runs left to right across the image
CAMERA_PITCH = -25.0
CAMERA_FOV = 60.0
#: m, near and far clipping planes.
CAMERA_NEAR, CAMERA_FAR = 0.05, 50.0


def render_rgb(
    client: int,
    target: np.ndarray,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
) -> np.ndarray:
    """An RGB image (height, width, 3) uint8 of the scene, looking at ``target`` (3,).

    Uses PyBullet's TinyRenderer, so it needs no display or GPU.
    """
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=[float(v) for v in target],
        distance=CAMERA_DISTANCE,
        yaw=CAMERA_YAW,
        pitch=CAMERA_PITCH,
        roll=0.0,
        upAxisIndex=2,
    )
    proj = p.computeProjectionMatrixFOV(
        fov=CAMERA_FOV, aspect=width / height, nearVal=CAMERA_NEAR, farVal=CAMERA_FAR
    )
    _, _, rgba, _, _ = p.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=p.ER_TINY_RENDERER,
        physicsClientId=client,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def follow_camera(client: int, target: np.ndarray) -> None:
    """Point the GUI's camera at ``target`` (3,) with the same view as :func:`render_rgb`."""
    p.resetDebugVisualizerCamera(
        cameraDistance=CAMERA_DISTANCE,
        cameraYaw=CAMERA_YAW,
        cameraPitch=CAMERA_PITCH,
        cameraTargetPosition=[float(v) for v in target],
        physicsClientId=client,
    )
