"""emcontact.cli."""
