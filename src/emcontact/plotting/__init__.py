"""emcontact.plotting."""
