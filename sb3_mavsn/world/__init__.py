"""The world model at the bottom of every layer: the object catalog and its categories, the label
ids, the scene model, an agent's pose and the camera geometry. Pure data and geometry, importing
nothing else of the package (docs/architecture.md)."""
