"""Runs composed: sweeps, the reproduction of the paper, and the Theorem 1 analysis."""
