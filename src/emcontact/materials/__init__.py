"""emcontact.materials."""
