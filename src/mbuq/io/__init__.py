"""mbuq.io: reading problem files (format: docs/problem-files.md)."""

from .problem_file import SECTIONS, load, loads

__all__ = ["load", "loads", "SECTIONS"]
