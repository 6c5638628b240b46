"""Symbolic derivation of robot dynamics and C export."""
