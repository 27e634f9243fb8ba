"""dirlight baker: scenes in, spherical-harmonics lightmaps out (no GL in this package)."""
