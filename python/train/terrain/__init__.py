"""Paper 2: terrain classification. Map colours decoded into classes (classes), the classifier's
training patches, network, task and export, and the terrain map the node's
``--measurement brief|terrain-counts|object-counts`` reads (terrain_map)."""
