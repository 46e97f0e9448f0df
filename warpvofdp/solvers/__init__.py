"""Linear solvers: matrix-free preconditioned conjugate gradients, the multigrid V-cycle, the pressure operator."""
