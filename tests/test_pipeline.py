"""The full measurement pipeline against rendered ground truth, with a calibration estimated from
rendered chessboards (so calibration error is part of every figure)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from app.core.vision.errors import InputError, NoBobbinError
from app.core.vision.localise import Roi
from app.core.vision.measure import MeasureOptions, measure_stereo
from app.simulation.synth import Bobbin, Imaging, Scene, bench_scene, demo_scene, render_stereo
from tests import tolerances as tol
from tests.tolerances import (
    CORE_MM,
    DISTANCE_MM,
    PIPELINE_LAB_MM,
    PIPELINE_TILT_MM,
    PIPELINE_WORKSHOP_MM,
)


def _nearest(result, truth: Bobbin):
    return min(result.bobbins, key=lambda b: float(np.linalg.norm(np.array(b.center_mm) - truth.centre_mm)))


def test_lab_bobbin_in_working_range(true_calibration, estimated_calibration) -> None:
    scene, imaging = bench_scene("lab", 62.0, 600.0, seed=11)
    render = render_stereo(true_calibration, scene, imaging)
    result = measure_stereo(render.left, render.right, estimated_calibration)
    assert len(result.bobbins) == 1
    b, truth = result.bobbins[0], scene.bobbins[0]
    assert abs(b.radius_mm - 62.0) < PIPELINE_LAB_MM
    assert b.core_source == "measured"
    assert abs(b.core_radius_mm - truth.core_radius_mm) < CORE_MM
    assert b.margin_mm == pytest.approx(b.radius_mm - b.core_radius_mm)
    assert abs(b.distance_mm - truth.distance_mm()) < DISTANCE_MM
    assert 0 < b.uncertainty_mm < 0.5
    assert b.flags == []
    assert b.match_score > 0.8
    assert result.method == "geometric" and result.elapsed_ms > 0


def test_workshop_stacked_bobbins_top_to_bottom(demo_render, estimated_calibration) -> None:
    scene, render = demo_render
    result = measure_stereo(render.left, render.right, estimated_calibration)
    column = [b for b in scene.bobbins if b.centre_mm[0] > 0]
    found = [_nearest(result, t) for t in column]
    for b, t in zip(found, column, strict=True):
        assert abs(b.radius_mm - t.package_radius_mm) < PIPELINE_WORKSHOP_MM
        assert np.linalg.norm(np.array(b.center_mm) - t.centre_mm) < 10.0
        # A stacked bobbin is coaxial with its neighbour: its package must never be taken for the core tube
        # (Table 1 workshop scenes 3 and 5 once read "cores" 27 and 52 mm too large).
        if b.core_source == "measured":
            assert abs(b.core_radius_mm - t.core_radius_mm) < CORE_MM, (b.core_radius_mm, t.core_radius_mm)
    ys = [b.roi[1] for b in result.bobbins]
    assert ys == sorted(ys), "bobbins are reported top to bottom"


def test_tilted_camera_is_not_biased(true_calibration, estimated_calibration) -> None:
    scene, imaging = bench_scene("lab", 70.0, 600.0, seed=12, tilt_deg=(3.0, 3.0))
    render = render_stereo(true_calibration, scene, imaging)
    b = measure_stereo(render.left, render.right, estimated_calibration).bobbins[0]
    assert abs(b.radius_mm - 70.0) < PIPELINE_TILT_MM


def test_roi_selects_one_spindle(demo_render, estimated_calibration) -> None:
    scene, render = demo_render
    lower = scene.bobbins[1]
    roi = Roi(760, 560, 480, 480)
    result = measure_stereo(render.left, render.right, estimated_calibration, rois=[roi])
    assert len(result.bobbins) == 1
    b = result.bobbins[0]
    assert b.roi == (760, 560, 480, 480)
    assert abs(b.radius_mm - lower.package_radius_mm) < PIPELINE_WORKSHOP_MM


def test_hidden_core_uses_given_radius(true_calibration, estimated_calibration) -> None:
    bobbin = Bobbin((20.0, 0.0, 600.0), 55.0, 180.0, 20.0, 180.0)  # the tube ends flush with the package
    render = render_stereo(true_calibration, Scene([bobbin], seed=5), Imaging(jpeg_quality=92))
    bare = measure_stereo(render.left, render.right, estimated_calibration).bobbins[0]
    assert "core_not_visible" in bare.flags
    assert bare.core_radius_mm is None and bare.core_source is None and bare.margin_mm is None
    given = measure_stereo(render.left, render.right, estimated_calibration,
                           options=MeasureOptions(core_radius_mm=21.0)).bobbins[0]
    assert given.core_source == "given" and given.core_radius_mm == 21.0
    assert given.margin_mm == pytest.approx(given.radius_mm - 21.0)


def test_quality_flags(true_calibration, estimated_calibration) -> None:
    far = Bobbin((0.0, 0.0, 800.0), 50.0, 170.0, 20.0, 230.0)
    # A bobbin whose right silhouette is about 10 px from the left image's right border (the right eye
    # sees it further from its border, so it is measurable).
    edge = Bobbin((385.0, 0.0, 690.0), 50.0, 170.0, 20.0, 230.0)
    render = render_stereo(true_calibration, Scene([far, edge], seed=6), Imaging(jpeg_quality=92))
    result = measure_stereo(render.left, render.right, estimated_calibration)
    by_x = sorted(result.bobbins, key=lambda b: b.center_mm[0])
    assert len(by_x) == 2
    assert by_x[0].flags == ["outside_working_range"]
    assert abs(by_x[0].radius_mm - 50.0) < PIPELINE_WORKSHOP_MM
    assert "near_image_border" in by_x[1].flags


def test_side_bias_is_the_eyes_excess_disagreement() -> None:
    """Half the part of the two eyes' radius difference that their noise does not explain; nothing within it."""
    from app.core.vision.measure import side_bias_mm

    assert side_bias_mm(0.0, 0.05) == 0.0 and side_bias_mm(0.04, 0.05) == 0.0 and side_bias_mm(-0.05, 0.05) == 0.0
    assert side_bias_mm(0.2, 0.05) == pytest.approx(0.5 * np.sqrt(0.2**2 - 0.05**2))
    assert side_bias_mm(-0.2, 0.05) == side_bias_mm(0.2, 0.05)


def test_every_method_is_chosen_by_name() -> None:
    """Issue 10: the baselines are methods looked up by name, not branches of the pipeline; every name of the
    vocabulary has one, and the names a measurement accepts are exactly the registered ones."""
    from app.core.vision import methods
    from app.core.vision.measure import METHODS
    from app.core.vocabulary import Method

    assert set(methods.METHODS) == set(Method) and set(METHODS) == set(Method)
    assert methods.method("lsq").solver == "eq6" and methods.method("geometric").solver == "bisector"
    assert [m for m, chosen in methods.METHODS.items() if chosen.needs_depth] == [Method.SGBM]
    with pytest.raises(InputError, match="unknown method 'stereo'"):
        MeasureOptions(method="stereo")


@pytest.mark.parametrize("method", ["lsq", "monocular", "sgbm"])
def test_other_methods_measure(method, demo_render, estimated_calibration) -> None:
    scene, render = demo_render
    result = measure_stereo(render.left, render.right, estimated_calibration, options=MeasureOptions(method=method))
    assert result.method == method and result.bobbins
    upper = _nearest(result, scene.bobbins[0])
    if method == "lsq":  # the iterative solver agrees with the geometric one on clean lines
        assert abs(upper.radius_mm - scene.bobbins[0].package_radius_mm) < PIPELINE_WORKSHOP_MM
    else:  # the baselines measure something bobbin-sized, with their known errors, and say how large
        assert 10.0 < upper.radius_mm < 200.0
        # Issue 14: they reported the geometric method's 0.03-0.04 mm for errors of 2-20 mm.
        error = abs(upper.radius_mm - scene.bobbins[0].package_radius_mm)
        assert upper.uncertainty_mm > 1.0 and error <= 3 * upper.uncertainty_mm, (error, upper.uncertainty_mm)


def test_sgbm_reports_a_bobbin_it_cannot_measure(true_calibration) -> None:
    """Issue 14: without an ROI, SGBM silently dropped a bobbin whose core is hidden (it needs the core's
    depth). It is now listed as unmeasured, with the reason; the geometric method measures it."""
    import dataclasses

    scene = demo_scene(1)
    hidden = dataclasses.replace(scene.bobbins[0], core_length_mm=scene.bobbins[0].package_height_mm)
    render = render_stereo(true_calibration, dataclasses.replace(scene, bobbins=[hidden, *scene.bobbins[1:]]))
    geometric = measure_stereo(render.left, render.right, true_calibration)
    sgbm = measure_stereo(render.left, render.right, true_calibration, options=MeasureOptions(method="sgbm"))
    assert len(geometric.bobbins) == 2 and not geometric.unmeasured
    assert len(sgbm.bobbins) == 1 and len(sgbm.unmeasured) == 1
    box, reason = sgbm.unmeasured[0]
    assert "core tube" in reason and box == _nearest(geometric, hidden).roi
    assert sgbm.to_dict()["unmeasured"] == [{"roi": list(box), "reason": reason}]


def test_no_bobbin_is_an_error(estimated_calibration) -> None:
    blank = np.full((1080, 1920, 3), 110, np.uint8)
    with pytest.raises(NoBobbinError, match="no bobbin"):
        measure_stereo(blank, blank.copy(), estimated_calibration)


def test_mismatched_and_wrong_resolution_inputs(estimated_calibration, demo_render) -> None:
    _, render = demo_render
    with pytest.raises(InputError, match="differ in size"):
        measure_stereo(render.left, render.right[:, :1900], estimated_calibration)
    small = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(InputError, match="calibration is for 1920x1080"):
        measure_stereo(small, small, estimated_calibration)
    with pytest.raises(InputError, match="outside"):
        measure_stereo(render.left, render.right, estimated_calibration, rois=[Roi(1800, 900, 300, 300)])


def test_full_frame_cones_are_found_and_measured_as_cones(true_calibration, estimated_calibration) -> None:
    """Without ROIs (full-frame localisation) a conical package is found (its outline is scored with the
    taper taken out: ``localise.untapered``) and measured as a cone, never as a cylinder."""
    for half_angle in (3.0, 6.0, 9.0):
        cone = Bobbin((20.0, 0.0, 600.0), 60.0, 170.0, 20.0, 230.0, cone_half_angle_deg=half_angle)
        render = render_stereo(true_calibration, Scene([cone], seed=9), Imaging(jpeg_quality=92))
        result = measure_stereo(render.left, render.right, estimated_calibration)
        assert len(result.bobbins) == 1, (half_angle, [b.radius_mm for b in result.bobbins])
        b = result.bobbins[0]
        assert b.shape == "cone", (half_angle, b.shape, b.shape_reason)
        assert b.half_angle_deg is not None and abs(b.half_angle_deg - half_angle) < tol.CONE_HALF_ANGLE_DEG
        assert abs(b.radius_mm - 60.0) < tol.CONE_MID_RADIUS_MM


def _in_its_box(calib: Any, radius: float, distance: float, seed: int, index: int) -> tuple[Any, Any]:
    """Bobbin ``index`` of a workshop render (``bench_scene``, as bench.speed draws them) and the outcome of
    measuring it in its patrol box."""
    from app.core.vision.measure import measure_rois
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene("workshop", radius, distance, seed=seed)
    render = render_stereo(calib, scene, imaging)
    bobbin = scene.bobbins[index]
    return bobbin, measure_rois(render.left, render.right, calib, [Roi(*bobbin_roi(bobbin, calib))])[0]


def test_a_reading_off_by_a_millimetre_is_flagged_in_a_cluttered_workshop(true_calibration) -> None:
    """A workshop render where a box behind one side bends it, and the side's alternatives were a texture line
    inside it and a colour fringe outside the other side: together they moved the left eye's outline 4 px,
    which both eyes' radii agreed with (18 mm too near, 2.09 mm small, no flag). Every bobbin of the frame in
    its patrol box is either within the workshop tolerance or carries a doubt flag."""
    from app.core.vision.measure import BobbinMeasurement
    from app.core.vocabulary import DISTRUSTED

    # bench.speed frame 2
    target, outcome = _in_its_box(true_calibration, 77.50572799628002, 649.7213800969575, seed=90, index=0)
    assert isinstance(outcome, BobbinMeasurement), outcome
    error = outcome.radius_mm - target.package_radius_mm
    assert abs(error) < PIPELINE_WORKSHOP_MM or set(outcome.flags) & DISTRUSTED, (error, outcome.flags)
    assert abs(error) < 1.0, error


def test_a_patrol_box_reports_only_what_the_whole_frame_would_call_a_bobbin(true_calibration) -> None:
    """A workshop render with a bobbin cut by the image border (bench.speed frame 5): in its box a cell of the
    wall solved at 142 mm with a radius of 149 mm and was reported, flagged. An ROI's cells are now held to
    the distances and radii at which anything counts as a bobbin, as the whole frame's are."""
    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene("workshop", 86.5411414147116, 582.5207189990592, seed=91)
    render = render_stereo(true_calibration, scene, imaging)
    options = MeasureOptions()
    rois = [Roi(*bobbin_roi(b, true_calibration)) for b in scene.bobbins]
    outcomes = measure_rois(render.left, render.right, true_calibration, rois, options)
    readings = [o for o in outcomes if isinstance(o, BobbinMeasurement)]
    assert len(readings) >= 3
    for m in readings:
        assert options.search_range_mm[0] <= m.distance_mm <= options.search_range_mm[1], m
        assert options.plausible_radius_mm[0] <= m.radius_mm <= options.plausible_radius_mm[1], m


@pytest.mark.parametrize(("radius", "distance", "seed"), [
    (55.29217525924747, 604.5076305882646, 96),  # bench.speed frame 8: the stacked bobbin cut by the top border
    (70.2728955374772, 615.3497352074493, 97),  # frame 9: the one cut by the bottom border
])
def test_a_core_stub_is_not_the_package_of_a_bobbin_cut_by_the_border(true_calibration, radius: float,
                                                                      distance: float, seed: int) -> None:
    """A stacked bobbin cut by the image's top or bottom border: in its patrol box the package shows only in part and
    its core stub in full. The stub, a narrow pair on the package's axis at its end, was measured as the package
    (21.8 mm for 107.7 mm, 19.4 mm for 63.0 mm; flagged only low_match_score and core_not_visible), because its
    sides held on 77-79 % of their rows and only a cleaner stub was taken for a core. Now no reading, or the
    package's."""
    from app.core.vision.measure import BobbinMeasurement

    cut, outcome = _in_its_box(true_calibration, radius, distance, seed=seed, index=1)
    if isinstance(outcome, BobbinMeasurement):
        assert abs(outcome.radius_mm - cut.package_radius_mm) < 1.0, (outcome.radius_mm, cut.package_radius_mm)


def test_a_core_stub_is_not_the_package_of_a_bobbin_cut_by_a_side_border(true_calibration) -> None:
    """A bobbin cut by the image's right border (bench.speed frame 3): the cell localiser outlines its package, but
    no pair of sides makes it (its right side is out of view), and its whole bottom stub was measured as the
    package (23.3 mm for 73.1 mm, flagged only low_match_score, near_image_border, outside_working_range and
    core_not_visible). A side pair that is a bobbin-like cell's core stub is no candidate: no reading, or the
    package's."""
    from app.core.vision.measure import BobbinMeasurement

    cut, outcome = _in_its_box(true_calibration, 40.315918273934486, 642.1228418382766, seed=93, index=3)
    if isinstance(outcome, BobbinMeasurement):
        assert abs(outcome.radius_mm - cut.package_radius_mm) < 1.0, (outcome.radius_mm, cut.package_radius_mm)
    else:
        assert "core stub" in str(outcome), outcome


def test_a_box_searched_again_grown_keeps_only_its_own_spindle(true_calibration) -> None:
    """Where a patrol box gives nothing it is searched again grown by 10 and 20 % (``ROI_RETRY_GROWS``): a
    grown box holds more of the neighbours. A box beside a bobbin, its left edge just right of the bobbin's
    axis, finds that bobbin only when grown by 20 %; its axis lies outside the box given, so it is not this
    spindle's reading, and the box reports none, saying so."""
    from app.core.vision.measure import measure_rois
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene("lab", 62.0, 600.0, seed=11)
    render = render_stereo(true_calibration, scene, imaging)
    x, y, w, h = bobbin_roi(scene.bobbins[0], true_calibration)
    left_edge = int(x + 0.52 * w)  # 9 px right of the axis
    box = Roi(left_edge, y, min(2 * w, render.left.shape[1] - left_edge), h)
    outcome = measure_rois(render.left, render.right, true_calibration, [box])[0]
    assert isinstance(outcome, NoBobbinError), outcome
    assert "ROI grown by 20%" in str(outcome), outcome
    assert "the bobbin found there (62.0 mm) has its axis" in str(outcome), outcome
    assert "outside the box given" in str(outcome), outcome


def test_a_box_set_a_third_of_a_package_aside_measures_its_bobbin(true_calibration) -> None:
    """A patrol box whose left edge lies 0.1 of the bobbin's box left of its axis: it cuts off a third of the
    package. Its cell ends at the box's edge, so the bottom core stub, reaching past that edge, was not taken
    for the cell's stub and was measured as the package: 20.0 mm for 62.0 mm, flagged only core_not_visible and
    low_match_score. Now the stub is known by its axis, and the box searched again grown by 10 % holds the
    package's both sides."""
    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene("lab", 62.0, 600.0, seed=11)
    render = render_stereo(true_calibration, scene, imaging)
    x, y, w, h = bobbin_roi(scene.bobbins[0], true_calibration)
    left_edge = int(x + 0.4 * w)
    box = Roi(left_edge, y, 2 * w, h)
    outcome = measure_rois(render.left, render.right, true_calibration, [box])[0]
    assert isinstance(outcome, BobbinMeasurement), outcome
    assert abs(outcome.radius_mm - 62.0) < PIPELINE_LAB_MM, (outcome.radius_mm, outcome.flags)
    assert outcome.roi == (box.x, box.y, box.w, box.h)


@pytest.mark.parametrize(("radius", "distance", "seed"), [
    (109.68515741491001, 528.3588171952176, 2002),  # a 106.7 mm bobbin cut by the bottom border: stub read 23.7 mm
    (93.67461463802904, 561.3102836733433, 2182),  # a 72.9 mm bobbin cut by the top border: stub read 22.0 mm
])
def test_a_box_never_reads_a_narrow_short_outline_without_a_core_as_the_package(true_calibration, radius: float,
                                                                                distance: float, seed: int) -> None:
    """Workshop renders (of 72, bench_scene seeds 2000-2232; docs/measurement.md 2a item 9) where a bobbin's box is
    cut by the image border and the package's outline does not close: its core stub was measured as the package,
    flagged only core_not_visible and low_match_score. Every box of the frame now gives its package within 1 mm,
    or no reading, or a reading flagged unsound."""
    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.core.vocabulary import UNSOUND
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene("workshop", radius, distance, seed=seed)
    render = render_stereo(true_calibration, scene, imaging)
    rois = [Roi(*bobbin_roi(b, true_calibration)) for b in scene.bobbins]
    outcomes = measure_rois(render.left, render.right, true_calibration, rois)
    for bobbin, outcome in zip(scene.bobbins, outcomes, strict=True):
        if isinstance(outcome, BobbinMeasurement) and not set(outcome.flags) & set(UNSOUND):
            assert abs(outcome.radius_mm - bobbin.package_radius_mm) < 1.0, (outcome, bobbin.package_radius_mm)


@pytest.mark.parametrize(("kind", "radius_mm", "ratio", "seed"), [
    ("lab", 26.0, 0.85, 500), ("workshop", 37.0, 0.85, 507), ("lab", 27.0, 0.9, 526)])
def test_a_nearly_empty_bobbin_s_core_is_measured(true_calibration, kind: str, radius_mm: float, ratio: float,
                                                   seed: int) -> None:
    """A few millimetres of yarn left, the reading that matters most: the core tube is 0.85-0.9 of the package's
    radius (``core_tube.RADIUS_RANGE`` reached 0.75 before, and such a core was never measured: the margin
    then came from the bobbin type's core radius, not the one on the spindle)."""
    from dataclasses import replace

    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.simulation.synth import bobbin_roi

    scene, imaging = bench_scene(kind, radius_mm, 600.0, seed=seed)
    main = replace(scene.bobbins[0], core_radius_mm=ratio * radius_mm)
    scene = replace(scene, bobbins=[main, *scene.bobbins[1:]])
    render = render_stereo(true_calibration, scene, imaging)
    m = measure_rois(render.left, render.right, true_calibration, [Roi(*bobbin_roi(main, true_calibration))])[0]
    assert isinstance(m, BobbinMeasurement), m
    assert m.core_source == "measured" and m.core_radius_mm is not None
    assert abs(m.core_radius_mm - main.core_radius_mm) < tol.CORE_NEAR_EMPTY_MM
    assert abs(m.radius_mm - radius_mm) < tol.CORE_NEAR_EMPTY_MM


@pytest.mark.parametrize("seed", [300, 304, 316])
def test_the_bobbin_below_on_the_same_peg_is_not_read_for_the_core_tube(true_calibration, seed: int) -> None:
    """Near the camera (bench.conditions' workshop scenes moved to 430 mm) the package of the bobbin stacked below
    (or above, 316) on the same peg runs the stub's rows to the image's border: four lines about the axis, at its
    radius, on 172 rows against the tube's 31 (304). The longest run won, and a core of 62 mm was read in a 77 mm
    bobbin (+39 mm, a sound reading; 300: +56 mm; 316, whose tube is hidden: +43 mm, sound). Lines that last to
    the edge of the search now leave the core unmeasured (``core_tube.find_core_tube``): a core, where one is
    read, is the tube's."""
    from dataclasses import replace

    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.core.vocabulary import Flag
    from app.simulation.synth import bobbin_roi

    rng = np.random.default_rng(seed)  # bench.conditions' draw for this seed
    radius, distance = float(rng.uniform(35, 110)), float(rng.uniform(480, 820))
    scene, imaging = bench_scene("workshop", radius, distance, seed=seed)
    scale = 430.0 / distance
    scene = replace(scene, bobbins=[replace(b, centre_mm=tuple(c * scale for c in b.centre_mm)) for b in scene.bobbins],
                    background_mm=scene.background_mm + 430.0 - distance)
    render = render_stereo(true_calibration, scene, replace(imaging, supersample=2))  # half the render's cost
    outcome = measure_rois(render.left, render.right, true_calibration,
                           [Roi(*bobbin_roi(scene.bobbins[0], true_calibration))])[0]
    assert isinstance(outcome, BobbinMeasurement), outcome
    if outcome.core_radius_mm is None:
        assert Flag.CORE_NOT_VISIBLE in outcome.flags
    else:
        assert abs(outcome.core_radius_mm - scene.bobbins[0].core_radius_mm) < tol.CORE_MM, outcome.core_radius_mm


@pytest.mark.parametrize(("seed", "kind", "at_image_top"), [(302, "workshop", True), (310, "workshop", False)])
def test_a_strip_of_a_cut_bobbin_is_not_read_for_the_whole_one_in_the_box(true_calibration, seed: int, kind: str,
                                                                          at_image_top: bool) -> None:
    """Near the camera (bench.conditions' workshop scenes 302 and 310 moved to 430 mm) the target's patrol box holds a
    strip of the bobbin stacked above, cut by the image's top (302) or by the box's own top (310). The strip outlined
    as well as a whole package (a cut rectangle has no far side to miss), ranked first and was read as the target's
    radius: 103.4 mm for 92.0, 69.0 for 73.9. Cut outlines are tried after the whole ones taller than them
    (``boxes._whole_first``): now the target's own."""
    from dataclasses import replace

    from app.core.vision.measure import BobbinMeasurement, measure_rois
    from app.simulation.synth import bobbin_roi

    rng = np.random.default_rng(seed)  # bench.conditions' draw for this seed
    radius, distance = float(rng.uniform(35, 110)), float(rng.uniform(480, 820))
    scene, imaging = bench_scene(kind, radius, distance, seed=seed)
    scale = 430.0 / distance
    scene = replace(scene, bobbins=[replace(b, centre_mm=tuple(c * scale for c in b.centre_mm)) for b in scene.bobbins],
                    background_mm=scene.background_mm + 430.0 - distance)
    render = render_stereo(true_calibration, scene, replace(imaging, supersample=2))  # half the render's cost
    roi = Roi(*bobbin_roi(scene.bobbins[0], true_calibration))
    assert (roi.y == 0) == at_image_top
    outcome = measure_rois(render.left, render.right, true_calibration, [roi])[0]
    assert isinstance(outcome, BobbinMeasurement), outcome
    assert abs(outcome.radius_mm - radius) < tol.PIPELINE_WORKSHOP_MM, (outcome.radius_mm, radius)
