"""One table of the tolerances the tests hold the measurement core to, with the reason for each."""

# Exact tangent lines in, exact radius out: only floating-point error remains.
SOLVER_EXACT_MM = 1e-6
# The same with 0.02 px of edge noise: the propagated sigma must describe the scatter (z-score check).
SOLVER_NOISY_Z = 3.5
# Rendered scenes: clean lab render in the recommended range, with a calibration estimated from
# rendered chessboards (so calibration error is included).
PIPELINE_LAB_MM = 0.25
# Busy workshop render (clutter, uneven light, neighbours, stacked bobbins, JPEG).
PIPELINE_WORKSHOP_MM = 0.5
# Tilted camera (3 degrees pitch and roll): the axis-direction estimate must remove the bias.
PIPELINE_TILT_MM = 0.35
# Core tube radius measured the same way, on a much narrower target.
CORE_MM = 0.5
# Distance from the left camera to the axis.
DISTANCE_MM = 6.0
