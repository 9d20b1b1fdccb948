"""emcontact.assembly."""
