"""Meshes: the Mesh value, structured generators, topology and file import."""
