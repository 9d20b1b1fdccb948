"""emcontact.scenario."""
