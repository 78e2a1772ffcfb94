"""One table of the tolerances the tests hold the measurement core to, with the reason for each."""

# Exact tangent lines in, exact radius out: only floating-point error remains.
SOLVER_EXACT_MM = 1e-6
# The same with 0.02 px of edge noise: the propagated sigma must describe the scatter (z-score check).
SOLVER_NOISY_Z = 3.5
# Rendered scenes (app/simulation/synth.py, sRGB tone curve since issue 10), measured with a calibration estimated from
# rendered chessboards (so calibration error is included). Measured errors, run of 2026-12-15: lab -0.010 mm,
# tilted camera -0.005 mm, workshop -0.025 / -0.008 mm, the ROI spindle -0.008 mm, a bobbin at 800 mm -0.024 mm,
# the lsq solver -0.025 mm (propagated sigma 0.026-0.044 mm). Each tolerance is 2-3x the worst of its group or
# about the reading's 1.5 sigma, whichever is larger, and below 0.1 mm, so that adding 0.1 mm to every radius
# fails these tests (checked by doing it).
PIPELINE_LAB_MM = 0.05
# Busy workshop render (clutter, uneven light, neighbours, stacked bobbins, JPEG).
PIPELINE_WORKSHOP_MM = 0.075
# Tilted camera (3 degrees pitch and roll): the axis-direction estimate must remove the bias.
PIPELINE_TILT_MM = 0.05
# Core tube radius (app/core/vision/core_tube.py: one radius about the package's axis on all four tube lines), on the
# renders of bench_scene, lab and workshop, seeds 11-16: all 12 cores measured, within 0.04 mm; pinned at 2.25x (so
# that adding 0.1 mm to every core fails the lab test, -0.005 mm off: checked by doing it).
CORE_MM = 0.09
# Distance from the left camera to the axis.
DISTANCE_MM = 6.0
# Cones (issue 6), rendered and measured with the chessboard-estimated calibration: the targets.
CONE_MID_RADIUS_MM = 0.5
CONE_HALF_ANGLE_DEG = 0.2
# A cone's radius at the top and bottom of the visible package: the mid-height radius plus the ends'
# axial position, which comes from the coarse outline (about 2 mm along the axis).
CONE_PROFILE_MM = 1.0
# Yarn volume of a rendered package against the analytic frustum: the visible height is the weak term.
VOLUME_REL = 0.04
# Analytic cone planes with 0.05 px edge noise: half-angle and radius scatter (one sigma) stay below.
CONE_ANALYTIC_SD_DEG = 0.06
CONE_ANALYTIC_SD_MM = 0.05
# The dark-limb edge model (app/core/vision/limb.py) on analytic blurred profiles: a 0.05 px grid, interpolated.
LIMB_FIT_PX = 0.05
# A bobbin far off-axis (x = +250 mm at 640 mm) whose limbs lie on the light's terminator, rendered, with the
# true calibration: the located edges were 1.3-2 px inside there and the radius 0.59 mm small.
OFFAXIS_MM = 0.15
# A side that differs from the wall in hue only, drawn in linear light with a texture stripe 6 px inside
# (tests/test_separate.py): the alternative on the silhouette was measured within 0.017 px of it over four noise
# seeds; pinned at 3x.
SIDE_ALTERNATIVE_PX = 0.05
# The foreign stereo sample (issue 10; ../shared/data/foreign-stereo, bench/foreign.py), true calibration, run of
# 2026-12-15 after the side alternatives and the nested side pairs in an ROI. A side pair's reading stands only where
# both eyes agree and its outline is a clean cylinder or cone, so frames that give a reading, of 16: 13 with the
# tight box (all sound: no shape_inconsistent, no left_right_disagree) and 10 with the box grown by 15 % (all
# sound). Pinned at those counts, so that losing one fails. 2026-12-19: with 20 side pairs tried per box, not 6
# (measure.ROI_PAIR_TRIES), the box grown by 15 % gives 11 (c010 stands at the 7th pair); tight is unchanged.
# 2026-12-20 (stop 25): a box that gives nothing is searched again grown by 10 and 20 % (measure.ROI_RETRY_GROWS):
# tight 14 (c005), grown by 15 % 12 (c000), all sound. 2026-12-22: a side completed from the other three
# (silhouettes._completed: the right eye's left side of c009 on a neighbour) gives c009 in both: tight 15, grown 13.
# 2026-12-24: a core stub stands beyond one package's end (side_pairs._core_of): c005 grown by 15 % is no longer
# demoted as the stub of a pair of its neighbours' sides on gravel: grown 14, all sound.
FOREIGN_MIN_MEASURED_TIGHT = 15
FOREIGN_MIN_MEASURED_PATROL = 14
FOREIGN_MIN_SOUND_TIGHT = 15
# Whole frames (no box): the target found, sound, in 13 of 16 (bench/foreign.py, 2026-12-20: 8 before the window
# search, measure.frame_windows, then 12; 2026-12-24: 13, c000's tube reached past its side pair's middle rows,
# core_tube._stub); pinned at the count, so that losing one frame fails.
FOREIGN_MIN_MEASURED_WHOLE = 13
FOREIGN_MIN_SOUND_PATROL = 14
# Trusted readings (no low_match_score either) with the tight box: 1 of 15 while a side pair's score counted only
# the stubs the localiser saw on its quarter-size image (80 px tall at least; the sample's tubes stand out 17-96
# px); 9 of 15 since the core tube the measurement finds counts (bobbin.measure_candidate, 2026-12-25), 10 with the
# outline's evidence counted on its own rows (side_pairs._outline_evidence). Pinned at the count, so that the flag
# falling back to every reading fails.
FOREIGN_MIN_TRUSTED_TIGHT = 10
# |error| <= 3 sigma, of the readings: measured 13 of 13 (tight) and 11 of 11 (patrol; 14 of 14 and 12 of 12 at
# stop 25) since the located sides' bias enters the sigma (edges.located_bias_px; 12 of 13 and 10 of 11 before:
# c015 at 5.2 sigma). Pinned at 0.95, so that one reading out fails either mode.
FOREIGN_MIN_WITHIN_3_SIGMA = 0.95
# ... and the sigma must not be merely wide: the median |error| / sigma measured 0.23 in both modes (0.5 before the
# located bias). Pinned at 0.15, so that doubling every sigma fails.
FOREIGN_MIN_MEDIAN_Z = 0.15
# Every sound reading: worst |error| measured 0.36 mm (c004: a side 0.7 px inside where the bobbin's shadow meets
# it; c015: 0.35 mm, two sides 0.2-0.3 px out), pinned at 2.5x that.
FOREIGN_SOUND_MM = 0.9
# Cores on the foreign sample, tight box: 10 of the 13 readings measure the core (it shows in all 16 frames), errors
# -0.06 ... +0.39 mm (median +0.016 mm). Pinned: the count, each within 2.5x the worst, the median within 0.05 mm
# (adding 0.1 mm to every core fails it). Stop 25: 11 of 14 (c005, read in its box grown by 20 %, at 817 mm, outside
# the working range: +1.11 mm, the worst; the others -0.06 ... +0.39 mm, median +0.023 mm). Each pinned at 1.5 mm,
# 1.35x the worst: 2.5x would let a core 3 mm off pass; the median pin is what guards the accuracy.
# 2026-12-22: 12 of 15 (c009, a nearly empty bobbin: core 0.78 of the package, beyond core_tube.RADIUS_RANGE's 0.75
# before; +0.045 mm). Later on 2026-12-22: 13 of 15 (c004, +0.006 mm: the right eye had taken texture lines on the
# yarn below a side pair that spans only the package's middle for the tube, 10 mm off; core_tube now reads the
# same end of the tube in both eyes where it can).
FOREIGN_MIN_CORES_TIGHT = 13
FOREIGN_CORE_MM = 1.5
# Whole frames (2026-12-24): 13 cores measured among the readings of the frames' bobbins (targets and neighbours),
# all within 0.40 mm (c000's target now among them); c009's neighbour, which read a 31.5 mm "tube" on brick joints
# for its 19.4 mm one, is no longer reported (the tube starts where its package's own lines end,
# ``core_tube._end_allowance``). The floor is one less than the 13, so that a core lost is seen, not a wrong one
# bought back.
FOREIGN_MIN_CORES_WHOLE = 12
FOREIGN_CORE_MEDIAN_MM = 0.05
# The median error of the sound readings: measured +0.006 mm (tight) and +0.007 mm (patrol), pinned at 0.05 mm,
# so that adding 0.1 mm to every radius fails (checked by doing it).
FOREIGN_SOUND_MEDIAN_MM = 0.05
# The step model on analytic steps (tests/test_edges.py: flat plateaus 0.08 / 0.40 linear, noise 1.5 levels). Sharp
# (optics only): mean offset 0.001-0.002 px, scatter 0.055 px; pinned at 0.02 / 0.12. Smeared by 6-8 px, sampled
# beyond the ramp (edges.wide_offsets): mean -0.046 ... +0.037 px, scatter 0.25-0.37 px; pinned at 0.1 / 0.6.
STEP_SHARP_MEAN_PX = 0.02
STEP_SHARP_SCATTER_PX = 0.12
STEP_SMEARED_MEAN_PX = 0.1
STEP_SMEARED_SCATTER_PX = 0.6
# A nearly empty bobbin's core (core tube 0.85-0.9 of the package's radius; core_tube.RADIUS_RANGE up to 0.92 since
# 2026-12-22): on 30 renders of bench_scene (seeds 500-529, radius 24-40 mm, ratios 0.6-0.9) the cores at 0.78-0.9
# measured in 14 of 15, within 0.10 mm (0 of 11 at 0.85-0.9 before); the test's own workshop scene at 600 mm reads
# -0.20 mm (its lab scenes -0.03 and -0.10). Pinned at 1.5x the worst seen: a core a third of a pixel off fails.
CORE_NEAR_EMPTY_MM = 0.3
