"""Closed-loop evaluation in the simulator, offline metrics on real data, reports."""
