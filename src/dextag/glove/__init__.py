"""The tactile glove's 24x32 map: which cells belong to which hand region (`glove.layout`, `glove_layout.json`).

Below `data` (the Demo record, importers, calibration) and `tactile` (the simulated sensor writes the same map),
which both read it.
"""
