"""Seamless parameterisation onto the square: cone selection, cutting to a disk, SLIM."""
