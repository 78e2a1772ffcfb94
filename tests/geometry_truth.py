"""Analytic truth for the solver tests: exact silhouette lines of a cylinder in a rectified stereo rig."""

from __future__ import annotations

import numpy as np

from app.core.vision.solver import EdgeLine


def rectified_rig(f: float = 1500.0, cx: float = 960.0, cy: float = 540.0, baseline: float = 60.0):
    K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    P1 = np.hstack([K, np.zeros((3, 1))])
    P2 = np.hstack([K, K @ np.array([[-baseline], [0.0], [0.0]])])
    return P1, P2


def exact_edges(P: np.ndarray, centre: np.ndarray, axis: np.ndarray, radius: float, y_ref: float = 540.0
                ) -> list[EdgeLine]:
    """The two silhouette lines of the infinite cylinder (centre, axis, radius) seen by camera P."""
    M = P[:, :3]
    C = -np.linalg.solve(M, P[:, 3])
    a = axis / np.linalg.norm(axis)
    w = C - centre
    w_perp = w - (w @ a) * a  # camera centre relative to the axis, in the cross-section
    dist = np.linalg.norm(w_perp)
    u = w_perp / dist
    v = np.cross(a, u)
    alpha = np.arccos(radius / dist)
    edges = []
    for sign in (1.0, -1.0):
        # The tangent point in the cross-section, seen from C.
        p = centre + (w @ a) * a + radius * (np.cos(alpha) * u + sign * np.sin(alpha) * v)
        n = np.cross(a, p - C)
        n /= np.linalg.norm(n)
        line = np.linalg.solve(M.T, n)  # P^T l = pi  =>  M^T l = n
        slope = -line[1] / line[0]
        x_ref = -(line[1] * y_ref + line[2]) / line[0]
        edges.append(EdgeLine(slope, x_ref, y_ref, np.diag([1e-10, 1e-4]), (y_ref - 200, y_ref + 200), 400, 0.0))
    edges.sort(key=lambda e: e.x_ref)
    return edges


def cone_edges(P: np.ndarray, apex: np.ndarray, axis: np.ndarray, half_angle_rad: float, y_ref: float = 540.0,
               noise_px: float = 0.0, rng: np.random.Generator | None = None) -> list[EdgeLine]:
    """The two silhouette lines of the cone (apex, axis: the radius grows along +axis) seen by camera P.

    Each is a plane through the camera centre and the apex whose unit normal n has n . axis = -sin(alpha)
    (pointing out of the cone): two solutions of a rotation about the centre-apex line."""
    M = P[:, :3]
    C = -np.linalg.solve(M, P[:, 3])
    a = axis / np.linalg.norm(axis)
    w = (C - apex) / np.linalg.norm(C - apex)
    e1 = np.cross(w, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(w, e1)
    p, q = e1 @ a, e2 @ a
    phi, t0 = np.arctan2(q, p), np.arccos(-np.sin(half_angle_rad) / np.hypot(p, q))
    edges = []
    for t in (phi + t0, phi - t0):
        n = np.cos(t) * e1 + np.sin(t) * e2
        line = np.linalg.solve(M.T, n)
        slope = -line[1] / line[0]
        x_ref = -(line[1] * y_ref + line[2]) / line[0]
        cov = np.diag([(noise_px * np.sqrt(12) / 400) ** 2 + 1e-14, noise_px**2 + 1e-12])
        if rng is not None and noise_px > 0:
            x_ref += rng.normal(0, noise_px)
            slope += rng.normal(0, noise_px * np.sqrt(12) / 400)
        edges.append(EdgeLine(slope, x_ref, y_ref, cov, (y_ref - 200, y_ref + 200), 400, 0.0))
    edges.sort(key=lambda e: e.x_ref)
    return edges
