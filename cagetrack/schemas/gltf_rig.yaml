# Layout of results/<capture>/export/cage_rig.glb (and rebind/<mesh>/cage_rig.glb),
# written by stages/export.py and stages/rebind.py (cagetrack.export.gltf). A glTF 2.0
# binary (one JSON chunk, one BIN chunk, one buffer); this file says which nodes,
# accessors and extras cagetrack puts in it. glTF is in metres with +Y up: positions are
# converted from the capture's units and up axis (z-up: -90 degrees about X; x-up: +90
# degrees about Z).
format: cagetrack_gltf_rig
format_version: 1
asset:
  version: "2.0"
  generator: "cagetrack <version>"
  extras: "format (cagetrack_gltf_rig), format_version, capture, fps, frames (the frame numbers), units and up (of the capture, before conversion), weights (skin weights per vertex, k)"
nodes:
  "0":
    name: "<capture>"
    description: "identity transform, the parent of the joints; the skin's skeleton"
  "1 .. n":
    name: "cage_000, cage_001, ... (three digits or more)"
    description: "one joint per cage vertex, in cage vertex order; translation the rest cage vertex, metres"
  "n + 1":
    name: Mesh
    description: "mesh 0 with skin 0: the template (or the rebound mesh); a scene root, as skinned meshes should be"
  "n + 2":
    name: Cage
    description: "mesh 1 with skin 0: the cage, each vertex bound to its own joint with weight 1; a scene root"
skins:
  "0":
    joints: "nodes 1 .. n"
    inverseBindMatrices: "MAT4 float accessor: a translation by minus each rest cage vertex (column-major)"
    skeleton: "node 0"
meshes:
  "0":
    name: Mesh
    attributes:
      POSITION: "VEC3 float: the skin's regeneration of the rest cage, sum_j w_j rest_j, with min and max"
      JOINTS_0 .. JOINTS_<s-1>: "VEC4 unsigned byte (n <= 256) or unsigned short: s = ceil(k / 4) sets of four cage vertices"
      WEIGHTS_0 .. WEIGHTS_<s-1>: "VEC4 float: their weights, >= 0, each vertex's summing to 1 in float32; zeros pad the last set"
    indices: "SCALAR unsigned short (at most 65535 vertices) or unsigned int: triangles, counter-clockwise seen from outside"
    material: "mesh: opaque"
  "1":
    name: Cage
    attributes: "POSITION (the rest cage), JOINTS_0 (each vertex's own joint), WEIGHTS_0 (1, 0, 0, 0)"
    material: "cage: alpha 0.3, blended, double-sided"
animations:
  "0":
    name: "<capture>"
    samplers: "one per joint: input the key times frame / fps seconds (SCALAR float, shared, with min and max), output the joint's positions at every frame (VEC3 float, metres), LINEAR"
    channels: "one per joint: target its node, path translation"
