"""The barrier certificate's QP with casadi's ``conic`` interface (DAQP): the testbed's fast solver.

Robotarium servers have no casadi, so this lives apart from controllers/barrier_certificates.py, which
packages ship; pass ``solve_casadi`` as its ``solve``. ``SOLVERS`` names every solver the testbed offers.
"""

from __future__ import annotations

import functools

import casadi
import numpy as np

from controllers.barrier_certificates import QpSolver, solve_cvxopt


@functools.lru_cache(maxsize=32)
def _daqp(variables: int, rows: int):
    """A DAQP conic solver for dense problems of this size (building one costs more than a solve)."""
    problem = {"h": casadi.Sparsity.dense(variables, variables), "a": casadi.Sparsity.dense(rows, variables)}
    return casadi.conic("barrier", "daqp", problem, {"error_on_fail": False})


def solve_casadi(desired: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray | None, str]:
    """min ||u - desired||^2 s.t. A u <= b with DAQP; a failed or infeasible solve returns (None, status)."""
    size = len(desired)
    solver = _daqp(size, len(A))
    solution = solver(h=casadi.DM(2.0 * np.eye(size)), g=casadi.DM(-2.0 * desired), a=casadi.DM(A),
                      lba=-casadi.inf, uba=casadi.DM(b))
    status = solver.stats().get("return_status", "")
    if not solver.stats().get("success", False):
        return None, f"casadi/daqp: {status or 'failed'}"
    x = np.array(solution["x"]).ravel()
    if not np.isfinite(x).all() or (A @ x - b).max() > 1e-5:
        return None, "casadi/daqp: infeasible"
    return x, "optimal"


SOLVERS: dict[str, QpSolver] = {"cvxopt": solve_cvxopt, "casadi": solve_casadi}
