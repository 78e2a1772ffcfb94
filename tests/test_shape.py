"""Package shape (issue 6): cones measured, and no damaged package reported with a plain radius.

Analytic cone planes test the closed-form solver (Eq. C1, C2 of app/core/vision/shape.py); rendered cones,
cylinders, stepped packages and a hand in front test the whole pipeline with a chessboard-estimated
calibration. Tolerances: tests/tolerances.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.core.vision.errors import VisionError
from app.core.vision.localise import Roi
from app.core.vision.measure import BobbinMeasurement, measure_rois
from app.core.vision.shape import (
    ConeFit,
    ShapeRules,
    classify,
    fit_cone_with_covariance,
    frustum_volume_mm3,
    yarn_volume_mm3,
)
from app.simulation.synth import Bobbin, Imaging, Scene, bobbin_roi, render_stereo, rotation_xyz
from tests import tolerances as tol
from tests.geometry_truth import cone_edges, rectified_rig


def _analytic(half_angle_deg: float, tilt_deg: float, noise_px: float = 0.0, seed: int = 0):
    P1, P2 = rectified_rig()
    rng = np.random.default_rng(seed)
    alpha = math.radians(half_angle_deg) or 1e-7  # a cylinder: an apex a kilometre away
    axis = np.array([0.0, math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))])
    mid, radius = np.array([20.0, 0.0, 620.0]), 70.0
    apex = mid - axis * radius / math.tan(alpha)
    edges = cone_edges(P1, apex, axis, alpha, noise_px=noise_px, rng=rng) + \
        cone_edges(P2, apex, axis, alpha, noise_px=noise_px, rng=rng)
    cone, cov = fit_cone_with_covariance(P1, P2, edges, 540.0, mid)
    # The radius where the true mid-height cross-section meets the fitted axis.
    s = float((mid - cone.axis_point_mm) @ cone.axis_dir)
    return cone, cov, float(cone.radius_at(s)), radius, axis, math.degrees(alpha)


@pytest.mark.parametrize("half_angle", [0.0, 3.0, 6.0, 9.0])
@pytest.mark.parametrize("tilt", [0.0, 3.0])
def test_cone_from_exact_planes(half_angle: float, tilt: float) -> None:
    cone, _, r_mid, radius, axis, truth_deg = _analytic(half_angle, tilt)
    assert abs(cone.half_angle_deg - truth_deg) < 1e-6
    assert abs(r_mid - radius) < 1e-6
    assert abs(abs(cone.axis_dir @ axis) - 1.0) < 1e-9
    assert cone.angle_residual < 1e-9 and cone.residual_mm < 1e-6


@pytest.mark.parametrize("half_angle", [0.0, 6.0])
def test_cone_from_noisy_planes_matches_its_sigma(half_angle: float) -> None:
    """0.05 px edge noise: the scatter is small, unbiased, and the propagated sigma describes it; a pitched
    cylinder (tilt 3 deg) does not pass for a cone."""
    angles, radii, sigmas = [], [], []
    for seed in range(200):
        cone, cov, r_mid, radius, _, truth_deg = _analytic(half_angle, 3.0, noise_px=0.05, seed=seed)
        angles.append(cone.half_angle_deg - truth_deg)
        radii.append(r_mid - radius)
        sigmas.append(math.sqrt(cov[0, 0]))
    assert np.std(angles) < tol.CONE_ANALYTIC_SD_DEG and abs(np.mean(angles)) < 3 * np.std(angles) / math.sqrt(200)
    assert np.std(radii) < tol.CONE_ANALYTIC_SD_MM
    assert 0.7 < float(np.median(sigmas)) / float(np.std(angles)) < 1.4


def test_shape_rules() -> None:
    def cone(angle: float, angle_res: float = 1e-4, res_mm: float = 0.01) -> ConeFit:
        return ConeFit(np.array([0.0, 1.0, 0.0]), np.zeros(3), 70.0, angle, angle_res, res_mm, 70.0, 70.0)

    rules = ShapeRules()
    assert classify(cone(0.05), 0.02, 1.0).shape == "cylinder"
    assert classify(cone(0.25), 0.02, 1.0).shape == "cylinder"  # below the smallest taper that matters
    assert classify(cone(0.5), 0.2, 1.0).shape == "cylinder"  # within 4 sigma of zero
    assert classify(cone(3.0), 0.02, 1.0).shape == "cone"
    assert classify(cone(-6.0), 0.02, 1.0).shape == "cone"  # narrowing downwards
    bent = classify(cone(3.0), 0.02, 1.0, bend_px=rules.max_bend_px + 0.1, bent_side="the right eye's left side")
    assert bent.shape == "unknown" and bent.reason.startswith("the right eye's left side bends by 0.9 px")
    assert classify(cone(0.0), 0.02, rules.max_profile_px + 1).shape == "unknown"
    assert classify(cone(3.0, angle_res=0.01), 0.02, 1.0).shape == "unknown"
    assert classify(cone(3.0, res_mm=2.0), 0.02, 1.0).shape == "unknown"


def test_volumes() -> None:
    h, r, core = 150.0, 70.0, 19.0
    assert math.isclose(frustum_volume_mm3(r, r, h), math.pi * r * r * h)
    assert math.isclose(frustum_volume_mm3(0.0, r, h), math.pi * r * r * h / 3)  # a whole cone
    assert math.isclose(yarn_volume_mm3(r, r, h, core), math.pi * (r * r - core * core) * h)
    assert yarn_volume_mm3(10.0, 10.0, h, core) == 0.0  # never negative


# -- rendered scenes ------------------------------------------------------------------------------------

def _measure(true_calibration, estimated_calibration, bobbins: list[Bobbin], target: int = 0,
             roi_radius_mm: float | None = None, seed: int = 4) -> BobbinMeasurement | VisionError:
    render = render_stereo(true_calibration, Scene(bobbins=bobbins, clutter=0.3, seed=seed),
                           Imaging(supersample=2, jpeg_quality=92))
    b = bobbins[target]
    roi = Roi(*bobbin_roi(b, true_calibration, radius_mm=roi_radius_mm))
    return measure_rois(render.left, render.right, estimated_calibration, [roi])[0]


CONES = [  # half-angle deg, (pitch, roll) deg, distance mm, mid-height radius mm
    (3.0, (0.0, 0.0), 560.0, 60.0),
    (3.0, (3.0, 0.0), 660.0, 85.0),
    (6.0, (0.0, 3.0), 600.0, 70.0),
    (6.0, (-3.0, 0.0), 640.0, 50.0),
    (9.0, (0.0, 0.0), 620.0, 70.0),
    (9.0, (3.0, -2.0), 600.0, 75.0),
]


@pytest.mark.parametrize(("half_angle", "tilt", "distance", "radius"), CONES)
def test_rendered_cone_is_measured_as_a_cone(true_calibration, estimated_calibration, half_angle, tilt, distance,
                                             radius) -> None:
    axis = rotation_xyz(tilt[0], 0.0, tilt[1]) @ np.array([0.0, 1.0, 0.0])
    height, core = 150.0, 19.0
    b = Bobbin((20.0, 0.0, distance), radius, height, core, height + 40.0, axis=(axis[0], axis[1], axis[2]),
               cone_half_angle_deg=half_angle)
    m = _measure(true_calibration, estimated_calibration, [b],
                 roi_radius_mm=radius + height / 2 * math.tan(math.radians(half_angle)) + 5)
    assert isinstance(m, BobbinMeasurement), m
    assert m.shape == "cone" and "shape_inconsistent" not in m.flags, m.shape_reason
    assert m.half_angle_deg is not None and abs(m.half_angle_deg - half_angle) < tol.CONE_HALF_ANGLE_DEG
    assert abs(m.radius_mm - radius) < tol.CONE_MID_RADIUS_MM
    assert m.radius_profile_mm is not None and m.package_height_mm is not None
    drop = m.package_height_mm / 2 * math.tan(math.radians(half_angle))
    assert abs(m.radius_profile_mm["top"] - (radius - drop)) < tol.CONE_PROFILE_MM
    assert abs(m.radius_profile_mm["bottom"] - (radius + drop)) < tol.CONE_PROFILE_MM
    assert m.radius_profile_mm["large_end"] == m.radius_profile_mm["bottom"]
    top, bottom = radius - height / 2 * math.tan(math.radians(half_angle)), radius + height / 2 * math.tan(
        math.radians(half_angle))
    assert m.yarn_volume_cm3 is not None and m.core_radius_mm is not None
    truth = yarn_volume_mm3(top, bottom, height, core) / 1000
    assert abs(m.yarn_volume_cm3 - truth) < tol.VOLUME_REL * truth


@pytest.mark.parametrize(("tilt", "distance"), [((0.0, 0.0), 600.0), ((3.0, 3.0), 650.0)])
def test_rendered_cylinder_stays_a_cylinder(true_calibration, estimated_calibration, tilt, distance) -> None:
    axis = rotation_xyz(tilt[0], 0.0, tilt[1]) @ np.array([0.0, 1.0, 0.0])
    b = Bobbin((20.0, 0.0, distance), 70.0, 150.0, 19.0, 190.0, axis=(axis[0], axis[1], axis[2]))
    m = _measure(true_calibration, estimated_calibration, [b])
    assert isinstance(m, BobbinMeasurement), m
    assert m.shape == "cylinder" and m.half_angle_deg is None and m.radius_profile_mm is None, m.shape_reason
    assert abs(m.radius_mm - 70.0) < tol.PIPELINE_LAB_MM
    truth = math.pi * (70.0**2 - 19.0**2) * 150.0 / 1000
    assert m.yarn_volume_cm3 is not None and abs(m.yarn_volume_cm3 - truth) < tol.VOLUME_REL * truth


def _stepped(r_lower: float) -> list[Bobbin]:
    """One package whose lower half is thinner: sloughed or collapsed layers, or two packages merged."""
    return [Bobbin((20.0, -37.5, 620.0), 70.0, 75.0, 19.0, 115.0),
            Bobbin((20.0, 37.5, 620.0), r_lower, 75.0, 19.0, 115.0)]


def _hand(dx_mm: float) -> list[Bobbin]:
    """A forearm-sized bar held across the package's right silhouette, 80 mm in front of it."""
    return [Bobbin((20.0, 0.0, 620.0), 70.0, 150.0, 19.0, 190.0),
            Bobbin((20.0 + dx_mm, 10.0, 540.0), 12.0, 80.0, 11.0, 80.0, axis=(1.0, 0.0, 0.0),
                   yarn_rgb=(0.8, 0.6, 0.5))]


@pytest.mark.parametrize(("name", "bobbins"), [
    ("step 1 mm", _stepped(69.0)), ("step 4 mm", _stepped(66.0)), ("step 20 mm", _stepped(50.0)),
    ("hand on the edge", _hand(60.0)), ("hand beside the edge", _hand(75.0)),
])
def test_damaged_or_occluded_package_never_gets_a_plain_radius(true_calibration, estimated_calibration, name,
                                                               bobbins) -> None:
    """An error, or a result flagged shape_inconsistent with shape unknown: never a cylinder or cone."""
    render = render_stereo(true_calibration, Scene(bobbins=bobbins, clutter=0.3, seed=4),
                           Imaging(supersample=2, jpeg_quality=92))
    nominal = Bobbin((20.0, 0.0, 620.0), 70.0, 150.0, 19.0, 190.0)  # the spindle's region in a patrol plan
    m = measure_rois(render.left, render.right, estimated_calibration,
                     [Roi(*bobbin_roi(nominal, true_calibration))])[0]
    if isinstance(m, VisionError):
        return
    assert m.shape == "unknown" and "shape_inconsistent" in m.flags, (name, m.shape, m.shape_reason, m.radius_mm)
    assert m.yarn_volume_cm3 is None and m.half_angle_deg is None


def test_an_outline_that_continues_into_another_part_is_not_a_package() -> None:
    """Where the localiser splits a stepped package into its two parts, each part alone is a clean
    cylinder: only the neighbouring outline tells. End faces (flat, not package-like) and stacked bobbins
    (a gap of ~100 px) do not count."""
    from app.core.vision.bobbin import continued
    from app.core.vision.localise import Candidate, Region

    def cand(x: int, y: int, w: int, h: int, score: float = 0.95) -> Candidate:
        return Candidate(Region((x, y, w, h), np.full((h, w), 255, np.uint8)), score)

    m = BobbinMeasurement(radius_mm=70.0, core_radius_mm=19.0, core_source="measured", margin_mm=51.0,
                          distance_mm=620.0, center_mm=(0.0, 0.0, 620.0), uncertainty_mm=0.05, roi=(0, 0, 1, 1),
                          match_score=0.95, flags=[], shape="cylinder", yarn_volume_cm3=2100.0)
    upper = cand(800, 300, 340, 180)
    split = continued(m, upper, [upper, cand(805, 482, 330, 180)])  # the lower part, 2 px below
    assert split.shape == "unknown" and "shape_inconsistent" in split.flags and "continues below" in split.shape_reason
    assert split.yarn_volume_cm3 is None
    end_face = cand(800, 482, 340, 40, score=0.3)
    stacked = cand(800, 590, 330, 360)
    assert continued(m, upper, [upper, end_face, stacked]) is m
    # Another outline of the same part (a side pair nested in it, on most of its rows) is not a next part.
    nested = cand(806, 330, 328, 170)
    assert continued(m, upper, [upper, nested]) is m
