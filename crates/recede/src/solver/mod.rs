//! The structure-exploiting interior-point solver.
