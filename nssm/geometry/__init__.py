"""Geometry of triangle meshes shared by every stage: topology, triangles, rotations, geodesics, PL surfaces."""
