"""emcontact.elements."""
