"""dirlight: directional lightmaps and sphere-occluder soft shadows (Iwanicki, SIGGRAPH 2013)."""
