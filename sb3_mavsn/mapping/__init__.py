"""Top-down maps: the 5 cm semantic map, the scene-prior graph and the key-object map."""
