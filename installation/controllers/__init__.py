"""Controller input (placeholder, filled in below)."""
