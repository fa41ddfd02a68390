"""crashrecon: reconstruction of two-vehicle road collisions from their rest positions."""
