"""Controllers: pure objects, state in, two valve areas out."""
