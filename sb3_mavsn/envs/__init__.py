"""Gymnasium and PettingZoo environments (no SB3 import here)."""
