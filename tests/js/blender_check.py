"""blender --background --factory-startup --python blender_check.py -- FILE.glb OUT.json FRAME...

Imports a glTF with Blender's own importer (io_import_scene_gltf2) and writes what it built:
the armature's bone names, the skinned mesh, the action's frame range, and every bone's head
in world space at each FRAME (Blender frames after the action's first, at the scene's fps)."""

import json
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1 :]
path, out, frames = args[0], args[1], [int(f) for f in args[2:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
# import_shading="SMOOTH": Debian's Blender 3.4 importer guesses flat faces ("NORMALS", the
# default) with np.bool, which Debian's numpy 1.24 no longer has.
bpy.ops.import_scene.gltf(filepath=path, import_shading="SMOOTH")
armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
arm = armatures[0]
action = arm.animation_data.action if arm.animation_data else None
first = int(round(action.frame_range[0])) if action else 0
poses = []
for frame in frames:
    bpy.context.scene.frame_set(first + frame)
    bpy.context.view_layer.update()
    # Blender is Z-up: the importer turned glTF's Y-up into Z-up (x, y, z) -> (x, -z, y).
    poses.append({b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones})
json.dump(
    {
        "armatures": len(armatures),
        "bones": [b.name for b in arm.data.bones],
        "skinned_meshes": sum(any(m.type == "ARMATURE" for m in o.modifiers) for o in meshes),
        "frame_range": list(action.frame_range) if action else None,
        "fps": bpy.context.scene.render.fps / bpy.context.scene.render.fps_base,
        "poses": poses,
    },
    open(out, "w"),
)
