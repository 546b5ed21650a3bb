# tests/validate/blender.py - the Blender side of tests/validate/blender.sh,
# run as  blender -b --factory-startup -P blender.py -- MODE ARGS:
#
#   render GLTF OUT.EXR THETA,PHI LTHETA,LPHI E WIDTH SAMPLES [DIAG...]
#       import GLTF with Blender's stock glTF importer, light it with a sun
#       of irradiance E from LTHETA,LPHI, look at it with an orthographic
#       camera from THETA,PHI (the angles of mb-render(1) -v and -l point:)
#       and render it with Cycles into a linear float EXR.  Diagnostics,
#       never the figure of the export itself: nospecular sets the imported
#       Principled BSDF's Specular input to 0 (its diffuse part alone);
#       nearest sets every imported image texture's interpolation to Closest
#       (one value a texel, as mb-render shades, where the export's sampler
#       asks for bilinear)
#   resample IN.EXR OUT.EXR THETA,PHI WIDTH
#       an mb-render image (texture space, one pixel a texel) as the camera
#       of render sees it: each camera pixel the exact box average of the
#       texels under it (zero outside the quad, as Blender's black world)
#   png OUT.PNG A.EXR B.EXR ...
#       the images side by side, one exposure for all (the 99th percentile
#       of the last one maps to 0.9), sRGB-encoded 8-bit
#
# Geometry.  mb-export puts the sample frame (x along the texel columns, y
# along the rows, z the normal) at glTF (x, z, -y), and the importer turns
# glTF's Y up into Blender's Z up, (X, Y, Z) -> (X, -Z, Y): in Blender the
# sample frame is the world frame, the quad centred at the origin.  The
# camera's right vector is +x (times cos theta for phi 0 or 180) and its up
# vector +y (times cos theta for phi 90 or 270), so the Blender pixel buffer
# (bottom row first) has texel row 0 first, as mb-render's image has.  Seen
# from the normal's side the texel image has its rows upward (mb-export(1)):
# a Blender EXR shows row 0 at the bottom; OUT.EXR of resample is written
# the same way, so the two compare pixel by pixel.  W pixels span the
# quad's width; the foreshortened axis gets ceil(n cos theta) pixels, the
# quad centred on them.  Only azimuths that are multiples of 90 degrees are
# supported: the quad's image is then an axis-aligned rectangle.
import math
import sys

import bpy

try:
    import numpy as np
except ImportError:
    print("blender.py: numpy is missing from Blender's Python: install the Debian"
          " package python3-numpy", file=sys.stderr)
    sys.exit(1)


def fail(msg):
    print("blender.py: " + msg, file=sys.stderr)
    sys.exit(1)


def angles(s):
    t, p = (float(v) for v in s.split(","))
    return math.radians(t), math.radians(p)


def direction(theta, phi):
    return np.array(
        [math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)]
    )


def foreshortening(theta, phi):
    """cos theta along x and y: which axis the view shortens"""
    q = round(math.degrees(phi)) % 360
    if abs(math.degrees(phi) - round(math.degrees(phi))) > 1e-9 or q % 90:
        fail("view azimuth %g: only multiples of 90 degrees" % math.degrees(phi))
    c = math.cos(theta)
    return (c, 1.0) if q in (0, 180) else (1.0, c)


def frame_size(nx, ny, width, theta, phi):
    """pixels of the camera image and the pixel's size in texels"""
    cx, cy = foreshortening(theta, phi)
    texel_px = width / nx  # camera pixels a texel, before foreshortening
    wb = math.ceil(nx * texel_px * cx - 1e-9)
    hb = math.ceil(ny * texel_px * cy - 1e-9)
    return wb, hb, texel_px, cx, cy


def box_weights(npix, ntex, texel_px, c):
    """A[j, k]: the share of camera pixel j that texel k covers, the quad
    (ntex texels, ntex texel_px c pixels long) centred on the npix pixels"""
    a = np.zeros((npix, ntex))
    span = ntex * texel_px * c
    for j in range(npix):
        # pixel j in texel coordinates
        t0 = (j - 0.5 * npix) / span * ntex + 0.5 * ntex
        t1 = (j + 1 - 0.5 * npix) / span * ntex + 0.5 * ntex
        for k in range(max(0, math.floor(t0)), min(ntex, math.ceil(t1))):
            a[j, k] = (min(t1, k + 1) - max(t0, k)) / (t1 - t0)
    return a


def linear_exr_settings(scene):
    s = scene.render.image_settings
    s.file_format = "OPEN_EXR"
    s.color_mode = "RGB"
    s.color_depth = "32"
    s.exr_codec = "ZIP"
    v = scene.view_settings
    scene.display_settings.display_device = "sRGB"
    v.view_transform = "Standard"
    v.look = "None"
    v.exposure = 0
    v.gamma = 1
    scene.render.dither_intensity = 0


def load_rgb(path):
    """an image as rows x columns x RGB, Blender's order (bottom row first)"""
    img = bpy.data.images.load(path)
    if not img.is_float:
        fail("%s: not a float image" % path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(h, w, 4)[:, :, :3].astype(np.float64)


def save_rgb(path, rgb, scene):
    h, w, _ = rgb.shape
    img = bpy.data.images.new("out", w, h, alpha=False, float_buffer=True)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[:, :, :3] = rgb
    img.pixels.foreach_set(rgba.ravel())
    linear_exr_settings(scene)
    img.save_render(path, scene=scene)


def look_at(obj, forward, up):
    """orient obj (a camera or light: -Z forward, +Y up) along forward"""
    f = forward / np.linalg.norm(forward)
    u = up - np.dot(up, f) * f
    u /= np.linalg.norm(u)
    r = np.cross(f, u)
    rot = np.column_stack([r, u, -f])
    import mathutils

    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = mathutils.Matrix(rot.tolist()).to_quaternion()


def import_gltf(path):
    # Debian's numpy 1.24 dropped the alias np.bool (the builtin bool) that
    # the glTF importer of Blender 3.4 still names once (mesh import); give
    # it back, so the stock importer runs unchanged
    if "bool" not in np.__dict__:
        np.bool = bool
    bpy.ops.import_scene.gltf(filepath=path)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if len(meshes) != 1:
        fail("%s: %d meshes imported, not one" % (path, len(meshes)))
    return meshes[0]


def render(args):
    if len(args) < 7 or any(d not in ("nospecular", "nearest") for d in args[7:]):
        fail("render GLTF OUT.EXR THETA,PHI LTHETA,LPHI E WIDTH SAMPLES [nospecular] [nearest]")
    gltf, out, view, light, irr, width, samples = args[:7]
    nospecular, nearest = "nospecular" in args[7:], "nearest" in args[7:]
    theta, phi = angles(view)
    ltheta, lphi = angles(light)
    width, samples = int(width), int(samples)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    quad = import_gltf(gltf)
    sw, sh = quad.dimensions[0], quad.dimensions[1]
    mats = quad.data.materials
    img = next(
        (n.image for n in mats[0].node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"),
        None,
    )
    if img is None:
        fail("%s: no image texture imported" % gltf)
    nx, ny = img.size
    if abs(sw / nx - sh / ny) > 1e-6 * sw / nx:
        fail("%s: texels are not square" % gltf)
    for n in mats[0].node_tree.nodes:
        if nospecular and n.bl_idname == "ShaderNodeBsdfPrincipled":
            n.inputs["Specular"].default_value = 0
        if nearest and n.bl_idname == "ShaderNodeTexImage":
            n.interpolation = "Closest"

    wb, hb, texel_px, _, _ = frame_size(nx, ny, width, theta, phi)
    o = direction(theta, phi)
    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = "ORTHO"
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.ortho_scale = wb * sw / (nx * texel_px)  # the width wb pixels span
    cam_data.clip_start = 1e-3
    cam_data.clip_end = 10
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (o * 1.0).tolist()
    # up: +y made perpendicular to the view (+y itself for phi 0 and 180)
    look_at(cam, -o, np.array([0.0, 1.0, 0.0]))
    scene.camera = cam

    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy = float(irr)  # W/m^2: the irradiance facing the sun
    sun_data.angle = 0  # a directional light, as mb-render's point:
    sun = bpy.data.objects.new("sun", sun_data)
    scene.collection.objects.link(sun)
    li = direction(ltheta, lphi)
    look_at(sun, -li, np.array([0.0, 0.0, 1.0]) if abs(li[2]) < 0.999 else np.array([0.0, 1.0, 0.0]))

    world = bpy.data.worlds.new("black")
    world.use_nodes = False
    world.color = (0, 0, 0)
    scene.world = world

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y = wb, hb
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1
    r.use_border = False
    r.film_transparent = False
    r.threads_mode = "FIXED"
    r.threads = 2
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = 0
    c.use_animated_seed = False
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0  # a pixel is the mean over its square, as box_weights
    # the quad alone under a black world: no path returns to it, so direct
    # light is all there is; bounces only cost time
    c.max_bounces = 0
    c.sample_clamp_direct = 0
    c.sample_clamp_indirect = 0
    linear_exr_settings(scene)
    r.filepath = out
    bpy.ops.render.render(write_still=True)


def resample(args):
    if len(args) != 4:
        fail("resample IN.EXR OUT.EXR THETA,PHI WIDTH")
    src, out, view, width = args
    theta, phi = angles(view)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    tex = load_rgb(src)[::-1]  # texel row 0 first
    ny, nx, _ = tex.shape
    wb, hb, texel_px, cx, cy = frame_size(nx, ny, int(width), theta, phi)
    ax = box_weights(wb, nx, texel_px, cx)
    ay = box_weights(hb, ny, texel_px, cy)
    cam = np.einsum("rl,lkc,jk->rjc", ay, tex, ax)  # Blender order: row 0 first
    save_rgb(out, cam, bpy.context.scene)


def png(args):
    if len(args) < 2:
        fail("png OUT.PNG A.EXR ...")
    out, srcs = args[0], args[1:]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    imgs = [load_rgb(s) for s in srcs]
    scale = 0.9 / max(np.percentile(imgs[-1], 99), 1e-12)
    gap = 4
    h = max(i.shape[0] for i in imgs)
    w = sum(i.shape[1] for i in imgs) + gap * (len(imgs) - 1)
    rgb = np.full((h, w, 3), 0.25)
    x = 0
    for i in imgs:
        rgb[h - i.shape[0] :, x : x + i.shape[1]] = np.clip(i * scale, 0, 1)
        x += i.shape[1] + gap
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)
    img = bpy.data.images.new("png", w, h, alpha=False)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[:, :, :3] = srgb
    img.pixels.foreach_set(rgba.ravel())
    img.filepath_raw = out
    img.file_format = "PNG"
    img.save()


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    modes = {"render": render, "resample": resample, "png": png}
    if not argv or argv[0] not in modes:
        fail("usage: blender -b --factory-startup -P blender.py -- render|resample|png ...")
    modes[argv[0]](argv[1:])


try:
    main()
except SystemExit:
    raise
except Exception as e:  # Blender would print it and still exit 0
    fail("%s: %s" % (type(e).__name__, e))
