# Writing generated frames into F-curves without changing the curve outside the range.
#
# Inserting keys next to a key with automatic handles makes Blender recompute those handles,
# which changes the curve's shape on the other side of that key too, frames outside the range
# included. So before the frames A+1..B-1 are written, each curve gets a key exactly at A and
# at B that leaves its shape unchanged (a Bezier segment is split where it crosses the frame,
# de Casteljau, which is exact), and the handles that shape the curve outside the range are
# frozen as they were (handle type Free, same coordinates).

_EPS = 1e-4


def _find(points, frame):
    for i, kp in enumerate(points):
        if abs(kp.co.x - frame) < _EPS:
            return i
    return -1


def keyed_frames(fcurves, first, last):
    """Integer frames with a keyframe on any of the curves, first <= frame <= last."""
    frames = set()
    for fc in fcurves:
        if fc is None:
            continue
        for kp in fc.keyframe_points:
            f = round(kp.co.x)
            if first <= f <= last and abs(kp.co.x - f) < _EPS:
                frames.add(f)
    return frames


def selected_frames(fcurves):
    frames = set()
    for fc in fcurves:
        if fc is None:
            continue
        for kp in fc.keyframe_points:
            if kp.select_control_point:
                frames.add(round(kp.co.x))
    return frames


def _lerp(p, q, t):
    return (p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t)


def _bezier_split(p0, p1, p2, p3, x):
    """Splits the cubic (p0 .. p3) where its x reaches x: the seven points of the two halves."""
    # Blender keeps a segment's handles inside its frame range, so x(t) is monotonic.
    lo, hi = 0.0, 1.0
    for _ in range(60):
        t = 0.5 * (lo + hi)
        a, b, c = _lerp(p0, p1, t), _lerp(p1, p2, t), _lerp(p2, p3, t)
        d, e = _lerp(a, b, t), _lerp(b, c, t)
        if _lerp(d, e, t)[0] < x:
            lo = t
        else:
            hi = t
    t = 0.5 * (lo + hi)
    a, b, c = _lerp(p0, p1, t), _lerp(p1, p2, t), _lerp(p2, p3, t)
    d, e = _lerp(a, b, t), _lerp(b, c, t)
    m = _lerp(d, e, t)
    return a, d, (x, m[1]), e, c


class _Frozen:
    """A key's handles as they are now, to be set again after Blender recomputes them."""

    def __init__(self, kp):
        self.frame = kp.co.x
        self.left = tuple(kp.handle_left)
        self.right = tuple(kp.handle_right)

    def restore(self, fc):
        i = _find(fc.keyframe_points, self.frame)
        if i < 0:
            return None
        kp = fc.keyframe_points[i]
        kp.handle_left_type = "FREE"
        kp.handle_right_type = "FREE"
        kp.handle_left = self.left
        kp.handle_right = self.right
        return kp


def _key_at(fc, frame, frozen):
    """Gives fc a key at frame without changing its shape; records the handles to freeze."""
    points = fc.keyframe_points
    i = _find(points, frame)
    if i >= 0:
        frozen.append(_Frozen(points[i]))
        return
    value = fc.evaluate(frame)
    before = [k for k, kp in enumerate(points) if kp.co.x < frame]
    after = [k for k, kp in enumerate(points) if kp.co.x > frame]
    if before and after and points[before[-1]].interpolation == "BEZIER":
        k0, k1 = points[before[-1]], points[after[0]]
        p01, p012, m, p123, p23 = _bezier_split(tuple(k0.co), tuple(k0.handle_right),
                                                tuple(k1.handle_left), tuple(k1.co), frame)
        f0, f1 = _Frozen(k0), _Frozen(k1)
        f0.right, f1.left = p01, p23
        kp = points.insert(frame, m[1], options={"FAST"})
        kp.interpolation = "BEZIER"
        new = _Frozen(kp)
        new.left, new.right = p012, p123
        for f in (f0, new, f1):
            f.restore(fc)
        frozen.extend([f0, new, f1])
        return
    interpolation = points[before[-1]].interpolation if before else None
    kp = points.insert(frame, value, options={"FAST"})
    if interpolation is not None:
        kp.interpolation = interpolation
    frozen.append(_Frozen(kp))


def write_range(fc, a, b, values, keep):
    """Writes values ({frame: value}, frames a < f < b) into fc. Keys at frames in keep stay as
    they are; every other key strictly inside (a, b) is replaced. The curve outside [a, b]
    keeps its shape (see the top of this file)."""
    frozen = []
    _key_at(fc, a, frozen)
    _key_at(fc, b, frozen)
    points = fc.keyframe_points
    ia = _find(points, a)
    interpolation = points[ia].interpolation if ia >= 0 else "LINEAR"
    for i in range(len(points) - 1, -1, -1):
        x = points[i].co.x
        if a + _EPS < x < b - _EPS and round(x) not in keep:
            points.remove(points[i], fast=True)
    for frame, value in values.items():
        if frame in keep and _find(points, frame) >= 0:
            continue
        kp = points.insert(frame, value, options={"FAST"})
        kp.interpolation = interpolation
    fc.update()
    # Only the handles facing outside the range are frozen; those facing inside are aimed at
    # the neighbouring key so the range starts and ends smoothly.
    for f in frozen:
        at_a, at_b = abs(f.frame - a) < _EPS, abs(f.frame - b) < _EPS
        if a + _EPS < f.frame < b - _EPS:
            continue  # a key inside the range: its handles are Blender's again
        kp = f.restore(fc)
        if kp is None or not (at_a or at_b):
            continue
        i = _find(points, f.frame)
        if at_a and i + 1 < len(points):
            nxt = points[i + 1].co
            kp.handle_right = (kp.co.x + (nxt.x - kp.co.x) / 3.0,
                               kp.co.y + (nxt.y - kp.co.y) / 3.0)
        if at_b and i > 0:
            prv = points[i - 1].co
            kp.handle_left = (kp.co.x - (kp.co.x - prv.x) / 3.0,
                              kp.co.y - (kp.co.y - prv.y) / 3.0)
