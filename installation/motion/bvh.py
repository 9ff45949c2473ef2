"""BVH motion capture files: read any hierarchy and channel layout, write it back, and forward
kinematics.

Our own reader and writer: the BVH readers on PyPI are small, mostly unmaintained, and none
gives forward kinematics for arbitrary channel orders without pulling in a 3D toolkit. A file
is read whole into a :class:`Motion`: the skeleton (joints in file order, parents before their
children, End Sites as joints without channels) and a ``(frames, channels)`` array in the file's
own column order, so writing it back reproduces the layout other tools expect.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from installation.errors import UserError
from installation.files import read_text, write_file
from installation.motion.rotations import euler_to_matrix

CHANNEL_NAMES = {f"{a}{kind}".lower(): f"{a}{kind}" for a in "XYZ"
                 for kind in ("position", "rotation")}
MAX_FRAMES = 1_000_000
MAX_JOINTS = 1024


class BvhError(UserError):
    """A file that is not a readable BVH; the message names the file and the line."""


@dataclass
class Joint:
    name: str
    parent: int  # -1 for the root
    offset: np.ndarray  # (3,)
    channels: list[str] = field(default_factory=list)  # e.g. ["Zrotation", "Xrotation", ...]
    end_site: bool = False

    @property
    def rotation_order(self) -> str:
        return "".join(c[0] for c in self.channels if c.endswith("rotation"))

    @property
    def position_axes(self) -> list[int]:
        return ["XYZ".index(c[0]) for c in self.channels if c.endswith("position")]


@dataclass
class Skeleton:
    joints: list[Joint]

    @property
    def channel_count(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    def channel_slices(self) -> list[slice]:
        """Each joint's columns in the motion array (file order)."""
        out, at = [], 0
        for j in self.joints:
            out.append(slice(at, at + len(j.channels)))
            at += len(j.channels)
        return out

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints])


@dataclass
class Motion:
    skeleton: Skeleton
    frame_time: float
    channels: np.ndarray  # (frames, channel_count) float64, as in the file
    name: str = ""

    @property
    def frames(self) -> int:
        return len(self.channels)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time


class _Tokens:
    """Whitespace tokens with their line numbers, for messages that point at the problem."""

    def __init__(self, text: str, name: str):
        self.name = name
        self.items = [(tok, n) for n, line in enumerate(text.splitlines(), 1)
                      for tok in line.split()]
        self.at = 0

    def error(self, what: str) -> BvhError:
        line = self.items[min(self.at, len(self.items) - 1)][1] if self.items else 1
        return BvhError(f"{self.name}: line {line}: {what}; is this a BVH file?")

    def next(self, what: str) -> str:
        if self.at >= len(self.items):
            raise self.error(f"the file ends where {what} was expected")
        self.at += 1
        return self.items[self.at - 1][0]

    def expect(self, word: str) -> None:
        tok = self.next(word)
        if tok.upper() != word.upper():
            self.at -= 1
            raise self.error(f"expected {word!r}, found {tok!r}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            self.at -= 1
            raise self.error(f"{what} {tok!r} is not a number") from None
        if not math.isfinite(value):
            self.at -= 1
            raise self.error(f"{what} {tok!r} is not a finite number")
        return value

    def count(self, what: str, high: int) -> int:
        value = self.number(what)
        if value != int(value) or not 0 <= value <= high:
            self.at -= 1
            raise self.error(f"{what} must be a whole number from 0 to {high:,}")
        return int(value)


def _hierarchy(tok: _Tokens, joints: list[Joint]) -> None:
    """The joints from the root's name to its closing brace, parents before children. A loop
    over an explicit stack of open joints, not a recursion: a chain of a thousand joints is a
    legal file, and Python's recursion limit is no limit of BVH."""
    open_joints = [_open_joint(tok, joints, tok.next("the root's name"), -1)]
    while open_joints:
        index = open_joints[-1]
        word = tok.next("JOINT, End Site or '}'")
        if word == "}":
            open_joints.pop()
        elif word.upper() == "JOINT":
            open_joints.append(_open_joint(tok, joints, tok.next("a joint name"), index))
        elif word.upper() == "END":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            end = np.array([tok.number("an OFFSET value") for _ in range(3)])
            tok.expect("}")
            joints.append(Joint(f"{joints[index].name}_end", index, end, end_site=True))
        else:
            tok.at -= 1
            raise tok.error(f"expected JOINT, End Site or '}}', found {word!r}")


def _open_joint(tok: _Tokens, joints: list[Joint], name: str, parent: int) -> int:
    """Read a joint's ``{``, OFFSET and CHANNELS; append it and return its index."""
    tok.expect("{")
    tok.expect("OFFSET")
    offset = np.array([tok.number("an OFFSET value") for _ in range(3)])
    if len(joints) >= MAX_JOINTS:
        raise tok.error(f"more than {MAX_JOINTS} joints")
    joint = Joint(name, parent, offset)
    joints.append(joint)
    if tok.at < len(tok.items) and tok.items[tok.at][0].upper() == "CHANNELS":
        tok.next("CHANNELS")
        for _ in range(tok.count("the channel count", 6)):
            ch = tok.next("a channel name")
            if ch.lower() not in CHANNEL_NAMES:
                tok.at -= 1
                raise tok.error(f"unknown channel {ch!r} (Xposition .. Zrotation)")
            joint.channels.append(CHANNEL_NAMES[ch.lower()])
        if len(set(joint.channels)) != len(joint.channels):
            raise tok.error(f"joint {name!r} lists a channel twice")
    return len(joints) - 1


def parse_bvh(text: str, name: str = "BVH") -> Motion:
    tok = _Tokens(text, name)
    tok.expect("HIERARCHY")
    tok.expect("ROOT")
    joints: list[Joint] = []
    _hierarchy(tok, joints)
    if tok.at >= len(tok.items) or tok.items[tok.at][0].upper() != "MOTION":
        raise tok.error("no MOTION section after the hierarchy")
    tok.next("MOTION")
    tok.expect("Frames:")
    frames = tok.count("the frame count", MAX_FRAMES)
    tok.expect("Frame")
    tok.expect("Time:")
    frame_time = tok.number("the frame time")
    if frame_time <= 0:
        raise tok.error("the frame time must be greater than 0")
    skeleton = Skeleton(joints)
    width = skeleton.channel_count
    first = tok.items[tok.at][1] if tok.at < len(tok.items) else None
    rows: dict[int, list[str]] = {}
    for word, line in tok.items[tok.at:]:
        rows.setdefault(line, []).append(word)
    if len(rows) != frames:
        raise BvhError(f"{name}: the header says {frames} frames but {len(rows)} frame lines "
                       f"follow; fix the Frames: line or the data")
    data = np.empty((frames, width))
    for k, (line, words) in enumerate(rows.items()):
        if len(words) != width:
            raise BvhError(f"{name}: line {line}: {len(words)} values where the hierarchy "
                           f"declares {width} channels; is the file cut or mixed up?")
        try:
            data[k] = [float(w) for w in words]
        except ValueError:
            bad = next(w for w in words if not _is_number(w))
            raise BvhError(f"{name}: line {line}: {bad!r} is not a number") from None
    if not np.isfinite(data).all():
        raise BvhError(f"{name}: the motion data holds a non-finite value (line "
                       f"{first or '?'} on); every channel must be a finite number")
    return Motion(skeleton, frame_time, data, name)


def _is_number(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def read_bvh(path: str | Path) -> Motion:
    return parse_bvh(read_text(path, "a BVH file"), str(path))


def format_bvh(motion: Motion) -> str:
    """The BVH text of ``motion``: the same hierarchy, channel order and frame time."""
    sk = motion.skeleton
    children: dict[int, list[int]] = {}
    for i, j in enumerate(sk.joints):
        children.setdefault(j.parent, []).append(i)
    lines = ["HIERARCHY"]
    todo: list[tuple[int, int, bool]] = [(0, 0, False)]  # (joint, depth, closing): no recursion
    while todo:
        i, depth, closing = todo.pop()
        j, pad = sk.joints[i], "\t" * depth
        if closing:
            lines.append(f"{pad}}}")
            continue
        off = " ".join(f"{v:.6f}" for v in j.offset)
        if j.end_site:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {off}", f"{pad}}}"])
            continue
        lines.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        lines.extend([f"{pad}{{", f"{pad}\tOFFSET {off}"])
        if j.channels:
            lines.append(f"{pad}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}")
        todo.append((i, depth, True))
        todo.extend((c, depth + 1, False) for c in reversed(children.get(i, [])))
    lines += ["MOTION", f"Frames: {motion.frames}", f"Frame Time: {motion.frame_time:.10g}"]
    lines += [" ".join(f"{v:.6f}" for v in row) for row in motion.channels]
    return "\n".join(lines) + "\n"


def write_bvh(path: str | Path, motion: Motion) -> None:
    """Write ``motion``, whole or not at all (:func:`installation.files.write_file`: a failure
    is one :class:`~installation.errors.CannotWrite` line)."""
    text = format_bvh(motion)
    write_file(path, lambda fh: fh.write(text))


def local_transforms(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Per frame and joint: the translation from the parent (offset plus position channels)
    and the rotation matrix of the rotation channels; shapes (F, J, 3) and (F, J, 3, 3)."""
    sk, f = motion.skeleton, motion.frames
    trans = np.broadcast_to(np.array([j.offset for j in sk.joints]),
                            (f, len(sk.joints), 3)).copy()
    rot = np.broadcast_to(np.eye(3), (f, len(sk.joints), 3, 3)).copy()
    for k, (j, sl) in enumerate(zip(sk.joints, sk.channel_slices())):
        cols = motion.channels[:, sl]
        pos = [n for n, c in enumerate(j.channels) if c.endswith("position")]
        rots = [n for n, c in enumerate(j.channels) if c.endswith("rotation")]
        for n, axis in zip(pos, j.position_axes):
            trans[:, k, axis] += cols[:, n]
        if rots:
            rot[:, k] = euler_to_matrix(cols[:, rots], j.rotation_order)
    return trans, rot


def forward_kinematics(skeleton: Skeleton, trans: np.ndarray, rot: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """World positions (F, J, 3) and rotations (F, J, 3, 3) of every joint and End Site."""
    pos = np.empty_like(trans)
    world = np.empty_like(rot)
    for k, j in enumerate(skeleton.joints):
        if j.parent < 0:
            pos[:, k], world[:, k] = trans[:, k], rot[:, k]
        else:
            p = j.parent
            pos[:, k] = pos[:, p] + np.einsum("fij,fj->fi", world[:, p], trans[:, k])
            world[:, k] = world[:, p] @ rot[:, k]
    return pos, world


def joint_positions(motion: Motion) -> np.ndarray:
    """World positions (F, J, 3) of every joint and End Site of every frame."""
    return forward_kinematics(motion.skeleton, *local_transforms(motion))[0]
