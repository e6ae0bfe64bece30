"""Figures and tables for the engineer's report."""
