"""Demonstration data: the `Demo` record, HDF5 store, validation, glove layout, calibration, import.

Submodules are imported explicitly (`from dextag.data.store import open_dataset`); this package
imports nothing heavy on its own so that `dextag data --help` stays instant.
"""
