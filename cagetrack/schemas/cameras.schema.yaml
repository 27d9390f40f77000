$schema: https://json-schema.org/draft/2020-12/schema
$id: https://cagetrack.invalid/schemas/cameras.schema.yaml
title: cagetrack cameras file
description: >-
  Calibrated cameras of a capture rig. Conventions follow OpenCV: x_cam = R x_world + t,
  the camera looks along +z, image x right and y down, the centre of the top-left pixel
  is (0, 0).
type: object
required: [format_version, cameras]
additionalProperties: false
properties:
  format_version:
    description: Version of this file format; always 1.
    const: 1
  cameras:
    description: The cameras, each with a unique name.
    type: array
    minItems: 1
    items:
      $ref: "#/$defs/camera"
$defs:
  row3:
    description: A row of three numbers.
    type: array
    minItems: 3
    maxItems: 3
    items: {type: number}
  row4:
    description: A row of four numbers.
    type: array
    minItems: 4
    maxItems: 4
    items: {type: number}
  camera:
    description: >-
      One camera, given either by intrinsics K, rotation R, translation t and optional
      distortion dist, or by a 3x4 projection matrix P (without distortion).
    type: object
    required: [name, width, height]
    additionalProperties: false
    properties:
      name:
        description: Identifier of the camera, used to name its images.
        type: string
        minLength: 1
      width:
        description: Image width in pixels.
        type: integer
        minimum: 1
      height:
        description: Image height in pixels.
        type: integer
        minimum: 1
      K:
        description: >-
          3x3 intrinsic matrix in pixels, rows of [fx, skew, cx], [0, fy, cy], [0, 0, 1].
        type: array
        minItems: 3
        maxItems: 3
        items: {$ref: "#/$defs/row3"}
      R:
        description: 3x3 world-to-camera rotation matrix (orthonormal, determinant +1).
        type: array
        minItems: 3
        maxItems: 3
        items: {$ref: "#/$defs/row3"}
      t:
        description: Translation in scene units, x_cam = R x_world + t.
        $ref: "#/$defs/row3"
      dist:
        description: >-
          OpenCV distortion coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx,
          ty]]]]): 0, 4, 5, 8, 12 or 14 numbers; omitted or empty means none.
        type: array
        items: {type: number}
        anyOf:
          - maxItems: 0
          - {minItems: 4, maxItems: 5}
          - {minItems: 8, maxItems: 8}
          - {minItems: 12, maxItems: 12}
          - {minItems: 14, maxItems: 14}
      P:
        description: 3x4 projection matrix K [R | t], defined up to scale.
        type: array
        minItems: 3
        maxItems: 3
        items: {$ref: "#/$defs/row4"}
    oneOf:
      - description: Intrinsics and pose.
        required: [K, R, t]
        not: {required: [P]}
      - description: Projection matrix.
        required: [P]
        not:
          anyOf:
            - required: [K]
            - required: [R]
            - required: [t]
            - required: [dist]
