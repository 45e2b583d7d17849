"""Operator notices (issue 10, build 7)."""
