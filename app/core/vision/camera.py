"""The stereo camera model: calibration parameters, rectification and the calibration file format.

Conventions (the same as OpenCV's ``stereo_calib`` sample, whose file layout we read and write):

- ``M1, M2``: 3x3 intrinsic matrices of the left and right eye, pixels.
- ``D1, D2``: distortion coefficients, 4, 5, 8, 12 or 14 of them (OpenCV's order k1 k2 p1 p2 [k3 [k4 k5 k6
  [s1 s2 s3 s4 [tau_x tau_y]]]]).
- ``R, T``: rotation and translation that map left-camera coordinates to right-camera coordinates,
  ``X_r = R @ X_l + T``, with ``T`` in millimetres.
- ``R1, R2, P1, P2, Q``: the rectification of ``cv2.stereoRectify``; computed when the file lacks them.
- ``Eye``: one eye's share of all that (``calib.eye("left")``): what every stage that maps points between an
  eye's raw image and its rectified frame needs, passed as one object rather than four matrices.

The rectified left frame ("rect" below) is the left camera frame rotated by ``R1``; every 3-D result is
reported back in the (unrectified) left camera frame, which is what ``center_mm`` means.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from app.core.vision.errors import CalibrationError, InputError

FloatArray = NDArray[np.float64]

ALLOWED_DISTORTION_LENGTHS = (4, 5, 8, 12, 14)


@dataclass(frozen=True)
class Rectification:
    """Output of ``cv2.stereoRectify`` (alpha=0, zero disparity at infinity).

    R1, R2: (3, 3) rotations from each camera frame to its rectified frame.
    P1, P2: (3, 4) projections in the rectified frames; ``P2[0, 3] = f * Tx`` with ``Tx < 0`` mm.
    Q: (4, 4) disparity-to-depth matrix.
    """

    R1: FloatArray
    R2: FloatArray
    P1: FloatArray
    P2: FloatArray
    Q: FloatArray

    @property
    def focal_px(self) -> float:
        return float(self.P1[0, 0])

    @property
    def baseline_mm(self) -> float:
        return float(-self.P2[0, 3] / self.P2[0, 0])


@dataclass(frozen=True)
class StereoCalibration:
    """Intrinsics and extrinsics of one stereo camera (see the module docstring for conventions)."""

    M1: FloatArray
    D1: FloatArray
    M2: FloatArray
    D2: FloatArray
    R: FloatArray
    T: FloatArray
    image_size: tuple[int, int] | None  # (width, height) of one eye; None when the file does not say
    rms_px: float | None = None
    rectification: Rectification | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for name in ("M1", "M2", "R"):
            if np.asarray(getattr(self, name)).shape != (3, 3):
                raise CalibrationError(f"calibration key {name} must be a 3x3 matrix")
        if np.asarray(self.T).size != 3:
            raise CalibrationError("calibration key T must have 3 elements (millimetres)")
        for name in ("D1", "D2"):
            n = np.asarray(getattr(self, name)).size
            if n not in ALLOWED_DISTORTION_LENGTHS:
                raise CalibrationError(
                    f"calibration key {name} has {n} coefficients; expected one of {ALLOWED_DISTORTION_LENGTHS}"
                )
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6):
            raise CalibrationError("calibration key R is not a rotation matrix")
        if float(np.linalg.norm(self.T)) <= 0:
            raise CalibrationError("calibration key T is zero: the two eyes cannot share one centre")

    @property
    def baseline_mm(self) -> float:
        return float(np.linalg.norm(self.T))

    def with_image_size(self, image_size: tuple[int, int]) -> StereoCalibration:
        return replace(self, image_size=image_size, rectification=None)

    def rectified(self) -> StereoCalibration:
        """Return a copy that carries its rectification, computing it once if absent."""
        if self.rectification is not None:
            return self
        if self.image_size is None:
            raise CalibrationError("calibration has no image_width/image_height; cannot rectify")
        R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
            self.M1, self.D1, self.M2, self.D2, self.image_size, self.R, self.T.reshape(3, 1),
            flags=cv2.CALIB_ZERO_DISPARITY, alpha=0,
        )
        rect = Rectification(R1=R1, R2=R2, P1=P1, P2=P2, Q=Q)
        return replace(self, rectification=rect)

    @property
    def rect(self) -> Rectification:
        if self.rectification is None:
            raise CalibrationError("calibration is not rectified; call rectified() first")
        return self.rectification

    def eye(self, name: str) -> Eye:
        """The ``"left"`` or ``"right"`` eye, with its rectification (the calibration must be rectified)."""
        rect = self.rect
        if name == "left":
            return Eye("left", self.M1, self.D1, np.zeros(3), np.zeros(3), rect.R1, rect.P1)
        if name == "right":
            return Eye("right", self.M2, self.D2, cv2.Rodrigues(np.asarray(self.R, np.float64))[0].ravel(),
                       np.asarray(self.T, np.float64).ravel(), rect.R2, rect.P2)
        raise ValueError(f"an eye is 'left' or 'right', not {name!r}")

    def eyes(self) -> tuple[Eye, Eye]:
        """(left, right)."""
        return self.eye("left"), self.eye("right")


UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-10)


@dataclass(frozen=True)
class Eye:
    """One eye of a rectified rig: its name (``"left"``, ``"right"``, as traces label it), intrinsics ``M``
    (3, 3), distortion ``D``, the pose of the left camera frame in this eye (``rvec``, ``tvec``: Rodrigues
    vector and mm; zero for the left eye) and its rectification ``R`` (3, 3), ``P`` (3, 4)."""

    name: str
    M: FloatArray
    D: FloatArray
    rvec: FloatArray
    tvec: FloatArray
    R: FloatArray
    P: FloatArray

    @property
    def centre_mm(self) -> FloatArray:
        """The optical centre in the left camera frame."""
        rot = cv2.Rodrigues(self.rvec)[0]
        return np.asarray(-rot.T @ self.tvec, np.float64)

    def rectify(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Raw pixel points (n,) to rectified pixel coordinates (exact: ``cv2.undistortPoints`` iterated to
        convergence, so that no resampling blur and no distortion residue reaches a silhouette line)."""
        pts = np.column_stack([x, y]).reshape(-1, 1, 2).astype(np.float64)
        out = cv2.undistortPoints(pts, self.M, self.D, None, self.R, self.P, UNDISTORT_CRITERIA).reshape(-1, 2)
        return out[:, 0], out[:, 1]

    def project(self, pts: FloatArray) -> FloatArray:
        """Points (..., 3) of the left camera frame to raw pixels (..., 2) of this eye (distortion included)."""
        pts = np.asarray(pts, np.float64)
        uv = cv2.projectPoints(pts.reshape(-1, 1, 3), self.rvec, self.tvec, self.M, self.D)[0]
        return np.asarray(uv.reshape(*pts.shape[:-1], 2), np.float64)

    def unrectify(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Rectified pixel points (n,) back to the raw image (the inverse of ``rectify``)."""
        rays = np.linalg.solve(self.P[:, :3], np.vstack([x, y, np.ones_like(x)])).T @ self.R  # R^T r, row-wise
        uv = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.M, self.D)[0].reshape(-1, 2)
        return uv[:, 0], uv[:, 1]


# --------------------------------------------------------------------------------------------------
# File format
# --------------------------------------------------------------------------------------------------

def _read_mat(fs: cv2.FileStorage, key: str) -> FloatArray | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    mat = node.mat()
    if mat is None:
        raise CalibrationError(f"calibration key {key} is not an OpenCV matrix")
    return np.asarray(mat, dtype=np.float64)


def _read_int(fs: cv2.FileStorage, key: str) -> int | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    return int(node.real())


def _open(path: Path) -> cv2.FileStorage:
    if not path.is_file():
        raise CalibrationError(f"calibration file not found: {path}")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # OpenCV 5.x: SystemError for a file it cannot parse
        raise CalibrationError(f"calibration file {path.name} is not OpenCV FileStorage YAML "
                               f"({_opencv_reason(exc)})") from None
    if not fs.isOpened():
        raise CalibrationError(f"calibration file {path} could not be opened as OpenCV FileStorage")
    return fs


def _opencv_reason(exc: BaseException) -> str:
    """OpenCV's own words from an error, without its source path: 'Only collections as YAML streams ...'."""
    cause = exc.__cause__ or exc.__context__ or exc
    text = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
    return text.split(" error: ", 1)[-1][:200]


def _read_file(path: Path) -> tuple[dict[str, FloatArray], dict[str, int], float | None]:
    """The calibration keys found in one FileStorage file. OpenCV answers a file it cannot parse with
    cv2.error or, in 5.x, a SystemError from the constructor; both are a CalibrationError here."""
    fs = _open(path)
    values: dict[str, FloatArray] = {}
    sizes: dict[str, int] = {}
    rms: float | None = None
    try:
        for key in ("M1", "D1", "M2", "D2", "R", "T", "R1", "R2", "P1", "P2", "Q"):
            mat = _read_mat(fs, key)
            if mat is not None:
                values[key] = mat
        for key in ("image_width", "image_height"):
            val = _read_int(fs, key)
            if val is not None:
                sizes[key] = val
        rms_node = fs.getNode("rms_px")
        if not rms_node.empty():
            rms = float(rms_node.real())
    except (cv2.error, SystemError, ValueError, TypeError) as exc:
        raise CalibrationError(f"calibration file {path.name} is not OpenCV FileStorage YAML of a stereo "
                               f"calibration ({_opencv_reason(exc)})") from None
    finally:
        fs.release()
    return values, sizes, rms


# Shapes of the stereo_calib keys: a distortion vector has 4, 5, 8, 12 or 14 coefficients (OpenCV's models).
_SHAPES = {"M1": (3, 3), "M2": (3, 3), "R": (3, 3), "R1": (3, 3), "R2": (3, 3), "P1": (3, 4), "P2": (3, 4),
           "Q": (4, 4)}
_SIZES = {"D1": (4, 5, 8, 12, 14), "D2": (4, 5, 8, 12, 14), "T": (3,)}


def _check_shapes(values: dict[str, FloatArray | None], where: str) -> None:
    """Every matrix of the right shape and finite: a wrong one would fail deep inside OpenCV later."""
    for key, mat in values.items():
        if mat is None:
            continue
        if key in _SHAPES and mat.shape != _SHAPES[key]:
            raise CalibrationError(f"calibration {where}: {key} is {mat.shape[0]}x{mat.shape[1] if mat.ndim > 1 else 1}"
                                   f", needs {_SHAPES[key][0]}x{_SHAPES[key][1]}")
        if key in _SIZES and mat.size not in _SIZES[key]:
            raise CalibrationError(f"calibration {where}: {key} has {mat.size} values, needs "
                                   f"{' or '.join(str(n) for n in _SIZES[key])}")
        if not np.all(np.isfinite(mat)):
            raise CalibrationError(f"calibration {where}: {key} holds a value that is not finite")


def load_calibration(path: str | Path, extrinsics: str | Path | None = None) -> StereoCalibration:
    """Read a calibration in the ``stereo_calib`` layout, from one file or an intrinsics+extrinsics pair.

    ``path`` may also be a directory holding ``intrinsics.yml`` and ``extrinsics.yml``.
    """
    path = Path(path)
    extr: Path | None
    if path.is_dir():
        intr, extr = path / "intrinsics.yml", path / "extrinsics.yml"
    else:
        intr, extr = path, Path(extrinsics) if extrinsics is not None else None
    values: dict[str, FloatArray | None] = {}
    sizes: dict[str, int | None] = {}
    rms: float | None = None
    for p in [intr] + ([extr] if extr is not None else []):
        found_values, found_sizes, found_rms = _read_file(p)
        values.update(found_values)
        sizes.update(found_sizes)
        rms = found_rms if found_rms is not None else rms
    where = f"{intr}" + (f" + {extr}" if extr else "")
    missing = [k for k in ("M1", "D1", "M2", "D2", "R", "T") if values.get(k) is None]
    if missing:
        raise CalibrationError(f"calibration {where} lacks key(s) {', '.join(missing)}")
    _check_shapes(values, where)
    width, height = sizes.get("image_width"), sizes.get("image_height")
    image_size = (width, height) if width and height else None
    rect = None
    if all(values.get(k) is not None for k in ("R1", "R2", "P1", "P2", "Q")):
        rect = Rectification(*(np.asarray(values[k]) for k in ("R1", "R2", "P1", "P2", "Q")))
    return StereoCalibration(
        M1=np.asarray(values["M1"]), D1=np.asarray(values["D1"]).ravel(),
        M2=np.asarray(values["M2"]), D2=np.asarray(values["D2"]).ravel(),
        R=np.asarray(values["R"]), T=np.asarray(values["T"]).ravel(),
        image_size=image_size, rms_px=rms, rectification=rect,
    )


def save_calibration(calib: StereoCalibration, path: str | Path) -> None:
    """Write one FileStorage YAML file with the ``stereo_calib`` keys plus image size and rectification."""
    calib = calib.rectified()
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    except (cv2.error, SystemError) as exc:
        raise CalibrationError(f"cannot write calibration {path} ({_opencv_reason(exc)})") from None
    if not fs.isOpened():
        raise CalibrationError(f"cannot write calibration {path}")
    if calib.image_size is not None:
        fs.write("image_width", int(calib.image_size[0]))
        fs.write("image_height", int(calib.image_size[1]))
    for key in ("M1", "D1", "M2", "D2", "R"):
        mat = np.asarray(getattr(calib, key), dtype=np.float64)
        fs.write(key, mat.reshape(1, -1) if key.startswith("D") else mat)
    fs.write("T", np.asarray(calib.T, dtype=np.float64).reshape(3, 1))
    for key in ("R1", "R2", "P1", "P2", "Q"):
        fs.write(key, np.asarray(getattr(calib.rect, key), dtype=np.float64))
    if calib.rms_px is not None:
        fs.write("rms_px", float(calib.rms_px))
    fs.release()


# --------------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------------

def split_side_by_side(frame: NDArray[np.uint8], swap: bool = False) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Split one side-by-side frame (H, 2W[, C]) into (left, right) eyes (H, W[, C]).

    ``swap`` is for modules that put the right eye in the left half.
    """
    if frame.ndim not in (2, 3) or frame.shape[1] % 2 != 0:
        raise InputError(f"side-by-side frame must have an even width; got shape {frame.shape}")
    half = frame.shape[1] // 2
    left, right = frame[:, :half], frame[:, half:]
    return (right, left) if swap else (left, right)


def check_pair(left: NDArray[np.uint8], right: NDArray[np.uint8], calib: StereoCalibration) -> None:
    """Reject image pairs that cannot belong to this calibration."""
    if left.shape[:2] != right.shape[:2]:
        raise InputError(
            f"left and right images differ in size: {left.shape[1]}x{left.shape[0]} vs "
            f"{right.shape[1]}x{right.shape[0]}"
        )
    size = (left.shape[1], left.shape[0])
    if calib.image_size is not None and tuple(calib.image_size) != size:
        raise InputError(
            f"calibration is for {calib.image_size[0]}x{calib.image_size[1]} images per eye, "
            f"but the images are {size[0]}x{size[1]}"
        )
