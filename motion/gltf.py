"""glTF 2.0 output: the skeleton as nodes, a skin with a simple mesh, and one animation.

glTF is what Unity, Unreal, three.js and Blender pipelines load. A Motion becomes:

- one node per joint (its name, its rest offset as translation, children as in the BVH);
- a skin listing every joint node, with inverse bind matrices of the rest pose, and a mesh
  of one thin four-sided spindle per bone, each vertex bound to the bone's parent joint, so
  that viewers show a figure and Blender builds an armature;
- one animation: the root's translation and every joint's rotation per frame (and the
  translation of any other joint the BVH animates), LINEAR samplers over the frame times.

glTF is Y-up and in metres (spec section 3.4), so the motion must be Y-up (motion/up_axis.py)
and is scaled by `metres_per_unit`. Written with pygltflib (Apache-2.0, pure Python).
"""

from __future__ import annotations

import numpy as np
import pygltflib as G

from motion import rotations as R
from motion.kinematics import forward_kinematics
from motion.skeleton import Motion

_FLOAT, _USHORT = G.FLOAT, G.UNSIGNED_SHORT


def to_gltf(motion: Motion, metres_per_unit: float, name: str = "stylized") -> G.GLTF2:
    """The motion (Y-up) as a glTF document with one binary buffer."""
    sk = motion.skeleton
    n_joints, n_frames = sk.num_joints, motion.num_frames
    s = float(metres_per_unit)
    blob = bytearray()
    accessors: list[G.Accessor] = []
    views: list[G.BufferView] = []

    def add(array: np.ndarray, kind: str, component=_FLOAT, target=None, bounds=False) -> int:
        data = np.ascontiguousarray(array, dtype=np.float32 if component == _FLOAT else np.uint16)
        while len(blob) % 4:
            blob.append(0)
        views.append(
            G.BufferView(buffer=0, byteOffset=len(blob), byteLength=data.nbytes, target=target)
        )
        blob.extend(data.tobytes())
        flat = data.reshape(len(data), -1)
        accessors.append(
            G.Accessor(
                bufferView=len(views) - 1,
                componentType=component,
                count=len(data),
                type=kind,
                min=flat.min(axis=0).tolist() if bounds else None,
                max=flat.max(axis=0).tolist() if bounds else None,
            )
        )
        return len(accessors) - 1

    # Joint nodes at rest: translation = offset (the root's: its first frame's position).
    local = motion.local_translations() * s
    nodes = [
        G.Node(
            name=sk.names[j],
            translation=(local[0, 0] if j == 0 else sk.offsets[j] * s).tolist(),
            children=sk.children(j),
        )
        for j in range(n_joints)
    ]
    for node in nodes:
        node.children = node.children or None

    # Skin: the bind pose is the rest pose (identity rotations) at the root's first position.
    rest = np.zeros((n_joints, 3))
    for j, p in enumerate(sk.parents):
        rest[j] = np.asarray(nodes[j].translation) + (rest[p] if p >= 0 else 0.0)
    inverse_bind = np.tile(np.eye(4), (n_joints, 1, 1))
    inverse_bind[:, :3, 3] = -rest
    ibm = add(inverse_bind.transpose(0, 2, 1).reshape(n_joints, 16), G.MAT4)  # column-major

    # Mesh: a spindle along each bone, bound to the bone's parent joint.
    positions: list[np.ndarray] = []
    joints: list[int] = []
    indices: list[int] = []
    width = 0.02  # metres: thin enough not to hide the pose
    for j in range(1, n_joints):
        a, b = rest[sk.parents[j]], rest[j]
        axis = b - a
        length = np.linalg.norm(axis)
        if length < 1e-6:
            continue
        u = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 * length else [1.0, 0, 0])
        u = u / np.linalg.norm(u) * width
        v = np.cross(axis / length, u)
        mid = a + 0.2 * axis
        base = len(positions)
        positions += [a, mid + u, mid + v, mid - u, mid - v, b]
        joints += [sk.parents[j]] * 6
        for k in range(4):
            side, nxt = base + 1 + k, base + 1 + (k + 1) % 4
            indices += [base, nxt, side, side, nxt, base + 5]
    primitive = G.Primitive(
        attributes=G.Attributes(
            POSITION=add(np.array(positions), G.VEC3, target=G.ARRAY_BUFFER, bounds=True),
            JOINTS_0=add(np.array([[j, 0, 0, 0] for j in joints]), G.VEC4, _USHORT, G.ARRAY_BUFFER),
            WEIGHTS_0=add(
                np.tile([1.0, 0.0, 0.0, 0.0], (len(joints), 1)), G.VEC4, target=G.ARRAY_BUFFER
            ),
        ),
        indices=add(np.array(indices), G.SCALAR, _USHORT, G.ELEMENT_ARRAY_BUFFER),
    )
    mesh_node = len(nodes)
    nodes.append(G.Node(name=f"{name}_mesh", mesh=0, skin=0))

    # Animation: rotations (x, y, z, w) of every joint, translations where they move.
    times = add(np.arange(n_frames) * motion.frame_time, G.SCALAR, bounds=True)
    samplers, channels = [], []

    def animate(node: int, path: str, values: np.ndarray, kind: str) -> None:
        samplers.append(
            G.AnimationSampler(input=times, output=add(values, kind), interpolation="LINEAR")
        )
        channels.append(
            G.AnimationChannel(
                sampler=len(samplers) - 1, target=G.AnimationChannelTarget(node=node, path=path)
            )
        )

    moving = [0] + [
        j
        for j in range(1, n_joints)
        if motion.translations is not None and np.ptp(local[:, j], axis=0).max() > 1e-9
    ]
    for j in moving:
        animate(j, "translation", local[:, j], G.VEC3)
    for j in range(n_joints):
        q = motion.rotations[:, j]
        animate(j, "rotation", q[:, [1, 2, 3, 0]], G.VEC4)

    doc = G.GLTF2(
        asset=G.Asset(version="2.0", generator="stylize"),
        scene=0,
        scenes=[G.Scene(name=name, nodes=[0, mesh_node])],
        nodes=nodes,
        meshes=[G.Mesh(name=f"{name}_mesh", primitives=[primitive])],
        skins=[
            G.Skin(
                name=f"{name}_skin",
                joints=list(range(n_joints)),
                inverseBindMatrices=ibm,
                skeleton=0,
            )
        ],
        animations=[G.Animation(name=name, samplers=samplers, channels=channels)],
        accessors=accessors,
        bufferViews=views,
        buffers=[G.Buffer(byteLength=len(blob))],
    )
    doc.set_binary_blob(bytes(blob))
    return doc


def glb_bytes(motion: Motion, metres_per_unit: float) -> bytes:
    """A binary glTF (.glb): one file, the buffer inside."""
    return b"".join(to_gltf(motion, metres_per_unit).save_to_bytes())


def gltf_bytes(motion: Motion, metres_per_unit: float) -> bytes:
    """A text glTF (.gltf) with its buffer embedded as a data: URI (one file to hand over)."""
    doc = to_gltf(motion, metres_per_unit)
    doc.convert_buffers(G.BufferFormat.DATAURI)
    return doc.gltf_to_json().encode()


def joint_positions(doc: G.GLTF2) -> tuple[list[str], np.ndarray]:
    """(joint names, (T, J, 3) world positions) by composing the document's node TRS with
    its animation, frame by frame: what a glTF viewer shows. For checking a written file."""
    blob = doc.binary_blob()
    if blob is None:  # .gltf with a data: URI
        doc.convert_buffers(G.BufferFormat.BINARYBLOB)
        blob = doc.binary_blob()

    def read(index: int) -> np.ndarray:
        acc = doc.accessors[index]
        view = doc.bufferViews[acc.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
        dtype = np.float32 if acc.componentType == _FLOAT else np.uint16
        data = np.frombuffer(
            blob, dtype, acc.count * width, view.byteOffset + (acc.byteOffset or 0)
        )
        return data.reshape(acc.count, width)

    joints = doc.skins[0].joints
    anim = doc.animations[0]
    frames = len(read(anim.samplers[0].input))
    trs = {
        j: {
            "translation": np.tile(doc.nodes[j].translation or [0, 0, 0], (frames, 1)),
            "rotation": np.tile([0, 0, 0, 1.0], (frames, 1)),
        }
        for j in joints
    }
    for ch in anim.channels:
        trs[ch.target.node][ch.target.path] = read(anim.samplers[ch.sampler].output).astype(
            np.float64
        )
    parent = {c: p for p in joints for c in (doc.nodes[p].children or [])}
    world_r: dict[int, np.ndarray] = {}
    world_t: dict[int, np.ndarray] = {}
    for j in joints:  # parents come first in the skin's order (the BVH's)
        q = trs[j]["rotation"][:, [3, 0, 1, 2]]
        t = trs[j]["translation"]
        if j in parent:
            p = parent[j]
            world_t[j] = world_t[p] + R.rotate(world_r[p], t)
            world_r[j] = R.multiply(world_r[p], q)
        else:
            world_t[j], world_r[j] = t, q
    names = [doc.nodes[j].name for j in joints]
    return names, np.stack([world_t[j] for j in joints], axis=1)


def check_positions(motion: Motion, metres_per_unit: float, doc: G.GLTF2) -> float:
    """Largest distance between the document's joints and the motion's, in body heights."""
    _, got = joint_positions(doc)
    want, _ = forward_kinematics(motion)
    want = want * metres_per_unit
    height = np.ptp(want[0, :, 1]) or 1.0
    return float(np.abs(got - want).max() / height)
