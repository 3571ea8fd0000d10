"""The coder tool: detected static poses coded by hand from their 2-D images (paper IV.C)."""
