"""The dirlight scene generator's modules, driven by assets/make_scenes.py (the entry point: run
that, not this package): glb (the GLB container: write, read, patch the JSON), texture_maps
(sRGB conversions and the TextureSet container with its PNG maps), textures (the procedural textures and
the noise they are made from), transforms (rotation / affine matrices), mesh (MeshBuilder's
primitives, box-mapped uvs, Mesh with its tangents), gltf (Material, SceneData and the glTF
assembly), scene_toml (the scene.toml writer and camera entries), conventions (the lighting and
OVERLAP every scene shares), cornell / courtyard / room (one scene each), props (the courtyard's
table and the room's crate) and output (where and how the files are written)."""
