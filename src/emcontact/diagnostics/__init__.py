"""emcontact.diagnostics."""
