#!/usr/bin/env python3
"""Re-simulate a dataset's grasps in MuJoCo with DexGraspBench's force-closure protocol.

    python3 scripts/crosscheck_mujoco.py DATASET [--per-hand 100] [--hands leap,dlr_hit2]
    python3 scripts/crosscheck_mujoco.py --cases ../shared/refdata/execution_cases.jsonl

The second engine that our Q1 labels are checked against (issue #28, docs/Q1.md). Each grasp
is executed as a robot would: the hand (built from the dataset's own URDF, collision shapes
only) starts at the pregrasp, its wrist follows a mocap body and its joints follow position
actuators through pregrasp -> grasp -> squeeze, then an external force pulls the object.

The protocol is DexGraspBench's (`../shared/reference/methods.md` §5.1, commit 1e7a5a6,
`src/task/eval_func/fc_mocap.py`, `src/util/hand_util.py`, `config/task/eval.yaml`):
- timestep 0.004 s, implicitfast, elliptic cones, impratio 10, 2 noslip iterations, gravity off;
- friction [0.6, 0.02] (sliding, torsional) on every geom, condim 4; hand geoms solimp
  [0.5, 0.99, 0.0001], solref [0.005, 1];
- the object a free body of its convex parts, 0.1 kg; the hand root a free body welded to a
  mocap body; position actuators with kp = 5 on the actuated joints;
- pregrasp -> grasp and grasp -> squeeze, each 10 interpolated targets x 10 steps (wrist
  pose and joints together);
- then a force of 10 x mass on the object along -x, +x, -y, +y, -z, +z (object frame = world),
  10 checks 50 steps apart; a direction passes while the object stays within 5 cm and 15 deg of
  its pose before the hand moved;
- a grasp whose pregrasp penetrates the object (or the hand itself) by more than 1 cm is rejected.

What the protocol leaves to the hand's own model, and what we chose (flags below):
- URDF `<limit effort>` becomes the actuator's force range (none where the URDF has none);
- joint damping 0.1 N m s/rad and armature 0.001 kg m^2 unless the URDF's `<dynamics>` says;
- mimic joints become MuJoCo joint equalities;
- hand link pairs that already touch at the open pose do not collide (as the menagerie LEAP
  model's `exclude`s), parent-child pairs never do (MuJoCo's rule);
- a URDF mesh collider is its convex hull (MuJoCo's rule), as in DexGraspBench's assets.

Directions are independent: each starts from the same squeezed state (copied, so the six are
bit for bit the runs a reset would give). Reported per hand: how often "Q1 >= 0.5" agrees with
">= 3 of 6 directions pass", precision and recall of our positives (Q1 >= 0.5, and `valid`), and
where failures happen: `rejected` (pregrasp penetration), `approach` (the object already moved
past the thresholds at the grasp), `squeeze`, `trial`.

Needs mujoco, numpy and pyarrow; when they are missing the script makes its own venv
(`.venv-crosscheck` beside the project, or $DEXFARM_CROSSCHECK_VENV) and runs itself there.
"""
import argparse
import glob
import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

MUJOCO_VERSION = "4.1.0"


def _bootstrap():
    """Re-run this script in a venv with mujoco, numpy and pyarrow when they are missing."""
    try:
        import mujoco  # noqa: F401
        import numpy  # noqa: F401
        import pyarrow  # noqa: F401
        return
    except ImportError:
        pass
    if os.environ.get("DEXFARM_CROSSCHECK_BOOTSTRAPPED"):
        sys.exit("crosscheck_mujoco.py: mujoco, numpy or pyarrow still missing after the setup")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    venv = os.environ.get("DEXFARM_CROSSCHECK_VENV", os.path.join(root, ".venv-crosscheck"))
    py = os.path.join(venv, "bin", "python")
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", venv])
    subprocess.check_call([py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                           f"mujoco=={MUJOCO_VERSION}", "numpy", "pyarrow"])
    env = dict(os.environ, DEXFARM_CROSSCHECK_BOOTSTRAPPED="1")
    os.execve(py, [py, os.path.abspath(__file__)] + sys.argv[1:], env)


_bootstrap()

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402


# ---------------------------------------------------------------- protocol settings
class Protocol:
    """DexGraspBench's numbers (methods.md §5.1), and our defaults for what it leaves open."""

    timestep_s = 0.004
    friction = (0.6, 0.02)
    hand_solimp = (0.5, 0.99, 0.0001)
    hand_solref = (0.005, 1.0)
    object_mass_kg = 0.1
    kp = 5.0
    kv = 0.0  # the position actuator's own damping (menagerie's LEAP: 0.01)
    joint_damping = 0.1
    joint_armature = 0.001
    joint_frictionloss = 0.0
    interp_targets = 10
    steps_per_target = 10
    force_factor = 10.0  # the force is force_factor x object mass, N
    checks = 10
    steps_per_check = 50
    max_displacement_m = 0.05
    max_rotation_deg = 15.0
    max_pregrasp_penetration_m = 0.01
    # the pile's own contacts (table and instances, `--scenes`): MuJoCo's default time constant,
    # 0.02 s, lets 9 of 120 default piles drift more than 2 mm in 1 s without the hand (soft
    # contacts sink and slump); at 0.005 (the hand's; MuJoCo keeps it at least 2 time steps) 2 do
    pile_solref = (0.005, 1.0)
    pass_directions = 3  # ">= 3 of 6" is the label a grasp's Q1 >= 0.5 is compared with


DIRECTIONS = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]


# ---------------------------------------------------------------- small maths
def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def rpy_quat(rpy):
    """URDF roll-pitch-yaw (rad) -> quaternion [w x y z] of Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    qx = np.array([math.cos(r / 2), math.sin(r / 2), 0, 0])
    qy = np.array([math.cos(p / 2), 0, math.sin(p / 2), 0])
    qz = np.array([math.cos(y / 2), 0, 0, math.sin(y / 2)])
    return quat_mul(qz, quat_mul(qy, qx))


def slerp(q0, q1, t):
    q0 = np.asarray(q0, float) / np.linalg.norm(q0)
    q1 = np.asarray(q1, float) / np.linalg.norm(q1)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    th = math.acos(d)
    return (math.sin((1 - t) * th) * q0 + math.sin(t * th) * q1) / math.sin(th)


def pose_delta(p0, p1):
    """(metres, degrees) between two poses [x y z qw qx qy qz]."""
    dpos = float(np.linalg.norm(np.asarray(p1[:3]) - np.asarray(p0[:3])))
    d = abs(float(np.dot(p0[3:7], p1[3:7])) / (np.linalg.norm(p0[3:7]) * np.linalg.norm(p1[3:7])))
    return dpos, math.degrees(2 * math.acos(min(1.0, d)))


def _floats(text, n=None, default=None):
    if text is None:
        return default
    v = [float(s) for s in text.split()]
    if n is not None and len(v) != n:
        raise ValueError(f"expected {n} numbers, got '{text}'")
    return v


# ---------------------------------------------------------------- the hand from its URDF
class UrdfError(Exception):
    pass


def _resolve_mesh(urdf_path, filename):
    base = os.path.dirname(os.path.abspath(urdf_path))
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        candidates = [os.path.join(base, rest), os.path.join(base, rest.split("/", 1)[-1])]
    elif filename.startswith("file://"):
        candidates = [filename[len("file://"):]]
    else:
        candidates = [filename if os.path.isabs(filename) else os.path.join(base, filename)]
    for c in candidates:
        if os.path.exists(c):
            return c
    raise UrdfError(f"{urdf_path}: mesh '{filename}' not found")


def add_hand(spec, urdf_path, proto, prefix="hand/"):
    """Builds the URDF's links as bodies under a free root welded to a mocap body.

    Returns (root body name, {joint name: (kind, mimic master, multiplier, offset)}).
    Only collision geometry is built; visual geometry is not needed here.
    """
    try:
        robot = ET.parse(urdf_path).getroot()
    except (ET.ParseError, OSError) as e:
        raise UrdfError(f"{urdf_path}: {e}")
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = robot.findall("joint")
    children = {}
    child_links = set()
    for j in joints:
        parent = j.find("parent").get("link")
        child = j.find("child").get("link")
        for name in (parent, child):
            if name not in links:
                raise UrdfError(f"{urdf_path}: joint '{j.get('name')}' names missing link '{name}'")
        children.setdefault(parent, []).append(j)
        child_links.add(child)
    roots = [n for n in links if n not in child_links]
    if len(roots) != 1:
        raise UrdfError(f"{urdf_path}: expected one root link, found {roots}")
    root = roots[0]

    joint_info = {}
    mesh_count = [0]

    def add_link(body, link_name):
        link = links[link_name]
        inertial = link.find("inertial")
        if inertial is not None and inertial.find("mass") is not None:
            o = inertial.find("origin")
            body.explicitinertial = True
            body.mass = max(float(inertial.find("mass").get("value")), 1e-6)
            body.ipos = _floats(o.get("xyz") if o is not None else None, 3, [0, 0, 0])
            body.iquat = rpy_quat(_floats(o.get("rpy") if o is not None else None, 3, [0, 0, 0]))
            i = inertial.find("inertia")
            if i is not None:
                vals = [float(i.get(k, 0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
                body.fullinertia = [max(v, 1e-9) if k < 3 else v for k, v in enumerate(vals)]
            else:
                body.fullinertia = [1e-7, 1e-7, 1e-7, 0, 0, 0]
        for k, col in enumerate(link.findall("collision")):
            o = col.find("origin")
            pos = _floats(o.get("xyz") if o is not None else None, 3, [0, 0, 0])
            quat = rpy_quat(_floats(o.get("rpy") if o is not None else None, 3, [0, 0, 0]))
            g = col.find("geometry")
            shape = list(g)[0] if g is not None and len(g) else None
            if shape is None:
                raise UrdfError(f"{urdf_path}: link '{link_name}' collision {k} has no geometry")
            kw = dict(name=f"{prefix}{link_name}/c{k}", pos=pos, quat=quat, density=0,
                      solimp=list(proto.hand_solimp) + [0.5, 2], solref=list(proto.hand_solref))
            if shape.tag == "box":
                s = _floats(shape.get("size"), 3)
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[x / 2 for x in s], **kw)
            elif shape.tag == "sphere":
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE,
                              size=[float(shape.get("radius")), 0, 0], **kw)
            elif shape.tag in ("cylinder", "capsule"):
                t = mujoco.mjtGeom.mjGEOM_CYLINDER if shape.tag == "cylinder" else mujoco.mjtGeom.mjGEOM_CAPSULE
                body.add_geom(type=t, size=[float(shape.get("radius")), float(shape.get("length")) / 2, 0], **kw)
            elif shape.tag == "mesh":
                path = _resolve_mesh(urdf_path, shape.get("filename"))
                mname = f"{prefix}mesh{mesh_count[0]}"
                mesh_count[0] += 1
                spec.add_mesh(name=mname, file=path, scale=_floats(shape.get("scale"), 3, [1, 1, 1]))
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mname, **kw)
            else:
                raise UrdfError(f"{urdf_path}: link '{link_name}' has unknown collision '{shape.tag}'")
        for j in children.get(link_name, []):
            o = j.find("origin")
            child = j.find("child").get("link")
            cbody = body.add_body(
                name=f"{prefix}{child}",
                pos=_floats(o.get("xyz") if o is not None else None, 3, [0, 0, 0]),
                quat=rpy_quat(_floats(o.get("rpy") if o is not None else None, 3, [0, 0, 0])))
            kind = j.get("type")
            name = j.get("name")
            if kind in ("revolute", "continuous", "prismatic"):
                axis = _floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, 3, [1, 0, 0])
                dyn = j.find("dynamics")
                damping = float(dyn.get("damping", proto.joint_damping)) if dyn is not None else proto.joint_damping
                jt = cbody.add_joint(
                    name=f"{prefix}{name}",
                    type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE,
                    axis=axis, damping=damping, armature=proto.joint_armature,
                    frictionloss=proto.joint_frictionloss)
                lim = j.find("limit")
                effort = None
                if lim is not None:
                    if kind != "continuous" and lim.get("lower") is not None:
                        jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                        jt.range = [float(lim.get("lower")), float(lim.get("upper"))]
                    if lim.get("effort") is not None and float(lim.get("effort")) > 0:
                        effort = float(lim.get("effort"))
                mim = j.find("mimic")
                if mim is not None:
                    joint_info[name] = ("mimic", mim.get("joint"), float(mim.get("multiplier", 1)),
                                        float(mim.get("offset", 0)))
                else:
                    joint_info[name] = ("actuated", effort, jt.range if jt.limited else None, None)
            elif kind != "fixed":
                raise UrdfError(f"{urdf_path}: joint '{name}' has unsupported type '{kind}'")
            add_link(cbody, child)

    root_body = spec.worldbody.add_body(name=f"{prefix}{root}")
    root_body.add_freejoint(name=f"{prefix}root_free")
    add_link(root_body, root)
    spec.worldbody.add_body(name="mocap", mocap=True)
    spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="mocap", name2=f"{prefix}{root}",
                      objtype=mujoco.mjtObj.mjOBJ_BODY, solimp=[0.9, 0.95, 0.001, 0.5, 2],
                      data=[0] * 10 + [1, 0])
    for name, info in joint_info.items():
        if info[0] == "mimic":
            if info[1] not in joint_info:
                raise UrdfError(f"{urdf_path}: joint '{name}' mimics unknown joint '{info[1]}'")
            spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{prefix}{name}",
                              name2=f"{prefix}{info[1]}", objtype=mujoco.mjtObj.mjOBJ_JOINT,
                              data=[info[3], info[2]] + [0] * 10)
        else:
            act = spec.add_actuator(name=f"{prefix}{name}", target=f"{prefix}{name}",
                                    trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=proto.kp, kv=proto.kv)
            if info[2] is not None:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.ctrlrange = list(info[2])
            if info[1] is not None:
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-info[1], info[1]]
    return f"{prefix}{root}", joint_info


# ---------------------------------------------------------------- the object
def read_obj_parts(path):
    """An OBJ's groups ('g' or 'o') as separate vertex arrays (m); one part when it has none."""
    verts, parts, current = [], [], None
    with open(path) as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                verts.append([float(x) for x in t[1:4]])
            elif t[0] in ("g", "o"):
                current = None
            elif t[0] == "f":
                if current is None:
                    current = set()
                    parts.append(current)
                for tok in t[1:]:
                    i = int(tok.split("/")[0])
                    current.add(i - 1 if i > 0 else len(verts) + i)
    verts = np.asarray(verts, float)
    return [verts[sorted(p)] for p in parts if len(p) >= 4]


def add_object(spec, parts=None, mesh_file=None, scale=1.0):
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint(name="object_free")
    if mesh_file is not None:
        spec.add_mesh(name="object_mesh0", file=mesh_file, scale=[scale] * 3)
        body.add_geom(name="object/c0", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object_mesh0")
    for k, v in enumerate(parts or []):
        spec.add_mesh(name=f"object_mesh{k}", uservert=(v * scale).reshape(-1).tolist())
        body.add_geom(name=f"object/c{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_mesh{k}")


# ---------------------------------------------------------------- one grasp
class Executor:
    """One hand and one object in a MuJoCo world set up as DexGraspBench's MjHO."""

    def __init__(self, urdf_path, joint_names, object_parts=None, object_mesh=None,
                 object_scale=1.0, open_q=None, proto=Protocol):
        self.proto = proto
        spec = mujoco.MjSpec()
        spec.option.timestep = proto.timestep_s
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10
        spec.option.noslip_iterations = 2
        spec.compiler.degree = False  # URDF limits are radians
        spec.compiler.balanceinertia = True
        self.root, self.joint_info = add_hand(spec, urdf_path, proto)
        self._add_world(spec, object_parts, object_mesh, object_scale)
        for g in spec.geoms:
            g.friction = [proto.friction[0], proto.friction[1], g.friction[2]]
            g.condim = 4
        self._after_friction(spec)
        self.spec = spec
        self.joint_names = list(joint_names)
        for n in self.joint_names:
            if n not in self.joint_info:
                raise UrdfError(f"{urdf_path}: joint '{n}' of the dataset is not a moving joint")
        self._compile()
        # pairs of hand links that already touch at the open pose never collide (self-collision
        # then means new overlaps, as the issue's definition and the menagerie models' excludes)
        q0 = np.zeros(len(self.joint_names)) if open_q is None else np.asarray(open_q, float)
        self.set_state([0, 0, 10.0, 1, 0, 0, 0], q0)
        mujoco.mj_forward(self.model, self.data)
        pairs = set()
        for c in self.data.contact[: self.data.ncon]:
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            if b1 in self.hand_bodies and b2 in self.hand_bodies and c.dist < 0:
                pairs.add((self.model.body(b1).name, self.model.body(b2).name))
        if pairs:
            for a, b in sorted(pairs):
                spec.add_exclude(bodyname1=a, bodyname2=b)
            self._compile()
        self.excluded_pairs = sorted(pairs)

    def _add_world(self, spec, object_parts, object_mesh, object_scale):
        """What the hand meets: here the one object (the pile subclass adds the table and the
        other instances)."""
        add_object(spec, object_parts, object_mesh, object_scale)

    def _after_friction(self, spec):
        """A hook after every geom got the protocol's friction (the pile sets its own)."""

    def _compile(self):
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.obj_body = m.body("object").id
        # the object weighs object_mass_kg whatever its volume (inertia scales with the mass;
        # 0 keeps its geoms' density)
        if self.proto.object_mass_kg > 0:
            s = self.proto.object_mass_kg / m.body_mass[self.obj_body]
            m.body_mass[self.obj_body] *= s
            m.body_inertia[self.obj_body] *= s
        self.obj_qadr = m.jnt_qposadr[m.joint("object_free").id]
        self.obj_dadr = m.jnt_dofadr[m.joint("object_free").id]
        self.root_qadr = m.jnt_qposadr[m.joint("hand/root_free").id]
        self.hand_bodies = {i for i in range(m.nbody) if m.body(i).name.startswith("hand/")}
        self.jadr = {n: m.jnt_qposadr[m.joint(f"hand/{n}").id] for n in self.joint_info}
        self.act = [m.actuator(f"hand/{n}").id for n in self.joint_names]

    def _full_q(self, q):
        full = dict(zip(self.joint_names, q))
        for n, info in self.joint_info.items():
            if info[0] == "mimic":
                full[n] = info[2] * full.get(info[1], 0.0) + info[3]
        return full

    def set_state(self, wrist_pose, q):
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.root_qadr:self.root_qadr + 7] = wrist_pose
        for n, v in self._full_q(q).items():
            d.qpos[self.jadr[n]] = v
        d.qpos[self.obj_qadr:self.obj_qadr + 7] = [0, 0, 0, 1, 0, 0, 0]
        d.mocap_pos[0] = wrist_pose[:3]
        d.mocap_quat[0] = wrist_pose[3:7]
        d.ctrl[self.act] = q

    def penetrations(self):
        """(deepest hand-object, deepest hand-hand) penetration at the current state, m."""
        ho = hh = 0.0
        for c in self.data.contact[: self.data.ncon]:
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            h1, h2 = b1 in self.hand_bodies, b2 in self.hand_bodies
            if h1 and h2:
                hh = max(hh, -c.dist)
            elif (h1 and b2 == self.obj_body) or (h2 and b1 == self.obj_body):
                ho = max(ho, -c.dist)
        return ho, hh

    def object_pose(self):
        return np.array(self.data.qpos[self.obj_qadr:self.obj_qadr + 7])

    def _drive(self, pose0, q0, pose1, q1):
        p = self.proto
        for j in range(p.interp_targets):
            t = (j + 1) / p.interp_targets
            self.data.mocap_pos[0] = (1 - t) * np.asarray(pose0[:3]) + t * np.asarray(pose1[:3])
            self.data.mocap_quat[0] = slerp(pose0[3:7], pose1[3:7], t)
            self.data.ctrl[self.act] = (1 - t) * np.asarray(q0) + t * np.asarray(q1)
            mujoco.mj_step(self.model, self.data, nstep=p.steps_per_target)

    def execute(self, pre_pose, pre_q, grasp_pose, grasp_q, squeeze_q):
        """Runs the protocol; returns a dict with the directions passed and where it failed."""
        p = self.proto
        self.set_state(pre_pose, pre_q)
        mujoco.mj_forward(self.model, self.data)
        ho, hh = self.penetrations()
        out = {"pregrasp_penetration_m": ho, "pregrasp_self_penetration_m": hh}
        if ho > p.max_pregrasp_penetration_m or hh > p.max_pregrasp_penetration_m:
            return dict(out, passed=[False] * 6, directions=0, stage="rejected",
                        approach_shift_m=None, squeeze_shift_m=None)
        before = self.object_pose()
        self._drive(pre_pose, pre_q, grasp_pose, grasp_q)
        after_approach = pose_delta(before, self.object_pose())
        self._drive(grasp_pose, grasp_q, grasp_pose, squeeze_q)
        after_squeeze = pose_delta(before, self.object_pose())
        squeezed = mujoco.MjData(self.model)
        mujoco.mj_copyData(squeezed, self.model, self.data)
        force = p.force_factor * float(self.model.body_mass[self.obj_body])
        passed = []
        for direction in DIRECTIONS:
            mujoco.mj_copyData(self.data, self.model, squeezed)
            self.data.xfrc_applied[self.obj_body, :3] = force * np.asarray(direction, float)
            ok = True
            for _ in range(p.checks):
                mujoco.mj_step(self.model, self.data, nstep=p.steps_per_check)
                dpos, dang = pose_delta(before, self.object_pose())
                # MuJoCo resets a simulation that blew up (bad accelerations): that is a failure
                if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not (dpos < p.max_displacement_m and dang < p.max_rotation_deg):
                    ok = False
                    break
            passed.append(ok)
        self.data.xfrc_applied[:] = 0
        n = sum(passed)
        if n == 6:
            stage = "none"
        elif not (after_approach[0] < p.max_displacement_m and after_approach[1] < p.max_rotation_deg):
            stage = "approach"
        elif not (after_squeeze[0] < p.max_displacement_m and after_squeeze[1] < p.max_rotation_deg):
            stage = "squeeze"
        else:
            stage = "trial"
        return dict(out, passed=passed, directions=n, stage=stage,
                    approach_shift_m=after_approach[0], approach_turn_deg=after_approach[1],
                    squeeze_shift_m=after_squeeze[0], squeeze_turn_deg=after_squeeze[1])


# ---------------------------------------------------------------- the pile (issue #46)
class Pile:
    """What a settled scene needs of the dataset's spec, SI units: the table (top at z = 0), the
    pile's physics and the lift's schedule and success rule (`docs/LABELS.md`)."""

    def __init__(self, spec):
        t, ph, lf = spec["table"], spec["physics"], spec["lift"]
        self.table_half = [t["size_m"][0] / 2, t["size_m"][1] / 2, t["thickness_m"] / 2]
        self.friction = float(ph["friction"])
        self.density = float(ph["density_kg_m3"])
        self.gravity = float(ph["gravity_m_s2"])
        self.object_mass_kg = float(lf["object_mass_kg"])
        self.height_m = float(lf["height_m"])
        self.lift_time_s = float(lf["lift_time_s"])
        self.hold_time_s = float(lf["hold_time_s"])
        self.min_rise_m = float(lf["min_rise_m"])
        self.max_carry_error_m = float(lf["max_carry_error_m"])
        self.max_other_m = float(lf["max_other_displacement_m"])
        # a hand that penetrates the table or a neighbour deeper than this on the approach or
        # the squeeze has collided (the scene's Q2 rule)
        self.contact_m = float(spec["labels"]["penetration_threshold_m"])

    def success(self, rise, carry, other):
        return rise >= self.min_rise_m and carry <= self.max_carry_error_m and other <= self.max_other_m


class PileExecutor(Executor):
    """The hand in a settled pile: the table a fixed box, every instance a free body of its convex
    parts at its settled pose (the grasped one named `object`, `pile.object_mass_kg`; the others
    `pile.density`), the pile's friction on the table and the instances (the hand keeps the
    protocol's; MuJoCo takes the larger of two geoms'), gravity on. `instances` is a list of
    (convex parts, object frame, m; scene_from_object as x y z qw qx qy qz); `target` indexes it."""

    def __init__(self, urdf_path, joint_names, instances, target, pile, open_q=None, proto=Protocol):
        self.instances, self.target, self.pile = instances, target, pile
        proto = type("P", (proto,), dict(object_mass_kg=pile.object_mass_kg))
        super().__init__(urdf_path, joint_names, open_q=open_q, proto=proto)

    def _add_world(self, spec, object_parts, object_mesh, object_scale):
        p = self.pile
        spec.option.disableflags = 0
        spec.option.gravity = [0, 0, -p.gravity]
        spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=p.table_half,
                                pos=[0, 0, -p.table_half[2]])
        for k, (parts, pose) in enumerate(self.instances):
            name = "object" if k == self.target else f"inst{k}"
            body = spec.worldbody.add_body(name=name, pos=list(pose[:3]), quat=list(pose[3:7]))
            body.add_freejoint(name=f"{name}_free")
            for j, v in enumerate(parts):
                spec.add_mesh(name=f"{name}_mesh{j}", uservert=np.asarray(v, float).reshape(-1).tolist())
                body.add_geom(name=f"{name}/c{j}", type=mujoco.mjtGeom.mjGEOM_MESH,
                              meshname=f"{name}_mesh{j}", density=p.density)

    def _after_friction(self, spec):
        for g in spec.geoms:
            if not g.name.startswith("hand/"):
                g.friction = [self.pile.friction, self.proto.friction[1], g.friction[2]]
                g.solref = list(self.proto.pile_solref)

    def _compile(self):
        super()._compile()
        m = self.model
        self.inst_qadr = []
        for k in range(len(self.instances)):
            name = "object" if k == self.target else f"inst{k}"
            self.inst_qadr.append(m.jnt_qposadr[m.joint(f"{name}_free").id])

    def set_state(self, wrist_pose, q):
        super().set_state(wrist_pose, q)
        # every instance back at its settled pose (the base puts the object at the origin)
        for (_, pose), a in zip(self.instances, self.inst_qadr):
            self.data.qpos[a:a + 7] = pose

    def positions(self):
        return np.array([self.data.qpos[a:a + 3] for a in self.inst_qadr])

    def hand_penetration(self, besides_target=False):
        """Deepest penetration of the hand into the table or any instance (besides_target: but the
        grasped one), m."""
        deepest = 0.0
        for c in self.data.contact[: self.data.ncon]:
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            if (b1 in self.hand_bodies) != (b2 in self.hand_bodies):
                if besides_target and self.obj_body in (b1, b2):
                    continue
                deepest = max(deepest, -c.dist)
        return deepest

    def rest_drift(self, seconds=1.0):
        """The pile alone (the hand parked 10 m up): the largest displacement of an instance from
        its settled pose over `seconds` of simulation, m."""
        self.set_state([0, 0, 10.0, 1, 0, 0, 0], np.zeros(len(self.joint_names)))
        mujoco.mj_forward(self.model, self.data)
        start = self.positions()
        drift = 0.0
        for _ in range(int(round(seconds / self.proto.timestep_s))):
            mujoco.mj_step(self.model, self.data)
            drift = max(drift, float(np.linalg.norm(self.positions() - start, axis=1).max()))
        return drift

    def execute_lift(self, pre_pose, pre_q, grasp_pose, grasp_q, squeeze_q):
        """pregrasp -> grasp -> squeeze (the protocol's schedule), then the wrist rises
        `pile.height_m` in `pile.lift_time_s` and holds `pile.hold_time_s`; the lift's success
        rule of the dataset. Stops at the first step at which another instance has moved more
        than `pile.max_other_m` (the lift has failed, as ours). Returns a dict with the stage at
        which it failed: rejected, approach, squeeze, lift, or none."""
        p, pile = self.proto, self.pile
        self.set_state(pre_pose, pre_q)
        mujoco.mj_forward(self.model, self.data)
        pen = self.hand_penetration()
        out = dict(pregrasp_penetration_m=pen)
        if pen > p.max_pregrasp_penetration_m:
            return dict(out, success=False, stage="rejected", rise_m=0.0, carry_error_m=pile.height_m,
                        other_displacement_m=0.0)
        start = self.positions()
        others = [k for k in range(len(self.instances)) if k != self.target]
        state = dict(other=0.0, contact=0.0, watch_contact=True)

        def step():
            mujoco.mj_step(self.model, self.data)
            if others:
                d = np.linalg.norm(self.positions()[others] - start[others], axis=1).max()
                state["other"] = max(state["other"], float(d))
            if state["watch_contact"]:
                state["contact"] = max(state["contact"], self.hand_penetration(besides_target=True))
            bad = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
            return not bad and state["other"] <= pile.max_other_m and state["contact"] <= pile.contact_m

        def drive(pose0, q0, pose1, q1):
            for j in range(p.interp_targets):
                t = (j + 1) / p.interp_targets
                self.data.mocap_pos[0] = (1 - t) * np.asarray(pose0[:3]) + t * np.asarray(pose1[:3])
                self.data.mocap_quat[0] = slerp(pose0[3:7], pose1[3:7], t)
                self.data.ctrl[self.act] = (1 - t) * np.asarray(q0) + t * np.asarray(q1)
                for _ in range(p.steps_per_target):
                    if not step():
                        return False
            return True

        def result(stage, carried_from, up):
            end = self.positions()[self.target]
            rise = float(end[2] - start[self.target][2])
            carry = float(np.linalg.norm(carried_from + np.array([0, 0, up]) - end))
            ok = stage == "none" and pile.success(rise, carry, state["other"])
            if not ok and stage in ("approach", "squeeze") and state["contact"] > pile.contact_m:
                stage += " contact"  # the hand met the table or a neighbour: a collision
            return dict(out, success=ok, stage="none" if ok else (stage if stage != "none" else "lift"),
                        rise_m=rise, carry_error_m=carry, other_displacement_m=state["other"],
                        contact_penetration_m=state["contact"])

        if not drive(pre_pose, pre_q, grasp_pose, grasp_q):
            return result("approach", start[self.target], 0.0)
        if not drive(grasp_pose, grasp_q, grasp_pose, squeeze_q):
            return result("squeeze", start[self.target], 0.0)
        # lifting, the fingers may brush what the object rested on: only displacements count
        state["watch_contact"] = False
        squeezed = self.positions()[self.target].copy()
        n_lift = max(1, int(round(pile.lift_time_s / p.timestep_s)))
        n_hold = int(round(pile.hold_time_s / p.timestep_s))
        z0 = float(grasp_pose[2])
        up = 0.0
        for i in range(n_lift + n_hold):
            up = pile.height_m * min(i + 1, n_lift) / n_lift
            self.data.mocap_pos[0] = [grasp_pose[0], grasp_pose[1], z0 + up]
            if not step():
                return result("lift", squeezed, up)
        return result("none", squeezed, up)


PINCH_URDF = """<robot name="pinch">
  <link name="palm"><inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 -0.10"/><geometry><box size="0.04 0.08 0.02"/></geometry></collision></link>
  <link name="left"><inertial><mass value="0.02"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry><box size="0.02 0.01 0.04"/></geometry></collision></link>
  <link name="right"><inertial><mass value="0.02"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial><collision><geometry><box size="0.02 0.01 0.04"/></geometry></collision></link>
  <joint name="jl" type="prismatic"><parent link="palm"/><child link="left"/><origin xyz="0 0.03 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.02" effort="10" velocity="1"/></joint>
  <joint name="jr" type="prismatic"><parent link="palm"/><child link="right"/><origin xyz="0 -0.03 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.02" effort="10" velocity="1"/></joint>
</robot>"""


def run_pile_cases(proto):
    """Hand-made piles with known outcomes (issue #46), the two-finger pinch of the Rust tests
    (`tests/it/scenes.rs`) from above, its fingers on the ±y faces of a 4 cm cube on the table:
    alone it is lifted; with the fingers left open the cube stays; with a neighbour under a
    finger's path the approach collides; every pile stays within 2 mm for 1 s without the
    hand. Prints one line per case and returns whether all passed."""
    import tempfile
    spec = {"table": {"size_m": [1.0, 0.8], "thickness_m": 0.05},
            "physics": {"friction": 0.6, "density_kg_m3": 500.0, "gravity_m_s2": 9.81},
            "lift": {"object_mass_kg": 0.1, "height_m": 0.2, "lift_time_s": 1.0, "hold_time_s": 1.0,
                     "min_rise_m": 0.15, "max_carry_error_m": 0.02, "max_other_displacement_m": 0.02},
            "labels": {"penetration_threshold_m": 0.001}}
    pile = Pile(spec)
    cube = [np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.02, 0.02) for z in (-0.02, 0.02)])]
    # the wrist 2.5 cm up, its approach (+z) turned down; the pregrasp 5 cm higher, fingers open
    down = [0.0, 1.0, 0.0, 0.0]  # 180 deg about x
    grasp, pre = [0, 0, 0.025] + down, [0, 0, 0.075] + down
    at = lambda x, y, z: [x, y, z, 1.0, 0.0, 0.0, 0.0]
    cases = [
        ("a lone cube pinched from above is lifted", [(cube, at(0, 0, 0.02))], ([0.005] * 2, [0.009] * 2),
         lambda r: r["success"]),
        ("with the fingers open the cube stays on the table", [(cube, at(0, 0, 0.02))], ([0.0] * 2, [0.0] * 2),
         lambda r: not r["success"] and r["stage"] == "lift" and r["rise_m"] < 0.01),
        ("a neighbour under a finger's path: the approach collides",
         [(cube, at(0, 0, 0.02)), (cube, at(0, 0.047, 0.02))], ([0.005] * 2, [0.009] * 2),
         lambda r: not r["success"] and r["stage"].startswith("approach")),
    ]
    ok_all = True
    with tempfile.TemporaryDirectory() as d:
        urdf = os.path.join(d, "pinch.urdf")
        with open(urdf, "w") as f:
            f.write(PINCH_URDF)
        for name, inst, (q, squeeze), want in cases:
            # the protocol's kp (5, N m/rad for a real hand's revolute joints) on a prismatic
            # finger is 5 N/m: 20 mN at the squeeze; the pinch gets our Q1 v2 prismatic stiffness, 500 N/m
            stiff = type("P", (proto,), dict(kp=500.0))
            ex = PileExecutor(urdf, ["jl", "jr"], inst, 0, pile, proto=stiff)
            drift = ex.rest_drift()
            r = ex.execute_lift(pre, [0.0, 0.0], grasp, q, squeeze)
            ok = want(r) and drift <= 0.002
            ok_all &= ok
            print(f"{'PASS' if ok else 'FAIL'}  {name}: success {r['success']}, stage {r['stage']}, "
                  f"rise {r['rise_m'] * 1000:.1f} mm, others {r['other_displacement_m'] * 1000:.1f} mm, "
                  f"contact {r.get('contact_penetration_m', 0) * 1000:.2f} mm; pile drift {drift * 1000:.2f} mm")
    print(f"pile cases: {'all passed' if ok_all else 'some failed'}")
    return ok_all


def load_scenes(root):
    """The dataset's scenes, scene grasps and what rebuilding a pile needs."""
    import pyarrow as pa

    def read(tname, columns):
        files = sorted(glob.glob(os.path.join(root, tname, f"{tname}-*.parquet")))
        if not files:
            sys.exit(f"crosscheck_mujoco.py: {root}: no {tname} shards")
        return pa.concat_tables([pq.read_table(f, columns=columns) for f in files]).to_pylist()

    with open(os.path.join(root, "manifest.json")) as f:
        manifest = json.load(f)
    scenes = {r["scene_id"]: r for r in read("scenes", ["scene_id", "instance_object_id", "instance_scene_from_object"])}
    rows = read("scene_grasps", ["scene_id", "instance", "grasp_id", "hand", "scene_from_wrist", "class",
                                 "lift_checked", "lift_success"])
    return manifest, scenes, rows


def _pose_mul(a, b):
    """a * b for poses x y z qw qx qy qz."""
    qa = np.asarray(a[3:7], float)
    w, x, y, z = qa
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    t = np.asarray(a[:3], float) + r @ np.asarray(b[:3], float)
    return list(t) + list(quat_mul(qa, np.asarray(b[3:7], float)))


def sample_scene_grasps(rows, hand, per_class, seed):
    """Up to per_class scene grasps of class 2 and as many of the others (classes 0 and 1), of
    one hand, drawn with the seed, in (scene, instance, grasp) order."""
    rng = np.random.default_rng(seed)
    mine = [r for r in rows if r["hand"] == hand]
    pos = [r for r in mine if r["class"] == 2]
    other = [r for r in mine if r["class"] != 2]
    rng.shuffle(pos)
    rng.shuffle(other)
    key = lambda r: (r["scene_id"], r["instance"], r["grasp_id"])
    return sorted(pos[:per_class] + other[:per_class], key=key)


def run_scenes(root, hands_wanted, per_class, seed, proto, out_path):
    """Re-execute a sample of scene grasps in MuJoCo in their own settled piles; per hand the
    precision and agreement of class 2 against "lifted in MuJoCo", the failure stages, and the
    piles' drift without the hand."""
    hands, objects, grasps = load_dataset(root)
    manifest, scenes, rows = load_scenes(root)
    pile = Pile(manifest["settings"]["spec"])
    by_id = {g["grasp_id"]: g for g in grasps}
    parts_cache = {}

    def parts(oid):
        if oid not in parts_cache:
            parts_cache[oid] = read_obj_parts(os.path.join(root, objects[oid]["convex_path"]))
        return parts_cache[oid]

    report = {}
    out = open(out_path, "w") if out_path else None
    for hand, h, urdf in each_hand(root, hands, hands_wanted):
        chosen = sample_scene_grasps(rows, hand, per_class, seed)
        executors, drifts, results = {}, {}, []
        for r in chosen:
            sc = scenes[r["scene_id"]]
            key = (r["scene_id"], r["instance"])
            if key not in executors:
                poses = sc["instance_scene_from_object"]
                inst = [(parts(o), list(poses[k])) for k, o in enumerate(sc["instance_object_id"])]
                executors.clear()  # one pile at a time: the sample is in scene order
                executors[key] = PileExecutor(urdf, h["joint_names"], inst, r["instance"] - 1, pile,
                                              open_q=h["open_pose"], proto=proto)
                if r["scene_id"] not in drifts:
                    drifts[r["scene_id"]] = executors[key].rest_drift()
            g = by_id[r["grasp_id"]]
            pose = sc["instance_scene_from_object"][r["instance"] - 1]
            pre = _pose_mul(pose, g["pregrasp_object_from_wrist"])
            res = executors[key].execute_lift(pre, g["pregrasp_q"], r["scene_from_wrist"], g["q"], g["squeeze_q"])
            row = dict(scene_id=r["scene_id"], instance=r["instance"], grasp_id=r["grasp_id"], hand=hand,
                       label_class=r["class"], lift_success=r["lift_success"], **res)
            results.append(row)
            if out:
                out.write(json.dumps(_finite(row)) + "\n")
        pos = [x for x in results if x["label_class"] == 2]
        tp = sum(x["success"] for x in pos)
        tn = sum(not x["success"] for x in results if x["label_class"] != 2)
        stages = {}
        for x in results:
            if not x["success"]:
                k = f"class {x['label_class']}: {x['stage']}"
                stages[k] = stages.get(k, 0) + 1
        d = sorted(drifts.values())
        s = dict(grasps=len(results), class2=len(pos), others=len(results) - len(pos),
                 mujoco_lifted=sum(x["success"] for x in results),
                 precision=tp / len(pos) if pos else float("nan"),
                 recall=tp / max(1, sum(x["success"] for x in results)) if results else float("nan"),
                 agreement=(tp + tn) / len(results) if results else float("nan"),
                 failure_stages=stages, scenes=len(d),
                 rest_drift_max_m=d[-1] if d else float("nan"),
                 rest_drift_over_2mm=sum(1 for x in d if x > 0.002),
                 rest_drift_median_m=d[len(d) // 2] if d else float("nan"))
        report[hand] = _finite(s)
        print(f"{hand}: {s['grasps']} scene grasps in {s['scenes']} piles ({s['class2']} class 2, {s['others']} others), "
              f"{s['mujoco_lifted']} lifted in MuJoCo")
        print(f"  class 2 precision {_fmt(s['precision'])}  agreement {_fmt(s['agreement'])}  "
              f"recall {_fmt(s['recall'])}")
        print(f"  piles without the hand, 1 s: drift median {1000 * s['rest_drift_median_m']:.2f} mm, "
              f"max {1000 * s['rest_drift_max_m']:.2f} mm, {s['rest_drift_over_2mm']} of {s['scenes']} above 2 mm")
        print(f"  failures by class and stage: {json.dumps(stages, sort_keys=True)}")
    if out:
        out.close()
    return report


# ---------------------------------------------------------------- the reference cases
def expected_ok(expected, result):
    """Does a result match a case's 'expected' text ('6/6 (most)', '0/6', '<= 2/6', 'rejected …')."""
    e = expected.strip()
    if e.startswith("rejected"):
        return result["stage"] == "rejected"
    if result["stage"] == "rejected":
        return False
    n = result["directions"]
    if e.startswith("<="):
        return n <= int(e[2:].split("/")[0])
    if e.startswith(">="):
        return n >= int(e[2:].split("/")[0])
    want = int(e.split("/")[0])
    if "(most)" in e:  # "most" of the six: at least five
        return n >= want - 1
    return n == want


def run_cases(path, proto):
    shared = os.path.dirname(os.path.dirname(os.path.abspath(path)))
    failures = 0
    rows = []
    with open(path) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            c = json.loads(line)
            ex = Executor(os.path.join(shared, c["hand_urdf"]), c["joint_names"],
                          object_mesh=os.path.join(shared, c["object_mesh"]),
                          object_scale=c.get("object_scale", 1.0), proto=proto)
            w = c["wrist_pose"]
            r = ex.execute(w, c["pregrasp"], w, c["grasp"], c["squeeze"])
            ok = expected_ok(c["expected"], r)
            failures += not ok
            rows.append((c["id"], c["expected"], r))
            print(f"{c['id']:<18} expected {c['expected']:<32} got "
                  f"{'rejected' if r['stage'] == 'rejected' else str(r['directions']) + '/6':<9}"
                  f" pregrasp pen {1000 * r['pregrasp_penetration_m']:5.1f} mm"
                  f"  {'ok' if ok else 'MISMATCH'}")
    print(f"{len(rows) - failures} passed, {failures} failed")
    return failures


# ---------------------------------------------------------------- a dataset
def _col(table, name):
    return table.column(name).to_pylist()


def load_dataset(root):
    def read(tname, columns=None):
        files = sorted(glob.glob(os.path.join(root, tname, f"{tname}-*.parquet")))
        if not files:
            sys.exit(f"crosscheck_mujoco.py: {root}: no {tname} shards")
        import pyarrow as pa
        return pa.concat_tables([pq.read_table(f, columns=columns) for f in files])

    hands = pq.read_table(os.path.join(root, "hands", "hands.parquet")).to_pylist()
    objects = {r["object_id"]: r for r in read("objects", ["object_id", "convex_path"]).to_pylist()}
    grasps = read("grasps", ["grasp_id", "object_id", "hand", "object_from_wrist", "q",
                             "pregrasp_object_from_wrist", "pregrasp_q", "squeeze_q", "q1", "valid"])
    return {h["hand"]: h for h in hands}, objects, grasps.to_pylist()


def each_hand(root, hands, wanted):
    """(name, its row of the hands table, its URDF's path) for each wanted hand (None: all)."""
    for hand in wanted or sorted(hands):
        if hand not in hands:
            sys.exit(f"crosscheck_mujoco.py: {root}: no hand '{hand}' (has {sorted(hands)})")
        yield hand, hands[hand], os.path.join(root, hands[hand]["urdf_path"])


def sample(grasps, hand, per_hand, seed):
    """Up to per_hand grasps of a hand, half with Q1 >= 0.5 and half below where there are."""
    rng = np.random.default_rng(seed)
    mine = [g for g in grasps if g["hand"] == hand]
    # a grasp the cascade did not simulate (q1 null) is not valid; it joins the negatives
    pos = [g for g in mine if g["q1"] is not None and g["q1"] >= 0.5]
    neg = [g for g in mine if g["q1"] is None or g["q1"] < 0.5]
    rng.shuffle(pos)
    rng.shuffle(neg)
    k_pos = min(len(pos), max(per_hand // 2, per_hand - len(neg)))
    k_neg = min(len(neg), per_hand - k_pos)
    return sorted(pos[:k_pos] + neg[:k_neg], key=lambda g: g["grasp_id"])


def _finite(x):
    """JSON has no NaN: a ratio with nothing to divide becomes null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def _fmt(x):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.2f}"


def summarize(rows):
    def stats(label):
        tp = sum(1 for r in rows if r[label] and r["sim_pass"])
        fp = sum(1 for r in rows if r[label] and not r["sim_pass"])
        fn = sum(1 for r in rows if not r[label] and r["sim_pass"])
        tn = len(rows) - tp - fp - fn
        prec = tp / (tp + fp) if tp + fp else float("nan")
        rec = tp / (tp + fn) if tp + fn else float("nan")
        return dict(positives=tp + fp, agreement=(tp + tn) / len(rows) if rows else float("nan"),
                    precision=prec, recall=rec)

    stages = {}
    for r in rows:
        if not r["sim_pass"]:
            stages[r["stage"]] = stages.get(r["stage"], 0) + 1
    return _finite(dict(grasps=len(rows), sim_passes=sum(r["sim_pass"] for r in rows),
                        q1=stats("q1_pos"), valid=stats("valid"), failure_stages=stages))


def stress_protocols(proto):
    """The protocol's open settings, each changed on its own (issue #44): what a label should not
    hang on. Each is (name, protocol)."""
    sub = lambda **kw: type("P", (proto,), kw)
    return [
        ("nominal", proto),
        ("armature 0", sub(joint_armature=0.0)),
        # DexGraspBench's own LEAP (mujoco_menagerie leap_hand/right_hand.xml), for every hand
        ("menagerie LEAP drive", sub(kp=3.0, kv=0.01, joint_damping=0.03, joint_frictionloss=0.001, joint_armature=0.0)),
        ("friction 0.5", sub(friction=(0.5, proto.friction[1]))),
    ]


def model_settings(ex):
    """The settings a compiled hand model really has (read back from MuJoCo, to show that a
    stress setting changed what it claims): armature, joint damping and frictionloss of the
    hand's joints, the actuators' kp and kv, the hand geoms' sliding friction (sets of values)."""
    m = ex.model
    dofs = [m.jnt_dofadr[m.joint(f"hand/{n}").id] for n in ex.joint_info]
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in ex.hand_bodies]
    r = lambda v: sorted({round(float(x), 9) for x in v})
    return dict(armature=r(m.dof_armature[dofs]), damping=r(m.dof_damping[dofs]), frictionloss=r(m.dof_frictionloss[dofs]),
                kp=r(m.actuator_gainprm[ex.act, 0]), kv=r(-m.actuator_biasprm[ex.act, 2]), friction=r(m.geom_friction[geoms, 0]))


def run_stress(root, hands_wanted, per_hand, seed, proto, out_path):
    """The same sample under each of stress_protocols(); prints one table row per hand and
    setting and returns {hand: {setting: summary}}."""
    hands, objects, grasps = load_dataset(root)
    report = {}
    out = open(out_path, "w") if out_path else None
    print(f"{'hand':<14} {'setting':<22} {'grasps':>6} {'Q1>=0.5':>8} {'agree':>6} {'prec':>6} {'valid':>6} {'agree':>6} {'prec':>6}  failures")
    for hand, h, urdf in each_hand(root, hands, hands_wanted):
        chosen = sample(grasps, hand, per_hand, seed)
        report[hand] = {}
        for name, p in stress_protocols(proto):
            executors = {}
            rows = []
            for g in chosen:
                oid = g["object_id"]
                if oid not in executors:
                    parts = read_obj_parts(os.path.join(root, objects[oid]["convex_path"]))
                    executors[oid] = Executor(urdf, h["joint_names"], object_parts=parts, open_q=h["open_pose"], proto=p)
                r = executors[oid].execute(g["pregrasp_object_from_wrist"], g["pregrasp_q"], g["object_from_wrist"], g["q"], g["squeeze_q"])
                row = dict(grasp_id=g["grasp_id"], object_id=oid, hand=hand, setting=name, q1=g["q1"],
                           q1_pos=g["q1"] is not None and g["q1"] >= 0.5, valid=g["valid"],
                           sim_pass=r["directions"] >= p.pass_directions, **r)
                rows.append(row)
                if out:
                    out.write(json.dumps(_finite(row)) + "\n")
            s = summarize(rows)
            s["model"] = model_settings(next(iter(executors.values()))) if executors else None
            report[hand][name] = s
            q, v = s["q1"], s["valid"]
            print(f"{hand:<14} {name:<22} {s['grasps']:>6} {q['positives']:>8} {_fmt(q['agreement']):>6} {_fmt(q['precision']):>6} "
                  f"{v['positives']:>6} {_fmt(v['agreement']):>6} {_fmt(v['precision']):>6}  {json.dumps(s['failure_stages'], sort_keys=True)}")
    if out:
        out.close()
    return report


def run_dataset(root, hands_wanted, per_hand, seed, proto, out_path):
    hands, objects, grasps = load_dataset(root)
    report = {}
    out = open(out_path, "w") if out_path else None
    for hand, h, urdf in each_hand(root, hands, hands_wanted):
        chosen = sample(grasps, hand, per_hand, seed)
        executors = {}
        rows = []
        for g in chosen:
            oid = g["object_id"]
            if oid not in executors:
                parts = read_obj_parts(os.path.join(root, objects[oid]["convex_path"]))
                executors[oid] = Executor(urdf, h["joint_names"], object_parts=parts,
                                          open_q=h["open_pose"], proto=proto)
            r = executors[oid].execute(g["pregrasp_object_from_wrist"], g["pregrasp_q"],
                                       g["object_from_wrist"], g["q"], g["squeeze_q"])
            row = dict(grasp_id=g["grasp_id"], object_id=oid, hand=hand, q1=g["q1"],
                       q1_pos=g["q1"] is not None and g["q1"] >= 0.5, valid=g["valid"],
                       sim_pass=r["directions"] >= proto.pass_directions, **r)
            rows.append(row)
            if out:
                out.write(json.dumps(_finite(row)) + "\n")
        report[hand] = summarize(rows)
        s = report[hand]
        print(f"{hand}: {s['grasps']} grasps ({s['q1']['positives']} with Q1 >= 0.5), "
              f"{s['sim_passes']} pass >= {proto.pass_directions}/6 in MuJoCo")
        for label in ("q1", "valid"):
            t = s[label]
            print(f"  {label + ' >= 0.5' if label == 'q1' else label:<9} agreement {_fmt(t['agreement'])}"
                  f"  precision {_fmt(t['precision'])}  recall {_fmt(t['recall'])}  ({t['positives']} positives)")
        print(f"  failures by stage: {json.dumps(s['failure_stages'], sort_keys=True)}")
    if out:
        out.close()
    return report


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", nargs="?", help="a dataset folder written by synth")
    ap.add_argument("--cases", help="check the implementation on a JSONL of reference cases")
    ap.add_argument("--hands", help="comma-separated hands (default: all of the dataset)")
    ap.add_argument("--per-hand", type=int, default=100, help="grasps per hand (half Q1 >= 0.5)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sample")
    ap.add_argument("--out", help="write one JSON line per grasp here")
    ap.add_argument("--summary", help="write the per-hand summary as JSON here")
    ap.add_argument("--stress", action="store_true",
                    help="run the sample under each of the protocol's open settings too (armature 0, "
                         "the menagerie LEAP drive for every hand, friction 0.5) and print one row each")
    ap.add_argument("--kp", type=float, default=Protocol.kp, help="actuator stiffness, N m/rad")
    ap.add_argument("--damping", type=float, default=Protocol.joint_damping,
                    help="joint damping where the URDF gives none, N m s/rad")
    ap.add_argument("--max-displacement", type=float, default=Protocol.max_displacement_m,
                    help="a direction fails when the object moves more than this, m (DexGraspBench: "
                         "0.05; 0.02 judges the run by the thresholds of our Q1)")
    ap.add_argument("--max-pregrasp-penetration", type=float, default=Protocol.max_pregrasp_penetration_m,
                    help="reject a pregrasp that penetrates more than this, m (DexGraspBench: 0.01; "
                         "our Q1: 0.001)")
    ap.add_argument("--scenes", action="store_true",
                    help="re-execute a sample of scene grasps in their settled piles (issue #46): "
                         "--per-hand of class 2 and as many others, pregrasp -> grasp -> squeeze -> lift")
    ap.add_argument("--pile-cases", action="store_true",
                    help="check the pile execution on hand-made piles with known outcomes")
    a = ap.parse_args()
    proto = type("P", (Protocol,), dict(kp=a.kp, joint_damping=a.damping, max_displacement_m=a.max_displacement,
                                        max_pregrasp_penetration_m=a.max_pregrasp_penetration))
    if a.cases:
        sys.exit(1 if run_cases(a.cases, proto) else 0)
    if a.pile_cases:
        sys.exit(0 if run_pile_cases(proto) else 1)
    if not a.dataset:
        ap.error("give a DATASET or --cases FILE")
    hands = a.hands.split(",") if a.hands else None
    try:
        run = run_scenes if a.scenes else run_stress if a.stress else run_dataset
        report = run(a.dataset, hands, a.per_hand, a.seed, proto, a.out)
    except UrdfError as e:
        sys.exit(f"crosscheck_mujoco.py: {e}")
    if a.summary:
        with open(a.summary, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
