"""Blender as a client of the rig exports, headless: ``python blender_client.py REQUEST``.

Run in a process of its own (bpy is one Blender per process). REQUEST is a JSON file:
``file`` (.usda or .glb), ``fps`` and ``frames`` (the capture's), ``out`` (an .npz to
write), and ``edit``: ``{"joint": name, "frame": f, "offset": [x, y, z]}``, a move of
one joint in world space, keyed at that frame as an animator would. The scene is set up
as the README says: for glTF the frame rate before the import (Blender places the keys
at time x scene rate) and the frame range from the action after it; for USD the
importer sets the range, and the rate is set after it. Writes to ``out``: the evaluated
mesh in world space at every frame (``mesh``, (F, m, 3)), at the edited frame before
and after the edit (``before``, ``after``), and ``info``, a JSON string: the scene's
frame rate and range, the objects, bones, vertex groups, the key frames of the edited
joint's location and the import's wall time.
"""

import json
import sys
import time

import bpy
import numpy as np


def evaluated(obj) -> np.ndarray:
    """The evaluated mesh of ``obj`` in world space, (m, 3) float64."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    co = np.empty(3 * len(mesh.vertices))
    mesh.vertices.foreach_get("co", co)
    world = np.array(ev.matrix_world)
    ev.to_mesh_clear()
    return co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]


def main(request_path):
    request = json.loads(open(request_path).read())
    path, fps, frames = request["file"], request["fps"], request["frames"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    start = time.perf_counter()
    if path.endswith(".glb"):
        scene.render.fps, scene.render.fps_base = round(fps), 1.0
        result = bpy.ops.import_scene.gltf(filepath=path)
    else:
        result = bpy.ops.wm.usd_import(filepath=path)
        scene.render.fps, scene.render.fps_base = round(fps), 1.0
    seconds = time.perf_counter() - start
    if result != {"FINISHED"}:
        raise RuntimeError(f"import of {path} returned {result}")
    armature = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    action = armature.animation_data.action
    if path.endswith(".glb"):
        scene.frame_start, scene.frame_end = (int(round(f)) for f in action.frame_range)
    mesh = bpy.data.objects["Mesh"]
    positions = []
    for frame in frames:
        scene.frame_set(frame)
        positions.append(evaluated(mesh))

    edit = request["edit"]
    scene.frame_set(edit["frame"])
    before = evaluated(mesh)
    bone = armature.pose.bones[edit["joint"]]
    # Location is in the bone's rest frame: turn the world offset into it.
    to_world = armature.matrix_world.to_3x3() @ bone.bone.matrix_local.to_3x3()
    bone.location = bone.location + to_world.inverted() @ type(bone.location)(edit["offset"])
    bone.keyframe_insert("location", frame=edit["frame"])
    scene.frame_set(edit["frame"] + 1)
    scene.frame_set(edit["frame"])
    after = evaluated(mesh)

    curves = [c for c in _fcurves(action, armature)
              if c.data_path == f'pose.bones["{edit["joint"]}"].location']
    info = {"fps": scene.render.fps / scene.render.fps_base,
            "frame_range": [scene.frame_start, scene.frame_end],
            "objects": {o.name: o.type for o in bpy.data.objects},
            "bones": [b.name for b in armature.data.bones],
            "vertex_groups": len(mesh.vertex_groups),
            "modifiers": [m.type for m in mesh.modifiers],
            "key_frames": sorted({k.co[0] for c in curves for k in c.keyframe_points}),
            "import_seconds": seconds}
    np.savez(request["out"], mesh=np.stack(positions), before=before, after=after,
             info=json.dumps(info))


def _fcurves(action, owner):
    """The F-curves of an action: layered (Blender 4.4 and later) or legacy."""
    if getattr(action, "layers", None):
        slot = owner.animation_data.action_slot
        for layer in action.layers:
            for strip in layer.strips:
                bag = strip.channelbag(slot)
                if bag is not None:
                    yield from bag.fcurves
        return
    yield from action.fcurves


if __name__ == "__main__":
    main(sys.argv[1])
