# The armature's action as a BVH clip, and a filled BVH clip back into the action.
#
# The clip is built from the action's own curves (the pose bones' local "basis" values),
# not from the evaluated pose: constraints, drivers and NLA strips play no part in what silk
# sees, and the keys written back are basis keys, so constraints keep applying on top of them
# as before (docs/blender.md, "What the fill reads and writes").
#
# Axes: Blender is Z up, the BVH files here Y up. A BVH vector (x, y, z) is Blender's
# (x, -z, y), as Blender's own BVH importer maps them (axis_forward='-Z', axis_up='Y').
#
# Pose maths (Blender's, for a bone that inherits rotation and uses local location):
#   pose_b = pose_parent @ (rest_parent^-1 @ rest_b) @ basis_b
# so with the BVH rest pose world-aligned, the BVH local rotation of a joint is
#   L_b = R_rest_b @ R_basis_b @ R_rest_b^-1   (Blender axes; R_rest_b = bone.matrix_local's)
# and its OFFSET is the rest head relative to the parent's rest head. The root's position
# channels are its posed head, rest head + R_rest_root @ location.

import math

from mathutils import Matrix, Quaternion, Vector, Euler

from . import bvh

# BVH (Y up) -> Blender (Z up).
_C = Matrix(((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)))
_C_INV = _C.transposed()
_ROTATION_CHANNELS = ["Zrotation", "Yrotation", "Xrotation"]  # R = Rz Ry Rx, Euler 'XYZ'
_ROOT_CHANNELS = ["Xposition", "Yposition", "Zposition"] + _ROTATION_CHANNELS


class RigError(Exception):
    """A problem the user can fix, reported as one line."""


def bvh_units_per_blender_unit(armature, units):
    """Centimetres per Blender unit: 'CM' 1, 'M' 100, 'AUTO' from the rig's rest height."""
    if units == "CM":
        return 1.0
    if units == "M":
        return 100.0
    points = [b.head_local for b in armature.data.bones] + [b.tail_local for b in armature.data.bones]
    # The rest pose need not stand upright (LaFAN1's lies along X): the largest extent.
    height = max((max(p[k] for p in points) - min(p[k] for p in points)) for k in range(3)) \
        if points else 0.0
    # A human rig is 1-2 m tall: under 10 units it is in metres, else centimetres.
    return 100.0 if 0.0 < height < 10.0 else 1.0


def skeleton_bones(armature):
    """The bones that make up the BVH skeleton: the subtree of the root bone with the most
    descendants, parents before children (the other root bones, e.g. controls, are left out)."""
    roots = [b for b in armature.data.bones if b.parent is None]
    if not roots:
        raise RigError("the armature has no bones")
    root = max(roots, key=lambda b: len(b.children_recursive))
    order = []

    def visit(bone):
        order.append(bone)
        for child in bone.children:
            visit(child)

    visit(root)
    return order, [b for b in roots if b != root]


def _sanitized_names(bones):
    names, used = [], set()
    for bone in bones:
        name = "".join("_" if (c.isspace() or c in "{}") else c for c in bone.name) or "joint"
        base, n = name, 1
        while name in used:
            n += 1
            name = "%s_%d" % (base, n)
        used.add(name)
        names.append(name)
    return names


def check_bones(armature, bones):
    """Refuses bone settings the BVH mapping does not model (rather than filling them wrongly)."""
    bad = [b.name for b in bones if not b.use_inherit_rotation]
    if bad:
        raise RigError("bones that do not inherit rotation cannot be filled: " + ", ".join(bad[:5]))
    bad = [b.name for b in bones if b.inherit_scale != "FULL"]
    if bad:
        raise RigError("bones whose scale inheritance is not Full cannot be filled: "
                       + ", ".join(bad[:5]))
    if not bones[0].use_local_location:
        raise RigError("the root bone %s must use local location" % bones[0].name)


def _rotation_path(pose_bone):
    mode = pose_bone.rotation_mode
    if mode == "QUATERNION":
        return pose_bone.path_from_id("rotation_quaternion"), 4
    if mode == "AXIS_ANGLE":
        return pose_bone.path_from_id("rotation_axis_angle"), 4
    return pose_bone.path_from_id("rotation_euler"), 3


class Channel:
    """One animated property of a pose bone: its path, components, and current static value."""

    def __init__(self, action, pose_bone, kind):
        self.pose_bone = pose_bone
        self.kind = kind  # "location" or "rotation"
        if kind == "location":
            self.path, self.size = pose_bone.path_from_id("location"), 3
            static = list(pose_bone.location)
        else:
            self.path, self.size = _rotation_path(pose_bone)
            mode = pose_bone.rotation_mode
            static = (list(pose_bone.rotation_quaternion) if mode == "QUATERNION" else
                      list(pose_bone.rotation_axis_angle) if mode == "AXIS_ANGLE" else
                      list(pose_bone.rotation_euler))
        self.static = static
        self.fcurves = [action.fcurves.find(self.path, index=i) for i in range(self.size)]

    def value(self, frame):
        return [fc.evaluate(frame) if fc is not None else self.static[i]
                for i, fc in enumerate(self.fcurves)]

    def ensure_fcurves(self, action):
        group = self.pose_bone.name
        for i in range(self.size):
            if self.fcurves[i] is None:
                self.fcurves[i] = action.fcurves.new(self.path, index=i, action_group=group)
        return self.fcurves


def _basis_rotation(pose_bone, values):
    mode = pose_bone.rotation_mode
    if mode == "QUATERNION":
        return Quaternion(values).normalized().to_matrix()
    if mode == "AXIS_ANGLE":
        return Matrix.Rotation(values[0], 3, Vector(values[1:4]))
    return Euler(values, mode).to_matrix()


def _rotation_values(pose_bone, rotation, previous):
    """A 3x3 rotation as the bone's rotation channels, continuous with the previous values."""
    mode = pose_bone.rotation_mode
    if mode == "QUATERNION":
        q = rotation.to_quaternion()
        if previous is not None and Quaternion(previous).dot(q) < 0.0:
            q.negate()
        return list(q)
    if mode == "AXIS_ANGLE":
        axis, angle = rotation.to_quaternion().to_axis_angle()
        return [angle, axis.x, axis.y, axis.z]
    compat = Euler(previous, mode) if previous is not None else None
    e = rotation.to_euler(mode, compat) if compat is not None else rotation.to_euler(mode)
    return [e.x, e.y, e.z]


class RigClip:
    """The mapping between an armature's bones and a BVH skeleton."""

    def __init__(self, armature, action, units):
        self.armature = armature
        self.action = action
        self.scale = bvh_units_per_blender_unit(armature, units)
        self.bones, self.other_roots = skeleton_bones(armature)
        check_bones(armature, self.bones)
        self.names = _sanitized_names(self.bones)
        self.pose_bones = [armature.pose.bones[b.name] for b in self.bones]
        index = {b.name: i for i, b in enumerate(self.bones)}
        self.parents = [index[b.parent.name] if b.parent is not None else -1 for b in self.bones]
        self.rest = [b.matrix_local.to_3x3().normalized() for b in self.bones]
        self.rest_inv = [r.transposed() for r in self.rest]
        self.rotation = [Channel(action, pb, "rotation") for pb in self.pose_bones]
        self.location = Channel(action, self.pose_bones[0], "location")

    def channels(self):
        return [self.location] + self.rotation

    def skeleton(self):
        joints = []
        for i, bone in enumerate(self.bones):
            head = bone.head_local
            rel = head - self.bones[self.parents[i]].head_local if i > 0 else head
            offset = tuple(self.scale * v for v in (_C_INV @ rel))
            channels = _ROOT_CHANNELS if i == 0 else _ROTATION_CHANNELS
            end = None
            if not bone.children:
                end = tuple(self.scale * v for v in (_C_INV @ (bone.tail_local - head)))
            joints.append(bvh.Joint(self.names[i], self.parents[i], offset, list(channels), end))
        return joints

    def frame_values(self, frame):
        """One BVH motion line: the root's posed head, then each joint's local rotation."""
        values = []
        loc = Vector(self.location.value(frame))
        head = self.bones[0].head_local + self.rest[0] @ loc
        values.extend(self.scale * v for v in (_C_INV @ head))
        for i, pb in enumerate(self.pose_bones):
            basis = _basis_rotation(pb, self.rotation[i].value(frame))
            local = _C_INV @ (self.rest[i] @ basis @ self.rest_inv[i]) @ _C
            e = local.to_euler("XYZ")  # R = Rz Ry Rx: channels Zrotation Yrotation Xrotation
            values.extend((math.degrees(e.z), math.degrees(e.y), math.degrees(e.x)))
        return values

    def clip(self, first, last, frame_time):
        frames = [self.frame_values(f) for f in range(first, last + 1)]
        return bvh.Clip(self.skeleton(), frame_time, frames)

    def pose_of_line(self, clip, line, previous):
        """A motion line of a filled clip (this skeleton) as channel values per Channel:
        {channel: [values]}; previous gives the values each must continue from."""
        starts = clip.channel_starts()
        out = {}
        for i, joint in enumerate(clip.joints):
            s = starts[i]
            rot = Matrix.Identity(3)
            translation = list(joint.offset)
            for k, name in enumerate(joint.channels):
                v = line[s + k]
                axis = name[0]
                if name.endswith("rotation"):
                    rot = rot @ Matrix.Rotation(math.radians(v), 3, axis)
                else:
                    translation["XYZ".index(axis)] = v
            local = self.rest_inv[i] @ (_C @ rot @ _C_INV) @ self.rest[i]
            channel = self.rotation[i]
            out[channel] = _rotation_values(self.pose_bones[i], local, previous.get(channel))
            if i == 0:
                head = _C @ Vector(translation) / self.scale
                loc = self.rest_inv[0] @ (head - self.bones[0].head_local)
                out[self.location] = list(loc)
        return out

    def check_clip(self, clip):
        if [j.name for j in clip.joints] != self.names:
            raise RigError("silk's output has another skeleton than the armature's")
