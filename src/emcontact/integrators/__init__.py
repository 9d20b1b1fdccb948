"""emcontact.integrators."""
