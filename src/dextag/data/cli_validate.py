"""`dextag data validate FILE…`: check datasets against the schema; every failure one line, exit 2."""

from __future__ import annotations

import argparse

from dextag.data.layout import load_layout
from dextag.data.validate import validate_file
from dextag.errors import ValidationError


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="dextag data validate", description=__doc__)
    parser.add_argument("files", nargs="+", help="HDF5 dataset files")
    parser.add_argument("--layout", default=None, help="glove layout JSON (default: packaged)")
    args = parser.parse_args(argv)
    layout = load_layout(args.layout)
    problems = []
    for path in args.files:
        found = validate_file(path, layout)
        problems += found
        if not found:
            print(f"{path}: ok")
    if problems:
        raise ValidationError(problems)
    return 0
