# Layout of results/<capture>/export/cage_rig.usda (and rebind/<mesh>/cage_rig.usda),
# written by stages/export.py and stages/rebind.py (cagetrack.export.usd_rig). A USD
# file follows USD's own schemas (UsdSkel, UsdGeom); this file says which prims and
# attributes cagetrack puts in it. Linear blend skinning with these identity rotations
# moves a mesh vertex to sum_j w_j c_j over its joints j: the frame's mesh.
format: cagetrack_usd_rig
format_version: 1
layer_metadata:
  defaultPrim: "the root prim below"
  startTimeCode: "first frame number"
  endTimeCode: "last frame number"
  timeCodesPerSecond: "the capture's fps (time codes are frame numbers)"
  framesPerSecond: "the capture's fps"
  upAxis: "Y or Z; an x-up capture is written Y-up with the root rotated +90 degrees about Z"
  metersPerUnit: "from the capture's units (m 1, cm 0.01, mm 0.001, km 1000, in 0.0254, ft 0.3048)"
  customLayerData: "format (cagetrack_usd_rig), format_version, cagetrack_version, capture, units"
prims:
  /<capture>:
    type: SkelRoot
    description: "the capture's name as a USD identifier (non-word characters become _)"
  /<capture>/Skeleton:
    type: Skeleton
    apiSchemas: [SkelBindingAPI]
    description: "one root joint per cage vertex, in cage vertex order"
    attributes:
      joints: "token[]: cage_000, cage_001, ... (three digits or more)"
      bindTransforms: "matrix4d[]: a translation to each rest cage vertex, scene units"
      restTransforms: "matrix4d[]: the same"
    relationships:
      skel:animationSource: "</<capture>/Motion>"
  /<capture>/Motion:
    type: SkelAnimation
    attributes:
      joints: "token[]: as the Skeleton's"
      translations: "float3[], time-sampled at every frame: the cage vertices' positions, scene units"
      rotations: "quatf[]: identity"
      scales: "half3[]: (1, 1, 1)"
  /<capture>/Mesh:
    type: Mesh
    apiSchemas: [SkelBindingAPI]
    description: "the template (or the rebound mesh) at the rest cage, skinned"
    attributes:
      points: "point3f[]: the skin's regeneration of the rest cage, sum_j w_j rest_j, scene units"
      faceVertexCounts: "int[], all 3"
      faceVertexIndices: "int[], the triangles, 0-based"
      subdivisionScheme: "none"
      orientation: "rightHanded (counter-clockwise seen from outside)"
      primvars:displayColor: "constant colour"
      primvars:skel:jointIndices: "int[], vertex interpolation, elementSize k (setting export.rig_weights): each vertex's cage vertices"
      primvars:skel:jointWeights: "float[], vertex interpolation, elementSize k: their weights, >= 0, summing to 1"
      primvars:skel:geomBindTransform: "identity"
    relationships:
      skel:skeleton: "</<capture>/Skeleton>"
  /<capture>/Cage:
    type: Mesh
    apiSchemas: [SkelBindingAPI]
    description: "the rest cage, each vertex bound to its own joint with weight 1 (elementSize 1); see-through (displayOpacity 0.3, doubleSided)"
