"""The measurement core: pure functions over numpy arrays (no web, database or camera imports).

Modules, top-down:
- ``camera``: stereo calibration model, rectification, the calibration file format.
- ``calibrate``: Zhang's chessboard calibration with outlier views dropped.
- ``localise``: contours and the centroid-distance template match of the paper (Sec. 3.2, 4.2).
- ``edges``: sub-pixel silhouette edge points along many rows, and robust line fits.
- ``solver``: tangent planes to the package, axis direction, the bisector solver (Sec. 3.1) and Eq. 6.
- ``baselines``: the monocular and SGBM methods of the paper's Table 1.
- ``measure``: the pipeline from a stereo pair to typed bobbin results.
- ``synth``: the ray-cast stereo renderer used by tests and benchmarks.
"""
