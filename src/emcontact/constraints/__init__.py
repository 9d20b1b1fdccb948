"""emcontact.constraints."""
