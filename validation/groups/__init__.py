"""The report's check groups, one module each (the older ones still in validation.checks)."""
