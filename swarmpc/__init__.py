"""swarmpc: model-predictive formation control of UAV swarms.

Implements the variable-horizon MPC-APCMPIO controller of Liao et al. (2023), "UAV swarm
formation reconfiguration control based on variable-stepsize MPC-APCMPIO algorithm",
Sci China Inf Sci 66(11):212207, as a plugin framework (motion models, obstacle primitives,
solvers) with CasADi/IPOPT as the gradient-based reference solver of the same problem.

``import swarmpc`` is light: casadi, fcl, numba and matplotlib are imported only when a part
that needs them is used.
"""

from swarmpc.framework.core.errors import (
    ConfigurationError,
    MissingDependencyError,
    PluginError,
    SolverError,
    SwarmpcError,
)

__version__ = "0.1.0"

__all__ = [
    "ConfigurationError",
    "MissingDependencyError",
    "PluginError",
    "SolverError",
    "SwarmpcError",
    "__version__",
]
