"""Fuzzy matches between two shapes: view alignment (yaw) and matches lifted from rendered features."""
