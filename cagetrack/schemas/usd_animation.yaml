# Layout of results/<capture>/export/cage_animation.usd, written by stages/export.py
# (cagetrack.export.usd.write_usd). A USD file follows USD's own schemas (UsdGeom);
# this file says which prims and attributes cagetrack puts in it.
format: cagetrack_usd_animation
format_version: 1
layer_metadata:
  defaultPrim: "the root prim below"
  startTimeCode: "first frame number"
  endTimeCode: "last frame number"
  timeCodesPerSecond: "the capture's fps (time codes are frame numbers)"
  framesPerSecond: "the capture's fps"
  upAxis: "Y or Z; an x-up capture is written Y-up with the root rotated +90 degrees about Z"
  metersPerUnit: "from the capture's units (m 1, cm 0.01, mm 0.001, km 1000, in 0.0254, ft 0.3048)"
  customLayerData: "format (cagetrack_usd_animation), format_version, cagetrack_version, capture, units"
prims:
  /<capture>:
    type: Xform
    description: "the capture's name as a USD identifier (non-word characters become _)"
  /<capture>/Mesh:
    type: Mesh
    description: "the regenerated template, H @ cage of each frame"
    attributes:
      points: "point3f[], time-sampled at every frame, scene units"
      extent: "float3[2], time-sampled"
      faceVertexCounts: "int[], all 3"
      faceVertexIndices: "int[], the template's triangles, 0-based"
      subdivisionScheme: "none"
      orientation: "rightHanded (counter-clockwise seen from outside)"
      primvars:displayColor: "constant colour"
  /<capture>/Cage:
    type: Mesh
    description: "the fitted cage of each frame; attributes as for Mesh"
    attributes:
      primvars:displayOpacity: "constant 0.3 (see-through)"
      doubleSided: "true"
