"""Demonstration data: the `Demo` record, HDF5 store, validation, calibration, import (glove layout: `dextag.glove`).

Submodules are imported explicitly (`from dextag.data.store import open_dataset`); this package
imports nothing heavy on its own so that `dextag data --help` stays instant.
"""
