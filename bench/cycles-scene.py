"""Renders with Blender's Cycles the scene an `svi render --technique path`
describes, headless, for the side-by-side comparison (cycles-compare.sh):

    blender -b --factory-startup -P bench/cycles-scene.py -- SCENE.json OUT.exr SAMPLES SEED

SCENE.json holds what both renderers are given (docs/rendering.md, "path",
and "The EXR header" for the conventions):

- "vdb": the store's level 0 from `svi export` (raw values, grid "density",
  the store's index-to-world transform), so that Cycles interpolates the same
  values svi does; "tf": the two control points [[v0, a0], [v1, a1]] of a
  ramp of opacity, applied here in the shader as svi applies it per sample:
  sigma_t = -ln(1 - alpha(v)) / "deltaRef" per world unit; "albedo" (RGB);
- "eye", "target", "up", "vfovDegrees", "width", "height": svi's camera
  (a ray through each pixel's centre: a box filter of 0.01 pixel here);
- "sun": the direction light travels and svi's intensity Ll (irradiance
  4 pi Ll, Cycles' sun strength); "environment": the uniform radiance
  ka La that escaping paths bring back (the world colour);
- "bounces": scattering events per path (svi's count); "stepRate": Cycles' volume step
  rate (Blender 3.4 ray-marches heterogeneous volumes; on smoke.vdb 1, its
  default, 0.25 and 0.1 gave images equally far from svi's).

Prints one line "cycles: {json}" with the render's wall time (scene sync
included) and the samples.
"""
import json
import math
import sys
import time

import bpy
from mathutils import Matrix, Vector

scene_file, out, samples, seed = sys.argv[sys.argv.index("--") + 1:][:4]
s = json.load(open(scene_file))
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene

# The volume, at the transform of its grid (object at the identity).
bpy.ops.object.volume_import(filepath=s["vdb"], align="WORLD", location=(0, 0, 0))
obj = bpy.context.object
# Blender 3.4 takes voxel (i, j, k) to stand for the cell [i, i + 1) of index
# space (the object's bounds run from the first voxel's index to one past the
# last), where OpenVDB and svi put its value at index (i, j, k) itself: half a
# voxel apart. Moved back by half a voxel, the two images differ least
# (docs/rendering.md, "path: against Blender Cycles").
obj.data.grids.load()
obj.location = -(obj.data.grids[0].matrix_object.to_3x3() @ Vector((0.5, 0.5, 0.5)))
obj.data.render.precision = "FULL"
obj.data.render.clipping = 0.0  # no voxel dropped as empty
obj.data.render.space = "WORLD"
obj.data.render.step_size = 0.0  # automatic: from the voxel size (scaled by the step rate)

# The medium: sigma_t from the ramp, albedo c: scatter c sigma_t plus absorb (1 - c) sigma_t.
(v0, a0), (v1, a1) = s["tf"]
mat = bpy.data.materials.new("svi medium")
mat.use_nodes = True
nodes, links = mat.node_tree.nodes, mat.node_tree.links
nodes.clear()
attr = nodes.new("ShaderNodeAttribute")
attr.attribute_type = "GEOMETRY"
attr.attribute_name = "density"
ramp = nodes.new("ShaderNodeMapRange")
ramp.clamp = True
ramp.inputs["From Min"].default_value = v0
ramp.inputs["From Max"].default_value = v1
ramp.inputs["To Min"].default_value = a0
ramp.inputs["To Max"].default_value = a1
links.new(attr.outputs["Fac"], ramp.inputs["Value"])
transmit = nodes.new("ShaderNodeMath")
transmit.operation = "SUBTRACT"
transmit.inputs[0].default_value = 1.0
links.new(ramp.outputs["Result"], transmit.inputs[1])
log = nodes.new("ShaderNodeMath")
log.operation = "LOGARITHM"
log.inputs[1].default_value = math.e
links.new(transmit.outputs["Value"], log.inputs[0])
sigma = nodes.new("ShaderNodeMath")
sigma.operation = "MULTIPLY"
sigma.inputs[1].default_value = -1.0 / s["deltaRef"]
links.new(log.outputs["Value"], sigma.inputs[0])
albedo = (*s["albedo"], 1.0)
scatter = nodes.new("ShaderNodeVolumeScatter")
scatter.inputs["Color"].default_value = albedo
scatter.inputs["Anisotropy"].default_value = 0.0
absorb = nodes.new("ShaderNodeVolumeAbsorption")
absorb.inputs["Color"].default_value = albedo
links.new(sigma.outputs["Value"], scatter.inputs["Density"])
links.new(sigma.outputs["Value"], absorb.inputs["Density"])
both = nodes.new("ShaderNodeAddShader")
links.new(scatter.outputs["Volume"], both.inputs[0])
links.new(absorb.outputs["Volume"], both.inputs[1])
output = nodes.new("ShaderNodeOutputMaterial")
links.new(both.outputs["Shader"], output.inputs["Volume"])
obj.data.materials.append(mat)


def frame_towards(back, up_hint):
    """A rotation whose local +Z is `back` and +Y as close to `up_hint` as it gets."""
    z = back.normalized()
    x = up_hint.cross(z)
    if x.length < 1e-6:
        x = Vector((1, 0, 0)).cross(z)
    x.normalize()
    y = z.cross(x)
    return Matrix((x, y, z)).transposed().to_4x4()


# The camera: looks down its local -Z with +Y up; the vertical field of view.
eye, target, up = Vector(s["eye"]), Vector(s["target"]), Vector(s["up"])
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
cam.matrix_world = Matrix.Translation(eye) @ frame_towards(eye - target, up)
cam.data.sensor_fit = "VERTICAL"
cam.data.angle_y = math.radians(s["vfovDegrees"])
cam.data.clip_start = 1e-3
cam.data.clip_end = 1e6
scene.camera = cam

# The sun: light travels along its local -Z; strength is irradiance.
travel, intensity = Vector(s["sun"]["direction"]), s["sun"]["intensity"]
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
scene.collection.objects.link(sun)
sun.matrix_world = frame_towards(-travel, Vector((0, 0, 1)) if abs(travel.z) < 0.9 else Vector((0, 1, 0)))
sun.data.energy = 4 * math.pi * intensity
sun.data.angle = 0.0

world = bpy.data.worlds.new("uniform")
world.use_nodes = True
background = world.node_tree.nodes["Background"]
background.inputs["Color"].default_value = (*s["environment"], 1.0)
background.inputs["Strength"].default_value = 1.0
scene.world = world

r, c = scene.render, scene.cycles
r.engine = "CYCLES"
c.device = "CPU"
r.threads_mode = "FIXED"
r.threads = s.get("threads", 2)
r.resolution_x, r.resolution_y, r.resolution_percentage = s["width"], s["height"], 100
r.film_transparent = True  # premultiplied RGBA, alpha = 1 - T, as svi's EXR
r.image_settings.file_format = "OPEN_EXR"
r.image_settings.color_depth = "32"
r.image_settings.color_mode = "RGBA"
scene.view_settings.view_transform = "Standard"
c.samples = int(samples)
c.seed = int(seed)
c.use_adaptive_sampling = False
c.use_denoising = False
c.pixel_filter_type = "BOX"
c.filter_width = 0.01
# svi's bounces count scattering events; Cycles' count the bounces after
# the first (its bounce 0 lights the first scattering directly): at svi's 1
# and Cycles' 0 the two images' sums agree to 0.14 %, at 1 and 1 Cycles'
# is 32 % brighter.
c.max_bounces = c.volume_bounces = max(0, s["bounces"] - 1)
c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0
c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
c.volume_step_rate = s["stepRate"]
c.volume_max_steps = 100000
r.filepath = out
t0 = time.time()
bpy.ops.render.render(write_still=True)
seconds = time.time() - t0
print("cycles: " + json.dumps({"samples": int(samples), "seed": int(seed), "seconds": round(seconds, 3), "out": out}))
