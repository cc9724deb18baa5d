"""Controller: bounded transformations Psi, the two-stage law, feasibility conditions."""
