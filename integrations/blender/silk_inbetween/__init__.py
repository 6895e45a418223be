# silk in-betweening for Blender: fills a range of an armature's action with `silk fill`.
# Install the zip that scripts/blender-addon builds; docs/blender.md describes the add-on.

bl_info = {
    "name": "silk in-betweening",
    "author": "silk",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Dope Sheet / Graph Editor > Sidebar (N) > silk",
    "description": "Fill a range of an armature's action with silk's model or interpolation",
    "category": "Animation",
}

if "bpy" in locals():  # re-loading the add-on (F3 > Reload Scripts)
    import importlib
    for _m in (bvh, rig, keys, runner, fill):  # noqa: F821
        importlib.reload(_m)

import bpy
from bpy.props import BoolProperty, EnumProperty, PointerProperty, StringProperty

from . import bvh, rig, keys, runner, fill

# The last reports of the operator, for scripts and tests (the UI shows them as reports).
last_reports = []


class SilkPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    silk_path: StringProperty(
        name="silk executable", subtype="FILE_PATH", default="",
        description="Path of the silk executable; empty: bin/silk next to the add-on, else silk "
                    "on PATH")

    def draw(self, context):
        self.layout.prop(self, "silk_path")
        try:
            found = runner.find_silk(self.silk_path)
            self.layout.label(text="Using " + found, icon="CHECKMARK")
        except runner.SilkNotFound as e:
            self.layout.label(text=str(e), icon="ERROR")


class SilkSettings(bpy.types.PropertyGroup):
    model: StringProperty(
        name="Model", subtype="FILE_PATH", default="",
        description="Model file (.safetensors); empty: the model shipped with silk")
    keep_keys: BoolProperty(
        name="Keep keys", default=True,
        description="Keyframes already inside the range stay, and the fill passes through them "
                    "(silk fill --key)")
    root_keep: BoolProperty(
        name="Keep root path", default=False,
        description="The root's path and facing inside the range are the action's own "
                    "(silk fill --root keep)")
    foot_lock: BoolProperty(
        name="Foot lock", default=False,
        description="Pin each planted foot inside the range (silk fill --foot-lock auto)")
    end_correction: BoolProperty(
        name="End correction", default=True,
        description="Shift the model's output to meet the frames it is given "
                    "(silk fill --end-correction)")
    interpolation_blend: BoolProperty(
        name="Interpolation blend", default=True,
        description="Blend the model's output towards interpolation for short gaps, as the "
                    "model file says (silk fill --interpolation-blend)")
    mirror_average: EnumProperty(
        name="Mirror average", default="AUTO",
        items=[("AUTO", "Auto", "Average with the mirrored fill when the rig is symmetric"),
               ("ON", "On", "Always average with the mirrored fill"),
               ("OFF", "Off", "Fill once")],
        description="Also fill the range mirrored left/right and average (silk fill "
                    "--mirror-average)")
    units: EnumProperty(
        name="Units", default="AUTO",
        items=[("AUTO", "Auto", "Centimetres, or metres for a rig under 10 units tall"),
               ("CM", "Centimetres", "One Blender unit is one centimetre"),
               ("M", "Metres", "One Blender unit is one metre")],
        description="The length one Blender unit stands for in the clip silk gets")


def _settings(context):
    return context.scene.silk_inbetween


def _prefs(context):
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon else None


class SILK_OT_fill(bpy.types.Operator):
    """Generate the frames inside the preview range (or between the two selected keyframes)
    of the active armature's action with silk"""
    bl_idname = "silk.fill"
    bl_label = "Fill with silk"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(
        name="Method", default="MODEL",
        items=[("MODEL", "Model", "silk's model"),
               ("INTERP", "Interpolation", "SLERP of rotations, LERP of the root (silk fill "
                                           "--interp)")])

    @classmethod
    def description(cls, context, properties):
        if properties.method == "INTERP":
            return ("Generate the range by interpolation (silk fill --interp), to compare with "
                    "the model")
        return cls.__doc__

    def _report(self, kind, text):
        last_reports.append((kind, text))
        self.report({kind}, text)

    def _prepare(self, context):
        last_reports.clear()
        prefs = _prefs(context)
        try:
            return fill.Job(context, _settings(context), prefs.silk_path if prefs else "",
                            self.method)
        except (fill.FillError, runner.SilkNotFound) as e:
            self._report("ERROR", str(e))
            return None

    def _finish(self, context, job, run):
        try:
            if run.process.returncode != 0:
                self._report("ERROR", job.error_of(run))
                return {"CANCELLED"}
            try:
                written = job.apply()
            except fill.FillError as e:
                self._report("ERROR", str(e))
                return {"CANCELLED"}
            for w in job.warnings:
                self._report("WARNING", w)
            for line in run.stderr:  # how silk mapped another rig onto the model's
                if " mapped " in line:
                    self._report("INFO", line)
            how = "interpolation" if job.method == "INTERP" else "the model"
            kept = (", keys at %s kept" % ", ".join(str(k) for k in sorted(job.keys))
                    if job.keys else "")
            self._report("INFO", "silk: filled frames %d..%d of %s (%s) with %s: %d frames "
                         "written%s" % (job.a + 1, job.b - 1, job.obj.name, job.range_source,
                                        how, written, kept))
            context.scene.frame_set(context.scene.frame_current)
            return {"FINISHED"}
        finally:
            job.cleanup()

    def execute(self, context):
        job = self._prepare(context)
        if job is None:
            return {"CANCELLED"}
        try:
            run = job.start()
        except fill.FillError as e:
            self._report("ERROR", str(e))
            return {"CANCELLED"}
        run.wait()
        return self._finish(context, job, run)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        job = self._prepare(context)
        if job is None:
            return {"CANCELLED"}
        try:
            self._run = job.start()
        except fill.FillError as e:
            self._report("ERROR", str(e))
            return {"CANCELLED"}
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 1)
        self._status(context, "silk: filling frames %d..%d (Esc cancels)" % (job.a + 1, job.b - 1))
        return {"RUNNING_MODAL"}

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _end_modal(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        self._status(context, None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._run.cancel()
            self._end_modal(context)
            self._job.cleanup()
            self._report("WARNING", "silk fill cancelled: the action is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        lines, code = self._run.poll()
        if lines:
            self._status(context, "silk: " + lines[-1] + " (Esc cancels)")
        if code is None:
            return {"RUNNING_MODAL"}
        self._end_modal(context)
        return self._finish(context, self._job, self._run)


def _draw(layout, context):
    s = _settings(context)
    prefs = _prefs(context)
    col = layout.column()
    try:
        found = runner.find_silk(prefs.silk_path if prefs else "")
        col.label(text="silk: " + found, icon="CHECKMARK")
    except runner.SilkNotFound:
        col.label(text="silk not found (see Preferences)", icon="ERROR")
    col.prop(s, "model")
    col.separator()
    col.prop(s, "keep_keys")
    col.prop(s, "root_keep")
    col.prop(s, "foot_lock")
    col.prop(s, "end_correction")
    col.prop(s, "interpolation_blend")
    col.prop(s, "mirror_average", text="Mirror")
    col.prop(s, "units")
    col.separator()
    scene = context.scene
    if scene.use_preview_range:
        col.label(text="Range: preview %d..%d" % (scene.frame_preview_start,
                                                  scene.frame_preview_end))
    else:
        col.label(text="Range: the two selected keyframes")
    row = col.row(align=True)
    row.scale_y = 1.4
    row.operator(SILK_OT_fill.bl_idname, text="Fill with silk", icon="IPO_BEZIER").method = "MODEL"
    col.operator(SILK_OT_fill.bl_idname, text="Interpolate", icon="IPO_LINEAR").method = "INTERP"


class SILK_PT_dopesheet(bpy.types.Panel):
    bl_label = "silk in-betweening"
    bl_space_type = "DOPESHEET_EDITOR"
    bl_region_type = "UI"
    bl_category = "silk"

    def draw(self, context):
        _draw(self.layout, context)


class SILK_PT_graph(bpy.types.Panel):
    bl_label = "silk in-betweening"
    bl_space_type = "GRAPH_EDITOR"
    bl_region_type = "UI"
    bl_category = "silk"

    def draw(self, context):
        _draw(self.layout, context)


_classes = (SilkPreferences, SilkSettings, SILK_OT_fill, SILK_PT_dopesheet, SILK_PT_graph)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.silk_inbetween = PointerProperty(type=SilkSettings)


def unregister():
    del bpy.types.Scene.silk_inbetween
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
