"""emcontact.contact."""
