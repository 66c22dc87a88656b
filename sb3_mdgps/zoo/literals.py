"""The safe literal parser of config strings and command-line values, which lives with the run
folders it reads (:mod:`sb3_mdgps.run_folder.literals`); re-exported for the runner."""

from sb3_mdgps.run_folder.literals import (
    ALLOWED_NAMES,
    LiteralError,
    parse_key_values,
    parse_literal,
    parse_value,
)

__all__ = ["ALLOWED_NAMES", "LiteralError", "parse_key_values", "parse_literal", "parse_value"]
