# BVH text: reading and writing, independent of Blender's own importer and exporter.
#
# Debian's Blender 3.4 ships a BVH importer that opens files with mode 'rU', which its
# Python 3.11 refuses, so the add-on reads and writes BVH itself. Only the Python standard
# library is used here; rotations are handled by the caller (rig.py, through mathutils).
#
# Semantics (the same as silk's dataio/bvh.h and fk.h): each joint's CHANNELS line gives its
# channel order; rotations are intrinsic in that order (Zrotation Yrotation Xrotation gives
# R = Rz Ry Rx), in degrees; a joint's local translation is its OFFSET with each position
# channel replacing its component.


class Joint:
    __slots__ = ("name", "parent", "offset", "channels", "end_site")

    def __init__(self, name, parent, offset, channels, end_site=None):
        self.name = name          # str
        self.parent = parent      # index of the parent joint, -1 for the root
        self.offset = offset      # (x, y, z)
        self.channels = channels  # e.g. ["Xposition", ..., "Zrotation", "Yrotation", "Xrotation"]
        self.end_site = end_site  # (x, y, z) or None


class Clip:
    def __init__(self, joints, frame_time, frames):
        self.joints = joints          # list of Joint, parents before children
        self.frame_time = frame_time  # seconds per frame
        self.frames = frames          # list of lists of floats, one value per channel

    def channel_starts(self):
        starts, n = [], 0
        for joint in self.joints:
            starts.append(n)
            n += len(joint.channels)
        return starts


class BvhError(Exception):
    pass


_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


def parse(text):
    """Parses BVH text (any line endings) into a Clip; raises BvhError on malformed input."""
    tokens = text.split()
    pos = 0

    def take(what):
        nonlocal pos
        if pos >= len(tokens):
            raise BvhError("BVH ends early: expected " + what)
        pos += 1
        return tokens[pos - 1]

    def expect(word):
        got = take(word)
        if got != word:
            raise BvhError("BVH: expected '%s', found '%s'" % (word, got))

    def number():
        word = take("a number")
        try:
            return float(word)
        except ValueError:
            raise BvhError("BVH: expected a number, found '%s'" % word) from None

    joints = []
    expect("HIERARCHY")

    def read_joint(parent):
        name = take("a joint name")
        expect("{")
        expect("OFFSET")
        offset = (number(), number(), number())
        expect("CHANNELS")
        count = int(number())
        channels = [take("a channel") for _ in range(count)]
        for c in channels:
            if c not in _CHANNELS:
                raise BvhError("BVH: unknown channel '%s' of joint %s" % (c, name))
        index = len(joints)
        joints.append(Joint(name, parent, offset, channels))
        while True:
            word = take("'}'")
            if word == "}":
                return
            if word == "JOINT":
                read_joint(index)
            elif word == "End":
                expect("Site")
                expect("{")
                expect("OFFSET")
                joints[index].end_site = (number(), number(), number())
                expect("}")
            else:
                raise BvhError("BVH: unexpected '%s' in joint %s" % (word, name))

    expect("ROOT")
    read_joint(-1)
    expect("MOTION")
    expect("Frames:")
    count = int(number())
    expect("Frame")
    expect("Time:")
    frame_time = number()
    width = sum(len(j.channels) for j in joints)
    values = tokens[pos:]
    if len(values) != count * width:
        raise BvhError("BVH: %d motion values, expected %d frames of %d channels"
                       % (len(values), count, width))
    try:
        flat = [float(v) for v in values]
    except ValueError:
        raise BvhError("BVH: a motion value is not a number") from None
    frames = [flat[i * width:(i + 1) * width] for i in range(count)]
    return Clip(joints, frame_time, frames)


def read(path):
    with open(path, "r", encoding="utf-8", newline=None) as f:
        return parse(f.read())


def _fmt(v):
    text = "%.6f" % v
    return "0.000000" if text == "-0.000000" else text


def format_clip(clip):
    """BVH text of a Clip, values with 6 decimals (as silk's writer)."""
    out = ["HIERARCHY"]
    children = [[] for _ in clip.joints]
    for i, joint in enumerate(clip.joints):
        if joint.parent >= 0:
            children[joint.parent].append(i)

    def write(i, depth):
        joint = clip.joints[i]
        pad = "\t" * depth
        out.append(pad + ("ROOT " if joint.parent < 0 else "JOINT ") + joint.name)
        out.append(pad + "{")
        out.append(pad + "\tOFFSET " + " ".join(_fmt(v) for v in joint.offset))
        out.append(pad + "\tCHANNELS %d %s" % (len(joint.channels), " ".join(joint.channels)))
        for c in children[i]:
            write(c, depth + 1)
        if joint.end_site is not None:
            out.append(pad + "\tEnd Site")
            out.append(pad + "\t{")
            out.append(pad + "\t\tOFFSET " + " ".join(_fmt(v) for v in joint.end_site))
            out.append(pad + "\t}")
        out.append(pad + "}")

    write(0, 0)
    out.append("MOTION")
    out.append("Frames: %d" % len(clip.frames))
    out.append("Frame Time: %.6f" % clip.frame_time)
    for frame in clip.frames:
        out.append(" ".join(_fmt(v) for v in frame))
    return "\n".join(out) + "\n"


def write(path, clip):
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(format_clip(clip))
