"""One error type for bad input. Only `dextag.cli` catches it: one line on stderr, exit code 2."""


class DextagError(Exception):
    """A user-facing error. The message is one line: `FILE:where: what was expected, what was found`."""

    exit_code = 2


class ValidationError(DextagError):
    """A file broke the schema. `problems` holds every failure line, not only the first."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems) if self.problems else "validation failed")
