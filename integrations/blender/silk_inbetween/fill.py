# One fill: the range and keys from the scene, the action out to BVH, silk's frames back in.

import math
import os
import shutil
import tempfile

from . import bvh, keys, rig, runner


class FillError(Exception):
    """One line to report; nothing has been changed."""


def fcurves_of(action):
    """The action's F-curves. Blender 4.4 made actions layered but keeps Action.fcurves for
    the first slot; without it (Blender 5), the channel bag of the first slot."""
    if hasattr(action, "fcurves"):
        return action.fcurves
    raise FillError("this Blender's actions have no Action.fcurves: the add-on supports "
                    "Blender 3.4 to 4.5 (docs/blender.md)")


def _frame_range(context, curves):
    scene = context.scene
    if scene.use_preview_range:
        return scene.frame_preview_start, scene.frame_preview_end, "the preview range"
    frames = sorted(keys.selected_frames(curves))
    if len(frames) == 2:
        return frames[0], frames[1], "the two selected keyframes"
    raise FillError("no range: set a preview range (Ctrl+Alt+P in the timeline) or select "
                    "exactly two keyframes of the armature (%d frames have selected keys)"
                    % len(frames))


class Job:
    """Everything a fill needs, checked before silk runs (prepare), and the write-back."""

    def __init__(self, context, settings, silk_path, method):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            raise FillError("the active object is not an armature: select the armature to fill")
        ad = obj.animation_data
        if ad is None or ad.action is None:
            raise FillError("armature %s has no active action to fill" % obj.name)
        if ad.use_tweak_mode:
            raise FillError("leave NLA tweak mode first: the fill works on the active action "
                            "in scene time")
        # Found before anything else so that a missing silk is one report and nothing more.
        self.silk = runner.find_silk(silk_path)
        self.obj, self.action = obj, ad.action
        fcurves_of(self.action)
        try:
            self.rig = rig.RigClip(obj, self.action, settings.units)
        except rig.RigError as e:
            raise FillError(str(e)) from None
        curves = [fc for ch in self.rig.channels() for fc in ch.fcurves if fc is not None]
        self.a, self.b, self.range_source = _frame_range(context, curves)
        a, b = self.a, self.b
        if b - a < 2:
            raise FillError("the range %d..%d has no frame between its ends" % (a, b))
        inside = set(range(a + 1, b))
        self.keys = keys.keyed_frames(curves, a + 1, b - 1) if settings.keep_keys else set()
        if self.keys == inside:
            raise FillError("every frame of %d..%d has a keyframe, so there is nothing to "
                            "generate: delete the keys to generate, or turn off Keep keys" % (a, b))
        scene = context.scene
        fps = scene.render.fps / scene.render.fps_base
        self.frame_time = 1.0 / fps
        # The whole action goes to silk, not a window around the range: a fill through the
        # joint map profiles the rig on the clip's first frame, so a window would change it.
        # (A 4,918-frame LaFAN1 take is written in 0.8 s.) silk needs the 10 frames A-9..A at
        # its model's 30 fps.
        needed = int(math.ceil(9 * fps / 30.0))
        start, end = self.action.frame_range
        self.first = int(math.floor(start))
        if a - self.first < needed:
            raise FillError("the range starts at frame %d, but silk needs %d frames of animation "
                            "before it and the action starts at frame %d"
                            % (a, needed, self.first))
        self.last = max(b, int(math.ceil(end)))
        self.method = method
        self.settings = settings
        self.warnings = self._warnings(ad)

    def _warnings(self, ad):
        out = []
        if len(ad.nla_tracks):
            out.append("NLA: only the active action %s is filled; strips below it are not read"
                       % self.action.name)
        constrained = [pb.name for pb in self.rig.pose_bones if len(pb.constraints)]
        if constrained:
            out.append("constraints on %s: the fill reads and writes their keys, the "
                       "constraints still apply on top" % ", ".join(constrained[:4]))
        if self.rig.other_roots:
            out.append("bones outside the skeleton %s are left as they are: %s"
                       % (self.rig.bones[0].name,
                          ", ".join(b.name for b in self.rig.other_roots[:4])))
        moved = []
        for pb in self.rig.pose_bones[1:]:
            path = pb.path_from_id("location")
            if any(self.action.fcurves.find(path, index=i) for i in range(3)):
                moved.append(pb.name)
        if moved:
            out.append("location curves of %s are kept as they are (only the root's location "
                       "is filled)" % ", ".join(moved[:4]))
        return out

    def options(self):
        s = self.settings
        return {"method": self.method, "model": s.model, "end_correction": s.end_correction,
                "interpolation_blend": s.interpolation_blend,
                "mirror_average": s.mirror_average, "root_keep": s.root_keep,
                "foot_lock": s.foot_lock}

    def start(self):
        """Writes the clip and starts silk; returns the runner.Run."""
        self.tmp = tempfile.mkdtemp(prefix="silk-blender-")
        self.source = os.path.join(self.tmp, "in.bvh")
        self.output = os.path.join(self.tmp, "filled.bvh")
        bvh.write(self.source, self.rig.clip(self.first, self.last, self.frame_time))
        shifted = [k - self.first for k in self.keys]
        cmd = runner.fill_command(self.silk, self.source, self.output, self.a - self.first,
                                  self.b - self.first, shifted, self.options())
        try:
            return runner.Run(cmd)
        except OSError as e:
            self.cleanup()
            raise FillError("silk could not be started (%s): %s" % (self.silk, e)) from None

    def error_of(self, run):
        line = run.error_line().replace(self.source + ": ", "armature %s: " % self.obj.name)
        if any(c.isdigit() for c in line) and self.first != 0:
            line += " (silk's frame 0 is frame %d here)" % self.first
        return line

    def apply(self):
        """Reads silk's output and writes frames A+1..B-1 into the action."""
        try:
            clip = bvh.read(self.output)
        except (OSError, bvh.BvhError) as e:
            raise FillError("silk's output could not be read: %s" % e) from None
        try:
            self.rig.check_clip(clip)
        except rig.RigError as e:
            raise FillError(str(e)) from None
        if len(clip.frames) != self.last - self.first + 1:
            raise FillError("silk's output has %d frames, expected %d"
                            % (len(clip.frames), self.last - self.first + 1))
        a, b = self.a, self.b
        channels = self.rig.channels()
        previous = {ch: ch.value(a) for ch in channels}
        values = {ch: [{} for _ in range(ch.size)] for ch in channels}
        for frame in range(a + 1, b):
            pose = self.rig.pose_of_line(clip, clip.frames[frame - self.first], previous)
            for ch, v in pose.items():
                for i in range(ch.size):
                    values[ch][i][frame] = v[i]
            previous = pose
        for ch in channels:
            new = [fc is None for fc in ch.fcurves]
            fcs = ch.ensure_fcurves(self.action)
            for i, fc in enumerate(fcs):
                if new[i]:
                    # A curve that did not exist: the property's value stays outside the range.
                    for frame in (a, b):
                        fc.keyframe_points.insert(frame, ch.static[i], options={"FAST"})
                    fc.update()
                keys.write_range(fc, a, b, values[ch][i], self.keys)
        return b - a - 1 - len(self.keys)

    def cleanup(self):
        tmp = getattr(self, "tmp", None)
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
            self.tmp = None
