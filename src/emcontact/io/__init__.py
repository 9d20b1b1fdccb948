"""emcontact.io."""
