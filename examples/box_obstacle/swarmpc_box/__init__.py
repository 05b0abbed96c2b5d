"""swarmpc-box-obstacle: an axis-aligned box obstacle (buildings) for swarmpc.

Installed, it registers the obstacle kind ``"box"`` through the ``swarmpc.obstacles``
entry point; scenario files then use ``kind = "box"`` in ``[[obstacles]]``.
"""

from swarmpc_box.box import Box

__all__ = ["Box"]
__version__ = "0.1.0"
