"""The building step in portable C (bear_step.c), its data block (block.py) and its Python binding (cstep.py)."""

from .cstep import CStep, build_info, c_library, stepper

__all__ = ["CStep", "build_info", "c_library", "stepper"]
