"""The pure core (functional core, imperative shell): the measurement (``vision``), the rules about yarn,
run-out forecasts and the replacement plan, the vocabulary, and the views the API serves built from them.

Arrays and dataclasses in, typed results out. Nothing here imports the web framework, the database, the
network, the capture worker or the simulation wing: the ruff banned-api rule applies to this folder, and
tests/test_boundaries.py checks every module in it.
"""
