"""Rendered views of a shape and the per-pixel features lifted from them (embedded descriptors or a ViT)."""
