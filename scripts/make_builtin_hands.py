#!/usr/bin/env python3
"""Write the URDFs of the built-in hands (hands/dlr_hit2/dlr_hit2.urdf, hands/leap/leap.urdf).

The numbers are the published kinematics collected in ../shared/reference/hands.md (sources
cited there); the collision primitives are ours, sized to the links. Run from the repository
root: `python3 scripts/make_builtin_hands.py`. The generated files are committed; this script
documents where each number comes from and lets a reviewer regenerate them.
"""
import math
import os

PI = math.pi


def f(x):
    return f"{x:.10g}"


def origin(xyz, rpy=(0, 0, 0)):
    return f'<origin xyz="{" ".join(f(v) for v in xyz)}" rpy="{" ".join(f(v) for v in rpy)}"/>'


def inertial(mass, com=(0, 0, 0), diag=None):
    # diagonal inertia of a solid box-ish link when none is given (kg m^2)
    if diag is None:
        diag = (mass * 1e-4,) * 3
    return (f'    <inertial>{origin(com)}<mass value="{f(mass)}"/>'
            f'<inertia ixx="{f(diag[0])}" ixy="0" ixz="0" iyy="{f(diag[1])}" iyz="0" izz="{f(diag[2])}"/></inertial>\n')


def capsule(xyz, rpy, radius, length):
    return f'    <collision>{origin(xyz, rpy)}<geometry><capsule radius="{f(radius)}" length="{f(length)}"/></geometry></collision>\n'


def box(xyz, size, rpy=(0, 0, 0)):
    return f'    <collision>{origin(xyz, rpy)}<geometry><box size="{" ".join(f(v) for v in size)}"/></geometry></collision>\n'


def link(name, body):
    return f'  <link name="{name}">\n{body}  </link>\n'


def joint(name, kind, parent, child, xyz, rpy, axis=(0, 0, 1), lim=None, mimic=None):
    s = f'  <joint name="{name}" type="{kind}">\n    {origin(xyz, rpy)}\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    if kind != "fixed":
        s += f'    <axis xyz="{" ".join(f(v) for v in axis)}"/>\n'
        lo, hi, effort = lim
        s += f'    <limit lower="{f(lo)}" upper="{f(hi)}" effort="{f(effort)}" velocity="3.14"/>\n'
    if mimic:
        s += f'    <mimic joint="{mimic}" multiplier="1" offset="0"/>\n'
    return s + '  </joint>\n'


def cyl_inertia(m, r, l):
    # solid cylinder along x
    return (0.5 * m * r * r, m * (3 * r * r + l * l) / 12, m * (3 * r * r + l * l) / 12)


def dlr_hit2():
    """DLR/HIT Hand II, right hand. hands.md §1: DH sheet and HR URDF chain (§1.2), finger bases
    from the 2010 sheet with HR's thumb rpy (§1.3, §5a), HIT masses (§1.4), limits J0 ±15°,
    J1 0–85°, J2 0–65°, J3 = J2 (mimic, §5a). Fingertip reference = DH tip (0, 0.025, 0)."""
    bases = {
        "thumb": ((0.062569057, 0.044544548, 0.080044647), (0.225810, -1.083656, 0.411355)),
        "index": ((-0.002529881, 0.036800135, 0.108743545), (3.054326, -PI / 2, 0)),
        "middle": ((-0.0037, 0.01, 0.119043545), (PI, -PI / 2, 0)),
        "ring": ((-0.002529881, -0.016800135, 0.114043545), (-3.054326, -PI / 2, 0)),
        "little": ((0.000971571, -0.043396306, 0.095043545), (-2.967060, -PI / 2, 0)),
    }
    out = ['<?xml version="1.0"?>\n<!-- DLR/HIT Hand II (right), authored from published numbers; see scripts/make_builtin_hands.py -->\n<robot name="dlr_hit2">\n']
    # palm: HR palm frame; body box x -34..36 mm (dorsal..palmar), y -62..65, z -2..105; thumb bulge
    out.append(link("palm",
                    f'    <inertial>{origin((0.0112, 0, 0.0566))}<mass value="1.1485"/>'
                    '<inertia ixx="2.2458e-3" ixy="-2.7421e-4" ixz="0" iyy="2.2203e-3" iyz="0" izz="1.9003e-3"/></inertial>\n'
                    + box((0.001, 0.0015, 0.0515), (0.070, 0.127, 0.107))
                    + box((0.055, 0.035, 0.060), (0.040, 0.050, 0.070))))
    for name, (xyz, rpy) in bases.items():
        out.append(link(f"{name}_base", inertial(0.0176, (0.02749, 0, 0))))
        out.append(link(f"{name}_proximal", inertial(0.044370598, (0.03016, -0.00101, 0.00051), cyl_inertia(0.044370598, 0.011, 0.055))
                        + capsule((0.0275, 0, 0), (0, PI / 2, 0), 0.0115, 0.055)))
        out.append(link(f"{name}_medial", inertial(0.027110192, (0.00573, -0.00162, -0.00116), cyl_inertia(0.027110192, 0.0105, 0.025))
                        + capsule((0.0125, 0, 0), (0, PI / 2, 0), 0.0105, 0.025)))
        # distal runs along +y; rounded end 27 mm past the DIP axis (hands.md §5a)
        out.append(link(f"{name}_distal", inertial(0.018179709, (-0.00083, 0.0061, 0.00177), cyl_inertia(0.018179709, 0.0105, 0.027))
                        + capsule((0, 0.00825, 0), (-PI / 2, 0, 0), 0.0105, 0.0165)))
        out.append(joint(f"{name}_abd", "revolute", "palm", f"{name}_base", xyz, rpy, lim=(-0.261799, 0.261799, 15)))
        out.append(joint(f"{name}_mcp", "revolute", f"{name}_base", f"{name}_proximal", (0, 0, 0), (PI / 2, 0, 0), lim=(0, 1.48353, 1.15)))
        out.append(joint(f"{name}_pip", "revolute", f"{name}_proximal", f"{name}_medial", (0.055, 0, 0), (0, 0, 0), lim=(0, 1.13446, 0.6)))
        out.append(joint(f"{name}_dip", "revolute", f"{name}_medial", f"{name}_distal", (0.025, 0, 0), (0, 0, -PI / 2), lim=(0, 1.13446, 0.35), mimic=f"{name}_pip"))
    out.append("</robot>\n")
    return "".join(out)


def leap():
    """LEAP hand (right). hands.md §2: joint origins from the official Onshape URDF (LEAP_Hand_Sim,
    MIT), root frame = dex-urdf's `base` (fixed joint to palm_lower at (0, 0.038, 0.098),
    rpy (0, -pi/2, 0)). Collision boxes follow dex-urdf's primitive model (MIT, A. Agarwal /
    DexSuite); the soft fingertip pads are our capsules fitted to white_tip*.obj bounding boxes."""
    J = [  # name, parent, child, xyz, rpy, lower, upper
        ("1", "palm_lower", "mcp_joint", (-0.0070952497, 0.0230577561, -0.0187224036), (PI / 2, PI / 2, 0), -0.314, 2.23),
        ("0", "mcp_joint", "pip", (-0.0122, 0.0381, 0.0145), (-PI / 2, 0, PI / 2), -1.047, 1.047),
        ("2", "pip", "dip", (0.015, 0.0143, -0.013), (PI / 2, -PI / 2, 0), -0.506, 1.885),
        ("3", "dip", "fingertip", (0, -0.0361, 0.0002), (0, 0, 0), -0.366, 2.042),
        ("5", "palm_lower", "mcp_joint_2", (-0.0070952497, -0.0223922439, -0.0187224036), (PI / 2, PI / 2, 0), -0.314, 2.23),
        ("4", "mcp_joint_2", "pip_2", (-0.0122, 0.0381, 0.0145), (-PI / 2, 0, PI / 2), -1.047, 1.047),
        ("6", "pip_2", "dip_2", (0.015, 0.0143, -0.013), (PI / 2, -PI / 2, 0), -0.506, 1.885),
        ("7", "dip_2", "fingertip_2", (0, -0.0361, 0.0002), (0, 0, 0), -0.366, 2.042),
        ("9", "palm_lower", "mcp_joint_3", (-0.0070952454, -0.0678422439, -0.0187224077), (PI / 2, PI / 2, 0), -0.314, 2.23),
        ("8", "mcp_joint_3", "pip_3", (-0.0122, 0.0381, 0.0145), (-PI / 2, 0, PI / 2), -1.047, 1.047),
        ("10", "pip_3", "dip_3", (0.015, 0.0143, -0.013), (PI / 2, -PI / 2, 0), -0.506, 1.885),
        ("11", "dip_3", "fingertip_3", (0, -0.0361, 0.0002), (0, 0, 0), -0.366, 2.042),
        ("12", "palm_lower", "pip_4", (-0.0693952497, -0.0012422439, -0.0216224036), (0, PI / 2, 0), -0.349, 2.094),
        ("13", "pip_4", "thumb_pip", (0, 0.0143, -0.013), (PI / 2, -PI / 2, 0), -0.47, 2.443),
        ("14", "thumb_pip", "thumb_dip", (0, 0.0145, -0.017), (-PI / 2, 0, 0), -1.20, 1.90),
        ("15", "thumb_dip", "thumb_fingertip", (0, 0.0466, 0.0002), (0, 0, PI), -1.34, 1.88),
    ]
    mass = {"palm_lower": 0.237, "mcp_joint": 0.044, "pip": 0.032, "dip": 0.037, "fingertip": 0.016,
            "pip_4": 0.032, "thumb_pip": 0.003, "thumb_dip": 0.038, "thumb_fingertip": 0.049}
    finger_geo = {
        "mcp_joint": [((-0.027, 0.042, 0.015), (0.028, 0.04, 0.02)), ((0, 0.018, 0.0147), (0.02, 0.006, 0.034)),
                      ((-0.0262, 0.02, 0.0146), (0.034, 0.006, 0.02)), ((-0.0295, 0.035, 0.029), (0.02, 0.024, 0.008))],
        "pip": [((0.0075, -0.0002, -0.011), (0.034, 0.026, 0.022))],
        "dip": [((0.0075, -0.035, 0.015), (0.034, 0.022, 0.026)), ((0, -0.016, 0.015), (0.02, 0.004, 0.034)),
                ((0, -0.02, 0.015), (0.016, 0.006, 0.026))],
        "fingertip": [((0, -0.017, 0.015), (0.02, 0.006, 0.03))],
    }
    out = ['<?xml version="1.0"?>\n<!-- LEAP hand (right), authored from published numbers; see scripts/make_builtin_hands.py -->\n<robot name="leap">\n']
    out.append(link("wrist", inertial(0.001)))
    palm = "".join(box(x, s, r) for x, s, r in [
        ((-0.009, 0.008, -0.011), (0.022, 0.026, 0.034), (0, 0, 0)),
        ((-0.009, -0.037, -0.011), (0.022, 0.026, 0.034), (0, 0, 0)),
        ((-0.009, -0.082, -0.011), (0.022, 0.026, 0.034), (0, 0, 0)),
        ((-0.066, -0.078, -0.0115), (0.058, 0.02, 0.046), (0, 0, -0.2967)),
        ((-0.03, -0.035, -0.003), (0.02, 0.12, 0.03), (0, 0, 0)),
        ((-0.032, -0.035, -0.024), (0.01, 0.12, 0.02), (0, 0.785, 0)),
        ((-0.048, -0.033, -0.0115), (0.024, 0.116, 0.046), (0, 0, 0)),
        ((-0.078, -0.053, -0.0115), (0.044, 0.052, 0.046), (0, 0, 0)),
        ((-0.098, -0.009, -0.006), (0.004, 0.036, 0.034), (0, 0, 0)),
        ((-0.078, -0.003, 0.01), (0.044, 0.056, 0.004), (0, 0, 0)),
    ])
    out.append(link("palm_lower", inertial(mass["palm_lower"]) + palm))
    for suffix in ["", "_2", "_3"]:
        for base, boxes in finger_geo.items():
            body = inertial(mass[base]) + "".join(box(x, s) for x, s in boxes)
            if base == "fingertip":
                # soft pad (white_tip.obj: x -0.011..0.010, y -0.0501..-0.0195, z 0.002..0.027)
                body += capsule((-0.0008, -0.0348, 0.0145), (-PI / 2, 0, 0), 0.011, 0.0086)
            out.append(link(base + suffix, body))
    out.append(link("pip_4", inertial(mass["pip_4"]) + box((0.0075, -0.0002, -0.011), (0.034, 0.026, 0.022))))
    out.append(link("thumb_pip", inertial(mass["thumb_pip"]) + box((0, 0, -0.0015), (0.018, 0.033, 0.004))
                    + box((0, -0.015, -0.013), (0.014, 0.004, 0.02)) + box((0, 0.015, -0.013), (0.014, 0.004, 0.02))))
    out.append(link("thumb_dip", inertial(mass["thumb_dip"]) + box((0, 0.0105, -0.014), (0.02, 0.04, 0.024))
                    + box((0, 0.031, -0.015), (0.02, 0.004, 0.032)) + box((-0.0135, 0.0175, -0.011656), (0.01, 0.024, 0.018))))
    # thumb pad (white_tip_thumb.obj: y -0.0621..-0.0315, z -0.0267..-0.0023)
    out.append(link("thumb_fingertip", inertial(mass["thumb_fingertip"]) + box((0, -0.0085, -0.015), (0.02, 0.036, 0.024))
                    + box((0, -0.029, -0.014), (0.02, 0.004, 0.03)) + box((0.015, -0.0175, -0.0115), (0.008, 0.024, 0.018))
                    + capsule((-0.0008, -0.0458, -0.0145), (-PI / 2, 0, 0), 0.011, 0.0106)))
    out.append(joint("palm_mount", "fixed", "wrist", "palm_lower", (0, 0.038, 0.098), (0, -PI / 2, 0)))
    for name, parent, child, xyz, rpy, lo, hi in J:
        out.append(joint(name, "revolute", parent, child, xyz, rpy, axis=(0, 0, -1), lim=(lo, hi, 0.95)))
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    os.makedirs("hands/dlr_hit2", exist_ok=True)
    os.makedirs("hands/leap", exist_ok=True)
    with open("hands/dlr_hit2/dlr_hit2.urdf", "w") as fh:
        fh.write(dlr_hit2())
    with open("hands/leap/leap.urdf", "w") as fh:
        fh.write(leap())
    print("wrote hands/dlr_hit2/dlr_hit2.urdf and hands/leap/leap.urdf")
