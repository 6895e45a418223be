# The blender tier: the add-on in Debian's Blender, headless. Run by ctest (label blender):
#   blender --background --factory-startup --python-exit-code 1 \
#       --python tests/blender/addon_test.py -- --silk SILK --source DIR --data DIR --tmp DIR
# with BLENDER_USER_SCRIPTS and BLENDER_USER_CONFIG pointing into --tmp, so that the add-on is
# installed there from the zip scripts/blender-addon builds, never into the user's Blender.
#
# It imports 200 frames of LaFAN1's walk4_subject1, fills Blender frames 101..131 (BVH frames
# 100:130, a 30-frame range) with the key at 116 (BVH 115) kept, and checks: the joint positions
# of Blender's own evaluation (pose bones after frame_set) equal those of `silk fill --gap
# 100:130 --key 115` on the same frames to 1e-3 cm; frames and keys outside the range and the
# key inside it unchanged; one undo restores the action; a missing silk binary and a rig silk
# cannot map are one report each; a sparse Bezier action keeps its shape outside the range; a
# cancelled fill changes nothing; the same clip in metres with quaternion rotations, and with
# Mixamo's names through silk's joint map, fills as `silk fill` does (docs/blender.md).

import argparse
import builtins
import math
import os
import shutil
import subprocess
import sys
import time

import bpy
from mathutils import Matrix, Vector

T0 = time.time()
argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
parser = argparse.ArgumentParser()
parser.add_argument("--silk", required=True)
parser.add_argument("--source", required=True)
parser.add_argument("--data", required=True)
parser.add_argument("--tmp", required=True)
args = parser.parse_args(argv)

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def stage(name):
    print("[%6.2f s] %s" % (time.time() - T0, name), flush=True)


TMP = os.path.join(args.tmp, "blender-addon")
shutil.rmtree(TMP, ignore_errors=True)
os.makedirs(TMP)
A, B, K = 100, 130, 115  # BVH frames (from 0); Blender frames are one more (import at frame 1)
FRAMES = 200

# --- the add-on, installed from its zip -------------------------------------------------------
stage("build the zip")
zip_path = os.path.join(TMP, "silk-blender-addon.zip")
subprocess.run([os.path.join(args.source, "scripts", "blender-addon"), zip_path], check=True)
bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
bpy.ops.preferences.addon_enable(module="silk_inbetween")
import silk_inbetween  # noqa: E402

user_scripts = os.environ.get("BLENDER_USER_SCRIPTS", "")
check(bool(user_scripts) and os.path.abspath(silk_inbetween.__file__).startswith(
    os.path.abspath(user_scripts)), "the add-on runs from the installed zip (%s)"
    % silk_inbetween.__file__)
prefs = bpy.context.preferences.addons["silk_inbetween"].preferences
prefs.silk_path = args.silk

# --- the clip ---------------------------------------------------------------------------------
stage("cut and import the clip")
with open(os.path.join(args.data, "lafan1", "walk4_subject1.bvh"), newline=None) as f:
    lines = f.read().split("\n")
m = lines.index("MOTION")
clip_path = os.path.join(TMP, "walk4_cut.bvh")
with open(clip_path, "w") as f:
    f.write("\n".join(lines[:m + 1] + ["Frames: %d" % FRAMES, lines[m + 2]]
                      + lines[m + 3:m + 3 + FRAMES]) + "\n")

# Debian's Blender 3.4 importer opens files with mode 'rU', which Python 3.11 refuses; the test
# mends that for its own import only (the add-on reads and writes BVH itself).
import io_anim_bvh.import_bvh as blender_bvh  # noqa: E402

blender_bvh.open = lambda p, mode="r", *a, **k: builtins.open(p, mode.replace("U", ""), *a, **k)
bpy.ops.import_anim.bvh(filepath=clip_path, update_scene_fps=True)
arm = bpy.context.active_object
name = arm.name
scene = bpy.context.scene
C_INV = Matrix(((1, 0, 0), (0, 0, 1), (0, -1, 0)))  # Blender (Z up) -> BVH (Y up)


def positions(obj, frames, cm_per_unit=1.0):
    """Joint positions (bone heads, BVH axes, cm) of Blender's evaluation, per frame."""
    out = {}
    for f in frames:
        scene.frame_set(f + 1)
        out[f] = {pb.name: cm_per_unit * (C_INV @ (obj.matrix_world @ pb.head))
                  for pb in obj.pose.bones}
    return out


def clear_range(action):
    """Deletes the keys of Blender frames A+2..B but K+1: the gap, with one key inside."""
    for fc in action.fcurves:
        for k in range(len(fc.keyframe_points) - 1, -1, -1):
            x = fc.keyframe_points[k].co.x
            if A + 1 < x < B + 1 and round(x) != K + 1:
                fc.keyframe_points.remove(fc.keyframe_points[k])


def curve_state(action, a=None, b=None):
    """Every key of every curve: frame, value, interpolation, and the handles that shape the
    curve (a handle of a segment that is not Bezier plays no part, and Blender recomputes it on
    any edit). With a and b, the handles facing into the range from its ends are left out too
    (the fill aims them at the new keys)."""
    out = {}
    for fc in action.fcurves:
        points, kps = [], fc.keyframe_points
        for i, k in enumerate(kps):
            left = tuple(k.handle_left) if i > 0 and kps[i - 1].interpolation == "BEZIER" \
                else None
            right = tuple(k.handle_right) if k.interpolation == "BEZIER" else None
            if a is not None and abs(k.co.x - a) < 1e-4:
                right = None
            if b is not None and abs(k.co.x - b) < 1e-4:
                left = None
            points.append((tuple(k.co), left, right, k.interpolation))
        out[(fc.data_path, fc.array_index)] = points
    return out


def bvh_positions(path, frames):
    """Joint positions of a BVH file by the test's own FK: OFFSET with the position channels
    replacing its components, rotations intrinsic in channel order, degrees."""
    tokens = open(path).read().split()
    joints, stack, i = [], [], 0
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            joints.append({"name": tokens[i + 1], "parent": stack[-1] if stack else -1})
            i += 2
        elif t == "End":
            joints.append(None)
            i += 2
        elif t == "{":
            stack.append(len(joints) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            if joints[-1] is not None:
                joints[-1]["offset"] = [float(v) for v in tokens[i + 1:i + 4]]
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            joints[-1]["channels"] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            i += 1
    parents = []
    real = [j for j in joints if j is not None]
    index = {id(j): k for k, j in enumerate(real)}
    for j in real:
        p = joints[j["parent"]] if j["parent"] >= 0 else None
        parents.append(index[id(p)] if p is not None else -1)
    count = int(tokens[i + 2])
    values = [float(v) for v in tokens[i + 6:]]
    width = sum(len(j["channels"]) for j in real)
    assert len(values) == count * width
    out = {}
    for f in frames:
        line, c = values[f * width:(f + 1) * width], 0
        world = []
        for k, j in enumerate(real):
            rot, t = Matrix.Identity(3), list(j["offset"])
            for ch in j["channels"]:
                if ch.endswith("rotation"):
                    rot = rot @ Matrix.Rotation(math.radians(line[c]), 3, ch[0])
                else:
                    t["XYZ".index(ch[0])] = line[c]
                c += 1
            if parents[k] < 0:
                world.append((rot, Vector(t)))
            else:
                pr, pp = world[parents[k]]
                world.append((pr @ rot, pp + pr @ Vector(t)))
        out[f] = {j["name"]: world[k][1] for k, j in enumerate(real)}
    return out


def failed_fill():
    """Runs the model fill that is to fail; returns (and prints) the error Blender raised."""
    error = ""
    try:
        bpy.ops.silk.fill(method="MODEL")
    except RuntimeError as e:
        error = str(e)
    print("  reported: " + error.strip())
    return error


def max_error(p, q, frames):
    return max((p[f][n] - q[f][n]).length for f in frames for n in q[f])


all_frames = list(range(FRAMES))
inside = list(range(A + 1, B))
outside = [f for f in all_frames if f <= A or f >= B]
stage("evaluate the clip as imported")
before = positions(arm, all_frames)
check(max_error(before, bvh_positions(clip_path, all_frames), all_frames) < 1e-3,
      "the imported clip matches the BVH file (%.2e cm)"
      % max_error(before, bvh_positions(clip_path, all_frames), all_frames))

# --- the range: its keys deleted, the key at K kept -------------------------------------------
action = arm.animation_data.action
clear_range(action)
key_before = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points
                                               if round(k.co.x) == K + 1]
              for fc in action.fcurves}
state_before = curve_state(action)
action_copy = action.copy()  # a data-block the fill does not touch
action_copy.use_fake_user = True
scene.use_preview_range = True
scene.frame_preview_start, scene.frame_preview_end = A + 1, B + 1
bpy.ops.ed.undo_push(message="range cleared")

# --- the fill ---------------------------------------------------------------------------------
stage("fill with the model through the operator")
t = time.time()
# undo=True: the undo push Blender's UI makes after an operator with the UNDO flag (a call
# from a script makes none unless asked).
result = bpy.ops.silk.fill("EXEC_DEFAULT", True, method="MODEL")
fill_seconds = time.time() - t
for kind, text in silk_inbetween.last_reports:
    print("  report %s: %s" % (kind, text))
check(result == {"FINISHED"}, "the operator finished (%.2f s)" % fill_seconds)
check(not [r for r in silk_inbetween.last_reports if r[0] == "ERROR"], "no error report")

stage("the panel's settings reach silk fill's command line")
options = {"method": "MODEL", "model": "", "end_correction": True, "interpolation_blend": False,
           "mirror_average": "AUTO", "root_keep": False, "foot_lock": False}
cmd = silk_inbetween.runner.fill_command("silk", "in.bvh", "out.bvh", A, B, [], options)
check(cmd[cmd.index("--interpolation-blend") + 1] == "off"
      and cmd[cmd.index("--end-correction") + 1] == "on",
      "--interpolation-blend off and --end-correction on from the panel")

stage("silk fill on the BVH file")
ref_path = os.path.join(TMP, "reference.bvh")
subprocess.run([args.silk, "fill", clip_path, "--gap", "%d:%d" % (A, B), "--key", str(K),
                "-o", ref_path], check=True)
stage("compare")
after = positions(arm, all_frames)
reference = bvh_positions(ref_path, inside)
err_inside = max_error(after, reference, inside)
check(err_inside < 1e-3, "frames %d..%d equal silk fill's to 1e-3 cm (max %.2e cm)"
      % (A + 2, B, err_inside))
moved = max_error(after, before, inside)
check(moved > 1.0, "the fill differs from the deleted original inside the range (max %.1f cm)"
      % moved)
err_outside = max_error(after, before, outside)
check(err_outside == 0.0, "frames outside the range unchanged (max %.2e cm)" % err_outside)
state_after = curve_state(action)
ends_before, ends_after = curve_state(action_copy, A + 1, B + 1), curve_state(action, A + 1, B + 1)
changed = [key for key, points in ends_before.items()
           if [p for p in points if not (A + 1 < p[0][0] < B + 1)]
           != [p for p in ends_after[key] if not (A + 1 < p[0][0] < B + 1)]]
for key in changed[:2]:
    old = [p for p in ends_before[key] if not (A + 1 < p[0][0] < B + 1)]
    new = [p for p in ends_after[key] if not (A + 1 < p[0][0] < B + 1)]
    print("  differs:", key, [(p, q) for p, q in zip(old, new) if p != q][:2])
check(not changed, "keys outside the range and the ends' outer handles unchanged (%d curves "
      "differ)" % len(changed))
check(set(state_after) == set(state_before), "no curve added or removed")
key_after = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points
                                              if round(k.co.x) == K + 1]
             for fc in action.fcurves}
check(key_after == key_before and all(len(v) == 1 for v in key_after.values()),
      "the keyframe at frame %d stays where it was, with its values" % (K + 1))
dense = all(len([p for p in points if A + 1 < p[0][0] < B + 1]) == B - A - 1
            for points in state_after.values())
check(dense, "every curve has a key on every frame of the range")

# --- one undo restores the action -------------------------------------------------------------
stage("undo")
bpy.ops.ed.undo()
arm = bpy.data.objects[name]  # undo replaces every data-block: fetch them again
scene = bpy.context.scene
action = arm.animation_data.action
check(curve_state(action) == state_before, "one undo restores the action exactly")

# --- a missing silk binary: one report --------------------------------------------------------
stage("missing silk")
prefs = bpy.context.preferences.addons["silk_inbetween"].preferences
prefs.silk_path = os.path.join(TMP, "no-such-dir", "silk")
error = failed_fill()
reports = silk_inbetween.last_reports
check(len(reports) == 1 and reports[0][0] == "ERROR" and "silk not found" in reports[0][1]
      and error.strip().count("\n") == 0 and "Traceback" not in error,
      "a missing silk binary is one error report")
check(curve_state(action) == state_before, "the action is unchanged after the failure")
prefs.silk_path = args.silk

# --- a rig silk cannot map: one report --------------------------------------------------------
stage("a rig that is not a humanoid")
bpy.ops.object.mode_set(mode="OBJECT") if bpy.context.mode != "OBJECT" else None
tentacle = bpy.data.objects.new("tentacle", bpy.data.armatures.new("tentacle"))
scene.collection.objects.link(tentacle)
bpy.context.view_layer.objects.active = tentacle
bpy.ops.object.mode_set(mode="EDIT")
parent = None
for k in range(4):
    bone = tentacle.data.edit_bones.new("segment%d" % k)
    bone.head, bone.tail = (0, 0, 20.0 * k), (0, 0, 20.0 * (k + 1))
    bone.parent, bone.use_connect = parent, parent is not None
    parent = bone
bpy.ops.object.mode_set(mode="OBJECT")
tentacle.animation_data_create().action = bpy.data.actions.new("wave")
for f in range(1, FRAMES + 1):
    for k, pb in enumerate(tentacle.pose.bones):
        pb.rotation_mode = "XYZ"
        pb.rotation_euler = (0.3 * math.sin(0.1 * f + k), 0, 0)
        pb.keyframe_insert("rotation_euler", frame=f)
for fc in tentacle.animation_data.action.fcurves:
    for k in range(len(fc.keyframe_points) - 1, -1, -1):
        if A + 1 < fc.keyframe_points[k].co.x < B + 1:
            fc.keyframe_points.remove(fc.keyframe_points[k])
wave_before = curve_state(tentacle.animation_data.action)
error = failed_fill()
reports = silk_inbetween.last_reports
check(len(reports) == 1 and reports[0][0] == "ERROR" and reports[0][1].startswith("silk fill")
      and "Traceback" not in error, "an unmappable rig is one error report")
check(curve_state(tentacle.animation_data.action) == wave_before,
      "the unmappable rig's action is unchanged")

# --- a sparse Bezier action keeps its shape outside the range ---------------------------------
stage("sparse Bezier keys, interpolation")
bpy.context.view_layer.objects.active = arm
sparse = action.copy()
for fc in sparse.fcurves:
    for k in range(len(fc.keyframe_points) - 1, -1, -1):
        kp = fc.keyframe_points[k]
        if (round(kp.co.x) - (K + 1)) % 20:  # keys at 96, 116, 136: none at the ends
            fc.keyframe_points.remove(kp)
    for kp in fc.keyframe_points:
        kp.interpolation = "BEZIER"
        kp.handle_left_type = kp.handle_right_type = "AUTO_CLAMPED"
    fc.update()
arm.animation_data.action = sparse
samples = [x / 4.0 for x in range(4, 4 * FRAMES + 1) if not (A + 1 < x / 4.0 < B + 1)]
shape_before = {(fc.data_path, fc.array_index): [fc.evaluate(x) for x in samples]
                for fc in sparse.fcurves}
sparse_key = {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points
                                              if round(k.co.x) == K + 1]
              for fc in sparse.fcurves}
result = bpy.ops.silk.fill(method="INTERP")
check(result == {"FINISHED"}, "interpolation over the sparse action finished")
for fc in sparse.fcurves:
    fc.update()  # as any later edit in the Graph Editor would: the frozen handles must hold
shape_after = {(fc.data_path, fc.array_index): [fc.evaluate(x) for x in samples]
               for fc in sparse.fcurves}
worst = max(abs(p - q) for key in shape_before
            for p, q in zip(shape_before[key], shape_after[key]))
check(worst < 1e-4, "sparse Bezier curves keep their shape outside the range, quarter frames "
      "(max %.2e)" % worst)
kept = sparse_key == {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points
                                                       if round(k.co.x) == K + 1]
                      for fc in sparse.fcurves}
check(kept, "the sparse action's key at frame %d stays" % (K + 1))

# --- cancelling: silk stopped, nothing written -----------------------------------------------
stage("cancel")
arm.animation_data.action = action
cancel_state = curve_state(action)
job = silk_inbetween.fill.Job(bpy.context, scene.silk_inbetween, args.silk, "MODEL")
run = job.start()
tmp_dir = job.tmp
run.cancel()  # what Esc does in the modal operator, with the cleanup below
job.cleanup()
check(run.process.returncode is not None and run.process.returncode != 0
      and not os.path.exists(tmp_dir) and curve_state(action) == cancel_state,
      "a cancelled fill stops silk (status %s), removes its files and changes nothing"
      % run.process.returncode)

# --- a rig in metres with quaternion rotations ------------------------------------------------
stage("metres and quaternions")
bpy.ops.import_anim.bvh(filepath=clip_path, global_scale=0.01, rotate_mode="QUATERNION")
arm_m = bpy.context.active_object
check(arm_m != arm and all(pb.rotation_mode == "QUATERNION" for pb in arm_m.pose.bones),
      "a second import, in metres, with quaternion rotations")
before_m = positions(arm_m, all_frames, 100.0)
clear_range(arm_m.animation_data.action)
result = bpy.ops.silk.fill(method="MODEL")
check(result == {"FINISHED"}, "the fill of the metre rig finished")
after_m = positions(arm_m, all_frames, 100.0)
err_m = max_error(after_m, reference, inside)
check(err_m < 1e-3, "metre rig, quaternions: frames %d..%d equal silk fill's to 1e-3 cm "
      "(max %.2e cm)" % (A + 2, B, err_m))
err_m_out = max_error(after_m, before_m, outside)
check(err_m_out == 0.0, "metre rig: frames outside the range unchanged (max %.2e cm)"
      % err_m_out)

# --- another humanoid rig: Mixamo's names, through silk's joint map ---------------------------
stage("Mixamo names")
mixamo_path = os.path.join(TMP, "walk4_mixamo.bvh")
with open(clip_path) as f:
    text = f.read()
# A fill through the joint map reads the End Sites, and Blender's importer turns LaFAN1's
# zero-length ones into bone tails of its own choosing, which the add-on's clip then has
# (docs/blender.md, "The skeleton"). So this file gets End Sites 8 cm along their joint's
# offset: the armature's tails are then exactly the file's End Sites.
renamed, last_offset, in_end = [], (0.0, 8.0, 0.0), False
for line in text.split("\n"):
    words = line.split()
    if len(words) == 2 and words[0] in ("ROOT", "JOINT"):
        name = {"LeftToe": "LeftToeBase", "RightToe": "RightToeBase"}.get(words[1], words[1])
        line = line.replace(words[1], "mixamorig:" + name)
    elif words[:2] == ["End", "Site"]:
        in_end = True
    elif words[:1] == ["OFFSET"]:
        offset = [float(v) for v in words[1:4]]
        if in_end:
            n = math.sqrt(sum(v * v for v in last_offset)) or 1.0
            line = line[:line.index("OFFSET")] + "OFFSET " + " ".join(
                "%.6f" % (8.0 * v / n) for v in last_offset)
            in_end = False
        elif any(offset):
            last_offset = offset
    renamed.append(line)
with open(mixamo_path, "w") as f:
    f.write("\n".join(renamed))
bpy.ops.import_anim.bvh(filepath=mixamo_path)
arm_x = bpy.context.active_object
before_x = positions(arm_x, all_frames)
# The range keeps its keys and Keep keys is off, so the whole range is generated and the clip
# silk gets is the file itself: a fill through the joint map also reads the frames inside the
# gap (0.05 cm here when they are Blender's interpolation of a cleared range instead).
scene.silk_inbetween.keep_keys = False
result = bpy.ops.silk.fill(method="MODEL")
scene.silk_inbetween.keep_keys = True
mapped = [t for k, t in silk_inbetween.last_reports if " mapped 22 of " in t]
for line in mapped:
    print("  report: " + line)
check(result == {"FINISHED"} and len(mapped) == 1,
      "the Mixamo-named rig is filled through the joint map, and the report says so")
mixamo_ref = os.path.join(TMP, "reference_mixamo.bvh")
subprocess.run([args.silk, "fill", mixamo_path, "--gap", "%d:%d" % (A, B), "-o", mixamo_ref],
               check=True)
after_x = positions(arm_x, all_frames)
err_x = max_error(after_x, bvh_positions(mixamo_ref, inside), inside)
check(err_x < 1e-3, "Mixamo names: frames %d..%d equal silk fill's to 1e-3 cm (max %.2e cm)"
      % (A + 2, B, err_x))
check(max_error(after_x, before_x, outside) == 0.0, "Mixamo names: frames outside unchanged")

stage("done")
print("blender tier: %d checks failed; fill %.2f s; total %.1f s"
      % (len(failures), fill_seconds, time.time() - T0), flush=True)
sys.exit(1 if failures else 0)
