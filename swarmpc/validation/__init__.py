"""Validation: the same MPC instances solved by every solver, closed-loop comparisons, and the
safety and fault sweeps.

The library API the CLI calls (imported on first use, so ``import swarmpc.validation`` stays
light): :func:`validate` (``swarmpc validate``), :func:`safety_sweep` (``swarmpc sweep
safety``) and :func:`fault_sweep` (``swarmpc validate --faults``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["fault_sweep", "safety_sweep", "validate"]

_API = {
    "validate": "swarmpc.validation.campaign",
    "safety_sweep": "swarmpc.validation.safety_flights",
    "fault_sweep": "swarmpc.validation.fault_flights",
}


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'swarmpc.validation' has no attribute {name!r}")
