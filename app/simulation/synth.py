"""A ray-cast stereo renderer of bobbins and chessboards, for tests and benchmarks with known truth.

No real bobbin photographs exist here, so the truth comes from rendering. The renderer is honest in the
ways that matter to a silhouette method:

- both eyes are real pinhole cameras with lens distortion and a small rotation between them; every pixel
  is the mean of S x S rays through the *distorted* pixel (exact inverse mapping with ``undistortPoints``
  iterated to convergence), so edges are anti-aliased by true area coverage;
- the package is a finite cylinder with end faces on a longer core tube, shaded Lambertian with ambient
  light (so the limb darkens), and wound with a cross-wound helical texture (the repetitive texture that
  defeats pixel matching);
- a textured background plane, neighbouring bobbins, uneven illumination, optical blur, sensor noise and
  JPEG compression at MJPEG quality.

Coordinates: the left camera frame (x right, y down, z forward), millimetres. Bobbin axes point along +y
(down) unless tilted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.camera import StereoCalibration
from app.core.vision.tone import srgb_levels

FloatArray = NDArray[np.float64]

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-10)


# --------------------------------------------------------------------------------------------------
# Cameras
# --------------------------------------------------------------------------------------------------

def rotation_xyz(rx_deg: float, ry_deg: float, rz_deg: float) -> FloatArray:
    """Rotation matrix R = Rz @ Ry @ Rx for small angles given in degrees."""
    rx, ry, rz = np.radians([rx_deg, ry_deg, rz_deg])
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def hbvcam_truth() -> StereoCalibration:
    """The true parameters of a plausible HBVCAM-4M2214HD-2 unit: 1920x1080 per eye, f ~ 1500 px,
    60 mm baseline, mild barrel distortion, a fraction of a degree between the eyes."""
    M1 = np.array([[1502.0, 0.0, 962.5], [0.0, 1501.0, 538.0], [0.0, 0.0, 1.0]])
    M2 = np.array([[1497.0, 0.0, 955.0], [0.0, 1498.0, 544.5], [0.0, 0.0, 1.0]])
    D1 = np.array([-0.085, 0.11, 0.0004, -0.0003, -0.03])
    D2 = np.array([-0.080, 0.10, -0.0002, 0.0005, -0.025])
    R = rotation_xyz(0.25, -0.4, 0.15)
    T = np.array([-60.05, 0.35, -0.4])
    return StereoCalibration(M1=M1, D1=D1, M2=M2, D2=D2, R=R, T=T, image_size=(1920, 1080))


@dataclass(frozen=True)
class _Eye:
    K: FloatArray
    D: FloatArray
    R_world_from_eye: FloatArray  # rotates eye-frame directions into the left (world) frame
    centre: FloatArray  # eye centre in the world frame


def _eyes(cal: StereoCalibration) -> tuple[_Eye, _Eye]:
    left = _Eye(cal.M1, cal.D1, np.eye(3), np.zeros(3))
    # X_r = R X_l + T  =>  X_l = R^T (X_r - T); the right centre is X_r = 0.
    right = _Eye(cal.M2, cal.D2, cal.R.T, -cal.R.T @ cal.T)
    return left, right


_NORM_CACHE: dict[bytes, FloatArray] = {}


def _normalised_map(eye: _Eye, size: tuple[int, int]) -> FloatArray:
    """(H, W, 2) undistorted normalised coordinates of every integer pixel, exact, cached per camera."""
    key = eye.K.tobytes() + eye.D.tobytes() + bytes(str(size), "ascii")
    if key not in _NORM_CACHE:
        w, h = size
        vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
        pts = np.stack([uu.ravel(), vv.ravel()], axis=-1).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pts, eye.K, eye.D, None, None, None, _UNDISTORT_CRITERIA)
        if len(_NORM_CACHE) > 8:
            _NORM_CACHE.clear()
        _NORM_CACHE[key] = norm.reshape(h, w, 2)
    return _NORM_CACHE[key]


def _rays(eye: _Eye, nmap: FloatArray, u: FloatArray, v: FloatArray) -> FloatArray:
    """World-frame unit ray directions (N, 3) through distorted pixel positions u, v (N,).

    Sub-pixel positions interpolate the exact integer-pixel map bilinearly in float64: the inverse
    distortion is smooth, so over a third of a pixel the interpolation error is far below 1e-4 px.
    """
    h, w = nmap.shape[:2]
    x0 = np.clip(np.floor(u).astype(np.int64), 0, w - 2)
    y0 = np.clip(np.floor(v).astype(np.int64), 0, h - 2)
    fx = (u - x0)[:, None]
    fy = (v - y0)[:, None]
    n = ((1 - fx) * (1 - fy) * nmap[y0, x0] + fx * (1 - fy) * nmap[y0, x0 + 1]
         + (1 - fx) * fy * nmap[y0 + 1, x0] + fx * fy * nmap[y0 + 1, x0 + 1])
    d = np.column_stack([n, np.ones(len(n))]) @ eye.R_world_from_eye.T
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _project(eye: _Eye, pts_world: FloatArray) -> FloatArray:
    """(N, 2) distorted pixel positions of world points (N, 3)."""
    R_eye_from_world = eye.R_world_from_eye.T
    rvec, _ = cv2.Rodrigues(R_eye_from_world)
    tvec = -R_eye_from_world @ eye.centre
    img, _ = cv2.projectPoints(pts_world.reshape(-1, 1, 3), rvec, tvec, eye.K, eye.D)
    return img.reshape(-1, 2)


# --------------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Bobbin:
    """A yarn package on its core tube. ``centre_mm`` is the axis point at the package's mid-height."""

    centre_mm: tuple[float, float, float]
    package_radius_mm: float
    package_height_mm: float
    core_radius_mm: float
    core_length_mm: float  # the whole tube; it shows (core_length - package_height) / 2 at each end
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    yarn_rgb: tuple[float, float, float] = (0.92, 0.90, 0.86)
    core_rgb: tuple[float, float, float] = (0.55, 0.25, 0.15)
    wind_period_mm: float = 7.0
    wind_angle_deg: float = 14.0
    texture_contrast: float = 0.10
    # Half-angle of a conical package (0 = cylinder); the radius grows towards +axis at tan(half_angle).
    cone_half_angle_deg: float = 0.0

    def frame(self) -> tuple[FloatArray, FloatArray]:
        """(origin (3,), R_world_from_local (3, 3)) with local y along the axis."""
        y = np.asarray(self.axis, float)
        y = y / np.linalg.norm(y)
        x = np.cross(y, [0.0, 0.0, 1.0])
        x = x / np.linalg.norm(x)
        z = np.cross(x, y)
        return np.asarray(self.centre_mm, float), np.column_stack([x, y, z])

    def distance_mm(self, camera_centre: FloatArray | None = None) -> float:
        """Perpendicular distance from a camera centre (default: the left one) to the axis line."""
        c = np.zeros(3) if camera_centre is None else camera_centre
        o, Rl = self.frame()
        w = c - o
        a = Rl[:, 1]
        return float(np.linalg.norm(w - (w @ a) * a))


def bobbin_roi(bobbin: Bobbin, cal: StereoCalibration, margin_px: int = 40,
               radius_mm: float | None = None) -> tuple[int, int, int, int]:
    """(x, y, w, h) box in the raw left image around the whole bobbin (package of ``radius_mm``, default its
    own, and the core tube), plus ``margin_px``, clipped to the image: the region a patrol plan gives."""
    o, Rl = bobbin.frame()
    r = bobbin.package_radius_mm if radius_mm is None else radius_mm
    half = max(bobbin.core_length_mm, bobbin.package_height_mm) / 2
    local = np.array([[sx * r, sy * half, sz * r] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    left, _ = _eyes(cal)
    img = _project(left, o + local @ Rl.T)
    width, height = cal.image_size or (1920, 1080)
    x0, y0 = np.maximum(np.floor(img.min(axis=0)) - margin_px, 0).astype(int)
    x1, y1 = np.minimum(np.ceil(img.max(axis=0)) + margin_px, [width - 1, height - 1]).astype(int)
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


@dataclass(frozen=True)
class Scene:
    bobbins: list[Bobbin]
    background_mm: float = 1800.0  # depth of the background plane
    clutter: float = 0.0  # 0 = plain wall (lab), 1 = busy workshop
    light_dir: tuple[float, float, float] = (-0.35, -0.45, -1.0)  # towards the light
    ambient: float = 0.35
    diffuse: float = 0.75
    uneven_light: float = 0.0  # amplitude of a smooth multiplicative light field across the image
    background_rgb: tuple[float, float, float] = (0.45, 0.47, 0.50)
    seed: int = 0
    # Sheen on the yarn (issue 10's harder set): a Blinn-Phong highlight, white, added in linear light on the
    # package's side and end faces: specular * max(n . h, 0) ** shininess, h halfway between the light and the
    # view. 0 (the default) renders as before, bit for bit.
    specular: float = 0.0
    shininess: float = 30.0


@dataclass(frozen=True)
class Imaging:
    """Sensor and stream effects applied after ray casting."""

    supersample: int = 4  # S x S rays in pixels that a surface boundary crosses
    blur_sigma_px: float = 0.7
    noise_sigma: float = 2.0  # grey levels
    jpeg_quality: int | None = 90  # None keeps the lossless render
    # The camera's tone curve, applied after the optical blur (which happens in linear light): "srgb", as
    # UVC cameras deliver, or "linear". Issue 10: rendering without one tied the edge model to this renderer.
    tone_curve: str = "srgb"
    # Conditions of a patrol that the defaults leave out (issue 10's harder set); all off by default.
    motion_blur_px: float = 0.0  # horizontal smear during the exposure (the robot moving along the aisle), px
    sharpen: float = 0.0  # a camera's unsharp mask on the encoded levels (sigma 1.5 px): its amount
    exposure: tuple[float, float] = (1.0, 1.0)  # linear gain of the left and the right eye (auto-exposure apart)


@dataclass
class _Hits:
    t: FloatArray
    rgb: FloatArray
    normal: FloatArray
    ident: NDArray[np.int64]  # which surface: 8 * bobbin index + surface kind; -1 = background

    @classmethod
    def empty(cls, n: int) -> _Hits:
        return cls(np.full(n, np.inf), np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, -1, np.int64))

    def take(self, idx: NDArray[np.int64]) -> _Hits:
        return _Hits(self.t[idx], self.rgb[idx], self.normal[idx], self.ident[idx])

    def put(self, idx: NDArray[np.int64], sub: _Hits) -> None:
        self.t[idx], self.rgb[idx], self.normal[idx], self.ident[idx] = sub.t, sub.rgb, sub.normal, sub.ident


def _hit_cylinder(o_loc: FloatArray, d_loc: FloatArray, radius: float, tan_half: float,
                  y_lo: float, y_hi: float) -> tuple[FloatArray, FloatArray]:
    """Nearest entry into the side of a cylinder or cone (radius(y) = radius + y tan_half), local frame.

    Returns (t (N,), local hit points (N, 3)); t = inf where the ray misses the side within [y_lo, y_hi].
    """
    ox, oy, oz = o_loc[:, 0], o_loc[:, 1], o_loc[:, 2]
    dx, dy, dz = d_loc[:, 0], d_loc[:, 1], d_loc[:, 2]
    k = tan_half
    # x^2 + z^2 = (radius + k y)^2
    a = dx * dx + dz * dz - k * k * dy * dy
    b = 2 * (ox * dx + oz * dz) - 2 * k * dy * (radius + k * oy)
    c = ox * ox + oz * oz - (radius + k * oy) ** 2
    disc = b * b - 4 * a * c
    t = np.full(len(ox), np.inf)
    ok = (disc >= 0) & (np.abs(a) > 1e-12)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t1 = np.where(ok, (-b - sq) / (2 * np.where(ok, a, 1.0)), np.inf)
    y1 = oy + t1 * dy
    with np.errstate(invalid="ignore"):
        good = ok & (t1 > 0) & (y1 >= y_lo) & (y1 <= y_hi) & (radius + k * y1 > 0)
    t[good] = t1[good]
    return t, o_loc + t[:, None] * d_loc


def _hit_cap(o_loc: FloatArray, d_loc: FloatArray, y_cap: float, r_in: float, r_out: float) -> FloatArray:
    t = (y_cap - o_loc[:, 1]) / np.where(np.abs(d_loc[:, 1]) > 1e-12, d_loc[:, 1], 1e-12)
    p = o_loc + t[:, None] * d_loc
    rho = np.hypot(p[:, 0], p[:, 2])
    return np.where((t > 0) & (rho >= r_in) & (rho <= r_out), t, np.inf)


def _shade_bobbin(b: Bobbin, number: int, o: FloatArray, d: FloatArray, hits: _Hits) -> None:
    """Intersect rays (world origin o (3,), directions d (N, 3)) with bobbin b; keep nearer hits."""
    origin, Rl = b.frame()
    o_loc = np.broadcast_to((o - origin) @ Rl, d.shape)
    d_loc = d @ Rl
    h2, c2 = b.package_height_mm / 2, b.core_length_mm / 2
    k = np.tan(np.radians(b.cone_half_angle_deg))
    R0 = b.package_radius_mm
    yarn, core = np.asarray(b.yarn_rgb), np.asarray(b.core_rgb)
    candidates: list[tuple[FloatArray, str]] = []
    t_side, _ = _hit_cylinder(o_loc, d_loc, R0, k, -h2, h2)
    candidates.append((t_side, "side"))
    for sign in (-1.0, 1.0):
        r_cap = R0 + k * sign * h2
        candidates.append((_hit_cap(o_loc, d_loc, sign * h2, b.core_radius_mm, r_cap), f"cap{sign:+.0f}"))
    t_core, _ = _hit_cylinder(o_loc, d_loc, b.core_radius_mm, 0.0, -c2, c2)
    candidates.append((t_core, "core"))
    for sign in (-1.0, 1.0):
        candidates.append((_hit_cap(o_loc, d_loc, sign * c2, 0.0, b.core_radius_mm), f"corecap{sign:+.0f}"))
    for kind_no, (t, kind) in enumerate(candidates):
        closer = t < hits.t
        if not np.any(closer):
            continue
        idx = np.nonzero(closer)[0]
        p = o_loc[idx] + t[idx, None] * d_loc[idx]
        if kind == "side":
            theta = np.arctan2(p[:, 2], p[:, 0])
            n_loc = np.column_stack([p[:, 0], -k * np.hypot(p[:, 0], p[:, 2]), p[:, 2]])
            tan_w = np.tan(np.radians(b.wind_angle_deg))
            arc = theta * R0
            ph1 = (arc + p[:, 1] / tan_w) / b.wind_period_mm
            ph2 = (arc - p[:, 1] / tan_w) / b.wind_period_mm
            tex = 1.0 + b.texture_contrast * 0.5 * (np.cos(2 * np.pi * ph1) + np.cos(2 * np.pi * ph2))
            rgb = yarn[None, :] * tex[:, None]
        elif kind.startswith("cap"):
            n_loc = np.tile([0.0, 1.0 if kind.endswith("+1") else -1.0, 0.0], (len(idx), 1))
            rho = np.hypot(p[:, 0], p[:, 2])
            tex = 0.92 + 0.05 * np.cos(2 * np.pi * rho / 1.3)
            rgb = yarn[None, :] * tex[:, None]
        elif kind == "core":
            n_loc = np.column_stack([p[:, 0], np.zeros(len(idx)), p[:, 2]])
            rgb = np.tile(core, (len(idx), 1))
        else:
            n_loc = np.tile([0.0, 1.0 if kind.endswith("+1") else -1.0, 0.0], (len(idx), 1))
            rgb = np.tile(core * 0.6, (len(idx), 1))
        n_loc = n_loc / np.linalg.norm(n_loc, axis=1, keepdims=True)
        hits.t[idx] = t[idx]
        hits.rgb[idx] = rgb
        hits.normal[idx] = n_loc @ Rl.T
        hits.ident[idx] = 8 * number + kind_no


def _background_texture(scene: Scene) -> tuple[NDArray[np.float32], float, float]:
    """A texture for the background plane: (image (H, W, 3) in [0, 1], mm per texel, half extent mm)."""
    rng = np.random.default_rng(scene.seed + 7919)
    mm_per_px, half = 2.0, 2400.0
    n = int(2 * half / mm_per_px)
    img = np.empty((n, n, 3), np.float32)
    img[:] = np.asarray(scene.background_rgb, np.float32)
    if scene.clutter > 0:
        count = int(260 * scene.clutter)
        for _ in range(count):
            colour = tuple(float(c) for c in rng.uniform(0.08, 0.85, 3))
            x0, y0 = rng.integers(0, n, 2)
            w, h = rng.integers(8, 220, 2)
            if rng.random() < 0.35:  # bars: machine frames, creel posts, cables
                if rng.random() < 0.5:
                    w = rng.integers(3, 14)
                else:
                    h = rng.integers(3, 14)
            cv2.rectangle(img, (int(x0), int(y0)), (int(x0 + w), int(y0 + h)), colour, -1, cv2.LINE_AA)
        for _ in range(int(40 * scene.clutter)):
            colour = tuple(float(c) for c in rng.uniform(0.05, 0.9, 3))
            p0 = tuple(int(v) for v in rng.integers(0, n, 2))
            p1 = tuple(int(v) for v in rng.integers(0, n, 2))
            cv2.line(img, p0, p1, colour, int(rng.integers(1, 5)), cv2.LINE_AA)
        img = cv2.GaussianBlur(img, (0, 0), 1.2)  # the wall is out of focus
    else:
        yy = np.linspace(-1, 1, n, dtype=np.float32)[:, None, None]
        img *= 1.0 + 0.05 * yy
    return img, mm_per_px, half


def _shade_background(scene: Scene, tex: tuple[NDArray[np.float32], float, float], o: FloatArray,
                      d: FloatArray) -> FloatArray:
    img, mm_per_px, half = tex
    t = (scene.background_mm - o[2]) / d[:, 2]
    p = o[None, :] + t[:, None] * d
    # remap wants maps under 32767 rows: lay the N samples out as rows of 4096, padded.
    n, cols = len(p), 4096
    rows = -(-n // cols)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n] = (p[:, 0] + half) / mm_per_px
    my[:n] = (p[:, 1] + half) / mm_per_px
    out = cv2.remap(img, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REFLECT)
    return out.reshape(-1, 3)[:n].astype(np.float64)


def _light_field(scene: Scene, u: FloatArray, v: FloatArray, size: tuple[int, int]) -> FloatArray:
    if scene.uneven_light <= 0:
        return np.ones_like(u)
    w, h = size
    rng = np.random.default_rng(scene.seed + 31)
    ax, ay, ph = rng.uniform(0.6, 1.4), rng.uniform(0.6, 1.4), rng.uniform(0, 2 * np.pi)
    return 1.0 + scene.uneven_light * np.sin(ax * np.pi * u / w + ph) * np.cos(ay * np.pi * v / h)


def _object_boxes(eye: _Eye, scene: Scene, size: tuple[int, int], margin: int = 4
                  ) -> list[tuple[int, int, int, int] | None]:
    """Pixel boxes (x0, y0, x1, y1) that contain each bobbin's image (None: not in view)."""
    boxes: list[tuple[int, int, int, int] | None] = []
    w, h = size
    for b in scene.bobbins:
        origin, Rl = b.frame()
        r = b.package_radius_mm + abs(np.tan(np.radians(b.cone_half_angle_deg))) * b.package_height_mm / 2
        hh = max(b.package_height_mm, b.core_length_mm) / 2
        corners = np.array([[sx * r, sy * hh, sz * r] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        world = origin + corners @ Rl.T
        if np.any((world - eye.centre) @ eye.R_world_from_eye[:, 2] <= 1.0):
            boxes.append(None)  # behind the camera
            continue
        px = _project(eye, world)
        x0, y0 = np.floor(px.min(axis=0)).astype(int) - margin
        x1, y1 = np.ceil(px.max(axis=0)).astype(int) + margin
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        boxes.append((int(x0), int(y0), int(x1), int(y1)) if x1 > x0 and y1 > y0 else None)
    return boxes


def _trace(scene: Scene, eye: _Eye, d: FloatArray, members: list[NDArray[np.int64]]) -> _Hits:
    hits = _Hits.empty(len(d))
    for number, (b, idx) in enumerate(zip(scene.bobbins, members, strict=True)):
        if len(idx):
            sub = hits.take(idx)
            _shade_bobbin(b, number, eye.centre, d[idx], sub)
            hits.put(idx, sub)
    return hits


def _colour(scene: Scene, tex: tuple[NDArray[np.float32], float, float], eye: _Eye, d: FloatArray,
            hits: _Hits, light: FloatArray) -> FloatArray:
    col = _shade_background(scene, tex, eye.centre, d)
    hit = np.isfinite(hits.t)
    lam = np.clip(hits.normal[hit] @ light, 0.0, None)
    col[hit] = hits.rgb[hit] * (scene.ambient + scene.diffuse * lam)[:, None]
    if scene.specular > 0:
        yarn = hit & (hits.ident % 8 <= 2)  # the package's side and its two end faces (``_shade_bobbin``'s order)
        half = light[None, :] - d[yarn]
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        sheen = np.clip(np.einsum("ij,ij->i", hits.normal[yarn], half), 0.0, None) ** scene.shininess
        col[yarn] += scene.specular * sheen[:, None]
    return col


def _members(boxes: list[tuple[int, int, int, int] | None], xs: NDArray[np.int64], ys: NDArray[np.int64]
             ) -> list[NDArray[np.int64]]:
    out = []
    for box in boxes:
        if box is None:
            out.append(np.zeros(0, np.int64))
        else:
            x0, y0, x1, y1 = box
            out.append(np.nonzero((xs >= x0) & (xs < x1) & (ys >= y0) & (ys < y1))[0])
    return out


def _render_eye(eye: _Eye, scene: Scene, imaging: Imaging, size: tuple[int, int],
                tex: tuple[NDArray[np.float32], float, float], rng: np.random.Generator) -> FloatArray:
    """Ray-cast one eye. Pixels where a surface boundary passes get S x S stratified, jittered rays
    (jitter turns the coverage quantisation into noise that averages out along an edge instead of a
    bias); all other pixels, one ray through the centre."""
    w, h = size
    light = np.asarray(scene.light_dir, float)
    light = light / np.linalg.norm(light)
    nmap = _normalised_map(eye, size)
    d = np.concatenate([nmap.reshape(-1, 2), np.ones((h * w, 1))], axis=1) @ eye.R_world_from_eye.T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    boxes = _object_boxes(eye, scene, size)
    mask = np.zeros((h, w), bool)
    for box in boxes:
        if box is not None:
            x0, y0, x1, y1 = box
            mask[y0:y1, x0:x1] = True
    flat = np.nonzero(mask.ravel())[0]
    ys, xs = np.divmod(flat, w)
    hits = _trace(scene, eye, d[flat], _members(boxes, xs, ys))
    img = _shade_background(scene, tex, eye.centre, d)
    img[flat] = _colour(scene, tex, eye, d[flat], hits, light)
    img = img.reshape(h, w, 3)
    ident = np.full((h, w), -2.0, np.float32)  # float: cv2 morphology has no int32 kernel
    ident[ys, xs] = hits.ident
    boundary = (cv2.dilate(ident, np.ones((3, 3), np.uint8)) != cv2.erode(ident, np.ones((3, 3), np.uint8)))
    by, bx = np.nonzero(boundary & mask)
    if len(by):
        members = _members(boxes, bx, by)
        s = imaging.supersample
        acc = np.zeros((len(by), 3))
        for sy in range(s):
            for sx in range(s):
                u = bx - 0.5 + (sx + rng.random(len(bx))) / s
                v = by - 0.5 + (sy + rng.random(len(by))) / s
                dd = _rays(eye, nmap, u, v)
                acc += _colour(scene, tex, eye, dd, _trace(scene, eye, dd, members), light)
        img[by, bx] = acc / (s * s)
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    img *= _light_field(scene, uu, vv, size)[..., None]
    return img


def _finish(img: FloatArray, imaging: Imaging, rng: np.random.Generator, eye: int = 0) -> NDArray[np.uint8]:
    """Optics and sensor in linear light (blur, motion smear, the eye's exposure), then the tone curve, the
    camera's sharpening on the encoded levels, noise and JPEG."""
    out = img
    if imaging.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), imaging.blur_sigma_px)
    if imaging.motion_blur_px > 0:
        # A box ``motion_blur_px`` long centred on the mid-exposure position: an odd number of taps, so that the
        # kernel has a centre (an odd length L: L taps; an even one: L + 1 taps with half weight at the ends).
        length = max(round(imaging.motion_blur_px), 1)
        kernel = np.ones((1, length if length % 2 else length + 1))
        if length % 2 == 0:
            kernel[0, [0, -1]] = 0.5
        out = cv2.filter2D(out, -1, kernel / length, borderType=cv2.BORDER_REFLECT)
    if imaging.exposure[eye] != 1.0:
        out = out * imaging.exposure[eye]
    if imaging.tone_curve == "srgb":
        out = srgb_levels(out)
    elif imaging.tone_curve == "linear":
        out = np.clip(out, 0.0, 1.0) * 255.0
    else:
        raise ValueError(f"unknown tone curve {imaging.tone_curve!r}; expected 'srgb' or 'linear'")
    if imaging.sharpen > 0:
        out = np.clip(out + imaging.sharpen * (out - cv2.GaussianBlur(out, (0, 0), 1.5)), 0.0, 255.0)
    if imaging.noise_sigma > 0:
        out = out + rng.normal(0.0, imaging.noise_sigma, out.shape)
    bgr = np.clip(out[..., ::-1], 0, 255).round().astype(np.uint8)
    if imaging.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(imaging.jpeg_quality)])
        assert ok
        decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        assert decoded is not None
        return np.asarray(decoded, np.uint8)
    return bgr


@dataclass(frozen=True)
class StereoRender:
    left: NDArray[np.uint8]
    right: NDArray[np.uint8]
    truth: list[Bobbin] = field(default_factory=list)

    def side_by_side(self) -> NDArray[np.uint8]:
        return np.hstack([self.left, self.right])


def render_stereo(cal: StereoCalibration, scene: Scene, imaging: Imaging | None = None) -> StereoRender:
    """Render the scene in both eyes of the (true) calibration ``cal``; images are BGR uint8."""
    imaging = imaging or Imaging()
    assert cal.image_size is not None
    size = cal.image_size
    tex = _background_texture(scene)
    rng = np.random.default_rng(scene.seed)
    left_eye, right_eye = _eyes(cal)
    left = _finish(_render_eye(left_eye, scene, imaging, size, tex, rng), imaging, rng)
    right = _finish(_render_eye(right_eye, scene, imaging, size, tex, rng), imaging, rng, eye=1)
    return StereoRender(left, right, list(scene.bobbins))


# --------------------------------------------------------------------------------------------------
# Chessboards for calibration
# --------------------------------------------------------------------------------------------------

def _render_board_eye(eye: _Eye, size: tuple[int, int], R_board: FloatArray, t_board: FloatArray,
                      board: tuple[int, int], square_mm: float, supersample: int) -> FloatArray:
    w, h = size
    cols, rows = board
    # Squares: (cols+1) x (rows+1), on white paper one square wider all round, on a grey wall.
    normal = R_board[:, 2]
    nmap = _normalised_map(eye, size)
    img = np.full((h, w), 0.3)
    corners = np.array([[x, y, 0.0] for x in (-2, cols + 1) for y in (-2, rows + 1)]) * square_mm
    px = _project(eye, t_board + corners @ R_board.T)
    x0, y0 = np.maximum(np.floor(px.min(axis=0)).astype(int) - 3, 0)
    x1, y1 = np.minimum(np.ceil(px.max(axis=0)).astype(int) + 3, [w, h])
    if x1 <= x0 or y1 <= y0:
        return img
    vv, uu = np.mgrid[y0:y1, x0:x1].astype(np.float64)
    acc = np.zeros(uu.size)
    offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
    for oy in offsets:
        for ox in offsets:
            d = _rays(eye, nmap, (uu + ox).ravel(), (vv + oy).ravel())
            t = ((t_board - eye.centre) @ normal) / (d @ normal)
            p = eye.centre[None, :] + t[:, None] * d
            q = (p - t_board) @ R_board  # board coordinates, mm; the first inner corner at (0, 0)
            i = np.floor(q[:, 0] / square_mm + 1.0)
            j = np.floor(q[:, 1] / square_mm + 1.0)
            inside = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows)
            paper = (i >= -1) & (i <= cols + 1) & (j >= -1) & (j <= rows + 1) & (t > 0)
            black = inside & ((i + j) % 2 == 0)
            val = np.where(paper, 0.9, 0.3)
            val = np.where(black, 0.08, val)
            acc += val
    img[y0:y1, x0:x1] = (acc / supersample**2).reshape(y1 - y0, x1 - x0)
    return img


def chessboard_poses(n: int, seed: int = 0, distance_mm: tuple[float, float] = (450.0, 800.0),
                     board: tuple[int, int] = (9, 6), square_mm: float = 25.0
                     ) -> list[tuple[FloatArray, FloatArray]]:
    """``n`` varied board poses (R_world_from_board, board origin) in front of the left camera."""
    rng = np.random.default_rng(seed)
    poses = []
    bw, bh = (board[0] - 1) * square_mm, (board[1] - 1) * square_mm
    for _ in range(n):
        z = rng.uniform(*distance_mm)
        R = rotation_xyz(rng.uniform(-35, 35), rng.uniform(-35, 35), rng.uniform(-20, 20))
        # Put the board centre somewhere in the common field of view.
        cx = rng.uniform(-0.35, 0.35) * z * 0.64 + 30.0
        cy = rng.uniform(-0.3, 0.3) * z * 0.36
        centre = np.array([cx, cy, z])
        origin = centre - R @ np.array([bw / 2, bh / 2, 0.0])
        poses.append((R, origin))
    return poses


def render_chessboard_pair(cal: StereoCalibration, R_board: FloatArray, t_board: FloatArray,
                           board: tuple[int, int] = (9, 6), square_mm: float = 25.0,
                           imaging: Imaging | None = None, seed: int = 0
                           ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """A stereo pair of a chessboard with ``board`` inner corners at pose (R_board, t_board)."""
    imaging = imaging or Imaging(supersample=2)
    assert cal.image_size is not None
    rng = np.random.default_rng(seed)
    out = []
    for eye in _eyes(cal):
        grey = _render_board_eye(eye, cal.image_size, R_board, t_board, board, square_mm, imaging.supersample)
        out.append(_finish(np.repeat(grey[..., None], 3, axis=2), imaging, rng))
    return out[0], out[1]


def demo_scene(seed: int = 1) -> Scene:
    """One creel column of two stacked bobbins at about 620 mm, a neighbouring column at the left edge,
    a busy workshop behind: what the patrol camera sees at one stop."""
    rng = np.random.default_rng(seed)
    z = 620.0 + rng.uniform(-20, 20)
    pitch, height, core_len = 200.0, 140.0, 180.0
    bobbins = [
        Bobbin((15.0, -pitch / 2, z), float(rng.uniform(45, 75)), height, 19.0, core_len),
        Bobbin((15.0, pitch / 2, z), float(rng.uniform(30, 75)), height, 19.0, core_len,
               yarn_rgb=(0.78, 0.86, 0.95)),
        Bobbin((-330.0, -pitch / 2, z + 10), float(rng.uniform(50, 80)), height, 19.0, core_len),
    ]
    return Scene(bobbins=bobbins, clutter=0.6, uneven_light=0.15, seed=seed)


def bench_scene(kind: str, radius_mm: float, distance_mm: float, seed: int, tilt_deg: tuple[float, float] = (0, 0)
                ) -> tuple[Scene, Imaging]:
    """One scene of the Table 1 benchmark: a bobbin of ``radius_mm`` whose axis is ``distance_mm`` from
    the left camera, in a 'lab' (plain wall, even light, one bobbin) or a 'workshop' (clutter, uneven
    light, a stacked bobbin above or below and neighbours left and right, stronger JPEG).

    ``tilt_deg``: (pitch, roll) of the bobbin axes relative to the camera, degrees.
    """
    if kind not in ("lab", "workshop"):
        raise ValueError(f"kind must be 'lab' or 'workshop', not {kind!r}")
    rng = np.random.default_rng(seed)
    ax = rotation_xyz(tilt_deg[0], 0.0, tilt_deg[1]) @ np.array([0.0, 1.0, 0.0])
    axis = (float(ax[0]), float(ax[1]), float(ax[2]))
    # Keep the whole bobbin in view: the package and core stubs fit the vertical field at this distance.
    half_view_mm = 0.5 * 1080 / 1500.0 * distance_mm
    height = float(min(rng.uniform(140, 200), 2 * half_view_mm - 120))
    stub = float(min(25.0, max(12.0, half_view_mm - height / 2 - 25)))
    core = float(rng.uniform(16, 24))
    x = float(rng.uniform(-0.15, 0.15) * distance_mm * 0.64 + 30.0)
    y = float(rng.uniform(-0.2, 0.2) * (half_view_mm - height / 2 - stub))
    colours = [(0.92, 0.90, 0.86), (0.78, 0.86, 0.95), (0.95, 0.85, 0.70), (0.85, 0.92, 0.80)]
    main = Bobbin((x, y, distance_mm), radius_mm, height, core, height + 2 * stub, axis=axis,
                  yarn_rgb=colours[int(rng.integers(len(colours)))],
                  wind_period_mm=float(rng.uniform(5, 9)), wind_angle_deg=float(rng.uniform(10, 18)))
    bobbins = [main]
    if kind == "lab":
        scene = Scene(bobbins=bobbins, clutter=0.0, uneven_light=0.0, seed=seed,
                      background_rgb=(0.40, 0.42, 0.45))
        return scene, Imaging(noise_sigma=1.5, jpeg_quality=95)
    pitch = height + 2 * stub + 20.0
    side = 1.0 if rng.random() < 0.5 else -1.0
    bobbins.append(Bobbin((x, y + side * pitch, distance_mm), float(rng.uniform(35, 115)), height, core,
                          height + 2 * stub, axis=axis, yarn_rgb=colours[int(rng.integers(len(colours)))]))
    spacing = 2 * 115.0 + 60.0
    for dx in (-spacing, spacing):
        bobbins.append(Bobbin((x + dx, y, distance_mm + float(rng.uniform(-30, 30))), float(rng.uniform(35, 115)),
                              height, core, height + 2 * stub, axis=axis,
                              yarn_rgb=colours[int(rng.integers(len(colours)))]))
    scene = Scene(bobbins=bobbins, clutter=float(rng.uniform(0.5, 1.0)), uneven_light=float(rng.uniform(0.1, 0.25)),
                  seed=seed, background_mm=float(rng.uniform(1500, 2500)))
    return scene, Imaging(noise_sigma=2.5, jpeg_quality=85)
