# Takes the README's screenshot of the add-on's panel from a real Blender window:
#   BLENDER_USER_SCRIPTS=/tmp/silk-shot/scripts xvfb-run -s "-screen 0 1600x900x24" \
#     blender --factory-startup --python integrations/blender/screenshot.py -- \
#     ZIP CLIP.bvh SILK OUT.png
# It installs the add-on from ZIP, imports CLIP (a LaFAN1 take, through Blender's importer with
# its 'rU' mode mended), clears frames 102..130 but 116, opens the Animation workspace with the
# silk tab of the Dope Sheet's sidebar and the curves in the Graph Editor, fills the preview
# range 101..131 as the panel's button does (invoked, modal), saves a screenshot of the window
# and quits. Blender 3.4.1 under Xvfb (Mesa's software OpenGL): about 25 s.

import builtins
import sys

import math

import bpy
from mathutils import Euler

zip_path, clip_path, silk_path, out_path = sys.argv[sys.argv.index("--") + 1:][:4]

bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
bpy.ops.preferences.addon_enable(module="silk_inbetween")
# The Dope Sheet's sidebar opens on its first tab: without Pose Library's and the Action
# panel's tabs (for the picture only), silk's is the only one.
bpy.ops.preferences.addon_disable(module="pose_library")
if hasattr(bpy.types, "DOPESHEET_PT_action"):
    bpy.utils.unregister_class(bpy.types.DOPESHEET_PT_action)
bpy.context.preferences.addons["silk_inbetween"].preferences.silk_path = silk_path

import io_anim_bvh.import_bvh as blender_bvh  # noqa: E402

blender_bvh.open = lambda p, mode="r", *a, **k: builtins.open(p, mode.replace("U", ""), *a, **k)
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
bpy.ops.import_anim.bvh(filepath=clip_path, update_scene_fps=True)
arm = bpy.context.active_object
scene = bpy.context.scene
for fc in arm.animation_data.action.fcurves:  # a range to fill, with one key inside it
    for k in range(len(fc.keyframe_points) - 1, -1, -1):
        x = fc.keyframe_points[k].co.x
        if 101 < x < 131 and round(x) != 116:
            fc.keyframe_points.remove(fc.keyframe_points[k])
scene.use_preview_range = True
scene.frame_preview_start, scene.frame_preview_end = 101, 131
scene.frame_start, scene.frame_end = 1, 200
for fc in arm.animation_data.action.fcurves:
    for kp in fc.keyframe_points:
        kp.select_control_point = kp.select_left_handle = kp.select_right_handle = False
    fc.select = fc.data_path.startswith('pose.bones["Hips"]')  # drawn bright in the Graph Editor
window = bpy.context.window_manager.windows[0]
window.workspace = bpy.data.workspaces["Animation"]

step = [0]


def arrange():
    """The large view in the middle becomes the Dope Sheet with silk's sidebar, the Dope Sheet
    at the bottom a Graph Editor; the camera view on the left shows the armature."""
    screen = window.screen
    views = sorted((a for a in screen.areas if a.type == "VIEW_3D"), key=lambda a: a.x)
    sheets = [a for a in screen.areas
              if a.type == "DOPESHEET_EDITOR" and a.spaces.active.mode != "TIMELINE"]
    for area in sheets:
        area.type = "GRAPH_EDITOR"
    if len(views) > 1:
        views[-1].type = "DOPESHEET_EDITOR"


def frame_view():
    for area in window.screen.areas:
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        space = area.spaces.active
        if area.type == "VIEW_3D":
            space.shading.type = "SOLID"
            space.overlay.show_overlays = True  # armatures are drawn by the overlays
            r3d = space.region_3d
            r3d.view_perspective = "PERSP"
            r3d.view_location = arm.matrix_world @ arm.pose.bones[0].head
            r3d.view_distance = 260.0
            r3d.view_rotation = Euler((math.radians(80), 0.0, math.radians(35))).to_quaternion()
        elif area.type in ("DOPESHEET_EDITOR", "GRAPH_EDITOR") and space.mode != "TIMELINE":
            space.dopesheet.show_only_selected = False
            space.show_region_ui = area.type == "DOPESHEET_EDITOR"
            with bpy.context.temp_override(window=window, area=area, region=region):
                bpy.ops.anim.channels_expand(all=True)
                if area.type == "GRAPH_EDITOR":
                    bpy.ops.graph.view_all()
                else:
                    bpy.ops.action.view_all()


def fill_from_the_panel():
    """The operator as the panel's button runs it: invoked, modal, silk's lines in the status
    bar, Esc to cancel."""
    import silk_inbetween
    area = next(a for a in window.screen.areas if a.type == "DOPESHEET_EDITOR"
                and a.spaces.active.mode != "TIMELINE")
    region = next(r for r in area.regions if r.type == "WINDOW")
    silk_inbetween.last_reports.clear()
    with bpy.context.temp_override(window=window, area=area, region=region):
        result = bpy.ops.silk.fill("INVOKE_DEFAULT", method="MODEL")
    print("screenshot: fill invoked:", result, flush=True)


def tick():
    import silk_inbetween
    step[0] += 1
    if step[0] == 2:
        arrange()
    if step[0] == 3:
        fill_from_the_panel()
    if step[0] == 4:
        if not silk_inbetween.last_reports:
            step[0] -= 1  # silk still running
            return 0.2
        print("screenshot: reports:", silk_inbetween.last_reports, flush=True)
        scene.frame_set(116)
    if step[0] in (4, 5):  # the views are framed once the new editors have drawn
        frame_view()
    if step[0] == 7:
        with bpy.context.temp_override(window=window):
            bpy.ops.screen.screenshot(filepath=out_path)
    if step[0] == 8:
        # Saved again at PNG's highest compression (the README keeps it under 500 KB).
        image = bpy.data.images.load(out_path)
        settings = scene.render.image_settings
        settings.file_format, settings.color_mode, settings.compression = "PNG", "RGB", 100
        image.save_render(out_path, scene=scene)
    if step[0] == 9:
        bpy.ops.wm.quit_blender()
        return None
    return 0.5


bpy.app.timers.register(tick, first_interval=1.0)
