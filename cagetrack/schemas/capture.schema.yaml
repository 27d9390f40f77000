$schema: "https://json-schema.org/draft/2020-12/schema"
title: cagetrack capture manifest (capture.yaml)
description: >
  Describes a multi-view capture folder: the calibrated cameras, optional images and
  silhouettes, and either the reconstructed mesh sequence in full correspondence
  (meshes: the fit mode) or a template and the observations to track it from
  (reconstructions and/or silhouettes: the track mode). Paths are relative to the folder
  holding capture.yaml and stay inside it; patterns are Python format strings with the
  fields {frame} (an integer) and {camera} (a camera name).
type: object
additionalProperties: false
required: [format_version, name, frames, cameras]
properties:
  format_version:
    description: Version of this manifest format; 1.
    const: 1
  name:
    description: Short name; results go to results/<name>/.
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
  units:
    description: Length unit of all positions (informative), e.g. m.
    type: string
    default: m
  up:
    description: World up axis (informative).
    enum: [x, y, z]
    default: y
  fps:
    description: Frame rate of the capture, frames per second.
    type: number
    exclusiveMinimum: 0
    default: 30
  frames:
    description: Frame numbers first..last (inclusive) every step.
    type: object
    additionalProperties: false
    required: [first, last]
    properties:
      first: {type: integer, minimum: 0, description: First frame number.}
      last: {type: integer, minimum: 0, description: Last frame number (inclusive).}
      step: {type: integer, minimum: 1, default: 1, description: Step between frames.}
  meshes:
    description: "Fit mode: pattern of the per-frame meshes (OBJ or PLY), all with the template's vertex count and triangles. Without it the capture is tracked."
    type: string
  template:
    description: "Template (rest pose) mesh; default the first frame's mesh. Required without meshes: the body in roughly the first frame's pose."
    type: string
  reconstructions:
    description: "Track mode: pattern of per-frame reconstructions corresponding to nothing: a point cloud (PLY, with or without normals) or a mesh (OBJ/PLY) of any vertex count and topology."
    type: string
  ground_truth:
    description: "Track mode: pattern of per-frame meshes in correspondence with the template, used only to score the track, never to make it."
    type: string
  cage:
    description: Optional closed 2-manifold cage around the template (OBJ or PLY); generated when absent.
    type: string
  cameras:
    description: Camera calibration, either a cameras file or MIT-style projection matrices.
    oneOf:
      - type: object
        additionalProperties: false
        required: [file]
        properties:
          file: {type: string, description: "YAML cameras file (schemas/cameras.schema.yaml)."}
      - type: object
        additionalProperties: false
        required: [pmat, names, width, height]
        properties:
          pmat: {type: string, description: "Pattern of 3x4 projection-matrix text files, e.g. calibration/Camera{camera}.Pmat.cal."}
          names:
            description: Camera names substituted for {camera}, e.g. ["1", "2"].
            type: array
            minItems: 1
            items: {type: [string, integer], pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
          width: {type: integer, minimum: 1, description: Image width in pixels.}
          height: {type: integer, minimum: 1, description: Image height in pixels.}
  images:
    description: Optional pattern of the camera images, e.g. images/Image{camera}_{frame:04d}.png.
    type: string
  silhouettes:
    description: Optional pattern of the silhouette masks, e.g. silhouettes/Silhouette{camera}_{frame:04d}.png.
    type: string
  backgrounds:
    description: Optional pattern of static background images per camera, e.g. backgrounds/Background{camera}.png.
    type: string
