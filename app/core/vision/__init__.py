"""The measurement core: pure functions over numpy arrays (no web, database or camera imports).

Modules, top-down:
- ``camera``: stereo calibration model, rectification, the calibration file format.
- ``calibrate``: Zhang's chessboard calibration with outlier views dropped.
- ``localise``: contours and the centroid-distance template match of the paper (Sec. 3.2, 4.2).
- ``sides``, ``side_pairs``: the package as a pair of long straight sides, where no closed contour is found.
- ``edges``: sub-pixel silhouette edge points along many rows (in linear light, ``tone``), and robust line fits.
- ``limb``: the silhouette of a limb darker than the wall.
- ``solver``: tangent planes to the package, axis direction, the bisector solver (Sec. 3.1) and Eq. 6.
- ``baselines``: the monocular and SGBM methods of the paper's Table 1.
- ``methods``: the radius methods by name (geometric, lsq and the two baselines): solver and radius source.
- ``silhouettes``: a package's sides in each eye, and the four tangents one circle fits.
- ``match``, ``straightness``, ``core_tube``, ``separate``: the right eye's match, the sides' bends, the core
  tube about the solved axis, the colour plane that separates yarn from wall.
- ``shape``: cylinder, cone or neither.
- ``measure``: the pipeline from a stereo pair to typed bobbin results.
- ``trace``, ``draw``: what one measurement saw, and its picture (``measure --debug``).

The renderer lives in ``app.simulation``; nothing here imports it.
"""
