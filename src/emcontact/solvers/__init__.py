"""emcontact.solvers."""
