"""The STL language: grammar -> IR, printer, static checks, semantics.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""

from pinstt.stl.ir import Spec
from pinstt.stl.parser import parse, parse_file
from pinstt.stl.printer import format_formula, format_spec

__all__ = ["Spec", "parse", "parse_file", "format_spec", "format_formula"]
