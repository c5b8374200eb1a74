"""Imports an `svi export` grid into Blender, headless, and renders it with
Cycles: the check that Blender sees one volume with a float grid "density"
(not chunk grids), placed where the store's geometry puts it.

    blender -b --factory-startup -P bench/blender-import.py -- OUT.vdb IMAGE.png
"""
import sys

import bpy

vdb, image = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.object.volume_import(filepath=vdb, align="WORLD", location=(0, 0, 0))
obj = bpy.context.object
volume = obj.data
volume.grids.load()
grids = {g.name: g.data_type for g in volume.grids}
print(f"blender: {obj.name}: grids {grids}")
assert grids == {"density": "FLOAT"}, grids

# Camera on the volume's axis, framing its bounding box; the volume's own
# material (Principled Volume reads "density").
corners = [obj.matrix_world @ __import__("mathutils").Vector(c) for c in obj.bound_box]
lo = [min(c[i] for c in corners) for i in range(3)]
hi = [max(c[i] for c in corners) for i in range(3)]
centre = [(a + b) / 2 for a, b in zip(lo, hi)]
print(f"blender: bounds {[round(v, 2) for v in lo]} .. {[round(v, 2) for v in hi]}")
mat = bpy.data.materials.new("density")
mat.use_nodes = True
nodes = mat.node_tree.nodes
nodes.clear()
shader = nodes.new("ShaderNodeVolumePrincipled")
shader.inputs["Density"].default_value = 20.0
out = nodes.new("ShaderNodeOutputMaterial")
mat.node_tree.links.new(shader.outputs["Volume"], out.inputs["Volume"])
volume.materials.append(mat)
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
bpy.context.scene.collection.objects.link(cam)
cam.location = (centre[0], centre[1] - 3 * (hi[1] - lo[1]), centre[2])
cam.rotation_euler = (1.5708, 0, 0)
bpy.context.scene.camera = cam
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
bpy.context.scene.collection.objects.link(sun)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 16
scene.cycles.use_denoising = False
scene.render.resolution_x = scene.render.resolution_y = 128
scene.render.filepath = image
bpy.ops.render.render(write_still=True)
print(f"blender: rendered {image}")
