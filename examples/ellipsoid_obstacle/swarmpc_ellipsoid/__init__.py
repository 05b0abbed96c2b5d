"""swarmpc-ellipsoid-obstacle: an axis-aligned ellipsoid obstacle for swarmpc.

Installed, it registers the obstacle kind ``"ellipsoid"`` through the ``swarmpc.obstacles``
entry point; scenario files then use ``kind = "ellipsoid"`` in ``[[obstacles]]``.
"""

from swarmpc_ellipsoid.ellipsoid import Ellipsoid

__all__ = ["Ellipsoid"]
__version__ = "0.1.0"
