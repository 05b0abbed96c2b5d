"""swarmpc-scipy-de: scipy's differential evolution as a swarmpc solver.

Installed, it registers the solver ``"scipy_de"`` through the ``swarmpc.solvers`` entry
point; ``swarmpc run --solver scipy_de`` or ``[solver] name = "scipy_de"`` then use it.
"""

from swarmpc_de.solver import DifferentialEvolutionSolver

__all__ = ["DifferentialEvolutionSolver"]
__version__ = "0.1.0"
