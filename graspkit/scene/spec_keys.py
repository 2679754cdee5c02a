"""Every key a grasp spec may hold, by section, with one line of what it means: the spec's parser
accepts exactly these keys (an unknown one is an error naming the valid ones), and the
documentation's spec reference is generated from this table, so the two cannot drift."""

from __future__ import annotations

__all__ = ["SPEC_KEYS"]

#: section ("" for the top level) -> key -> (example value as TOML, what it means)
SPEC_KEYS: dict[str, dict[str, tuple[str, str]]] = {
    "": {
        "mjcf": ('"hand.xml"', "the MJCF scene, relative to the spec (required)"),
        "object": ('"object"', "the grasped body: a free joint, or a virtual chain of slide and hinge joints (required)"),
        "planar": ("false", "an XY-plane problem: u and w are (x, y, alpha)"),
        "hand_joints": ('["j1", "j2"]', "the hand's joints, in q order (default: every joint not on the object)"),
        "leave_out": ('["tendon_limit:T1"]', "what MuJoCo applies to the hand that the model may leave out "
                                             "(default: none; see Bring your own hand)"),
    },
    "reference": {
        "source": ('"settle"', '"qpos0" | "keyframe" | "settle": where the reference grasp comes from'),
        "keyframe": ('"open"', "the keyframe, or where settling starts"),
        "ctrl": ("{ left_servo = 0.02 }", "settle: actuator controls by name"),
        "duration": ("5.0", "settle: the longest simulated time [s]"),
        "velocity_tolerance": ("1e-5", "settle: at rest below this max |qvel|"),
        "budget": ("120", "settle: the wall-clock seconds it may take"),
    },
    "contacts": {
        "model": ('"hard_finger"', "hard_finger | soft_finger | complete (spatial), planar_hard_finger | "
                                   "planar_soft_finger (planar)"),
        "models": ('{ fingertip = "soft_finger" }', "a contact model per hand body or geom"),
        "frames": ('"contact"', '"contact" (normal into the object) | "world": the frame fc is written in'),
        "margin": ("1e-4", "detection margin [m]: touching geoms count (at most 0.05 x the model extent)"),
        "order": ('["left", "right"]', "fc order by hand body or geom (default: MuJoCo's)"),
        "friction": ("1.0", "sliding, or [sliding, torsional [m]]: the friction cones (default: the MJCF's, the "
                            "larger of the pair)"),
    },
    "preload": {
        "source": ('"measured"', '"measured" (mj_contactForce) | "given" | "zero": fc at the reference, by the hand '
                                 "on the object"),
        "values": ("[[1, 0, 0], [1, 0, 0]]", "given: one list per contact, in its frame"),
    },
    "stiffness": {
        "kc": ("1000.0", "contact stiffness (default: MuJoCo's normal stiffness of each contact, K / ((1 - d) A) "
                         "for solref = (-K, -B), impedance d, A = efc_diagA)"),
        "kc_torsion": ("0.01", "moment components when kc comes from solref (noted when unused)"),
        "kq": ("10.0", 'joint stiffness (default: position-actuator kp plus joint stiffness; "mujoco": -d tau/dq of '
                       "every force MuJoCo applies to the hand)"),
        "ks": ("100.0", "K_sigma, the synergy stiffness (default: the kp of MJCF-coupled synergy joints)"),
        "kt": ("100.0", "adaptive synergy: the tendon series stiffness (default: tendon actuators' kp)"),
        "ke": ("0.1", "adaptive synergy: the return springs (default: joint stiffness)"),
    },
    "actuation": {
        "parts": ('["compliant_joints", "hard_synergy", "compliant_synergy"]',
                  "the actuation chain (default: what the MJCF defines, actuated fixed tendons or joint equality "
                  "couplings, else the soft synergy)"),
    },
    "synergy": {
        "S": ("[[1.0], [1.0]]", "the synergy matrix (#q, #sigma), rows in hand_joints order (default identity)"),
        "function": ('"synergy.py:S"', "S(dsigma), a Python function: a configuration-dependent synergy (code runs "
                                       "only from the spec's folder unless --allow-code)"),
    },
    "tendon": {
        "R": ("[[0.01, 0.01]]", "adaptive synergy: the tendon matrix (#tendons, #q) (default: the MJCF's tendons)"),
    },
    "inputs": {
        "wrench": ('"w"', '"w" | "u": the first input (footnote 5)'),
        "actuation": ('"reference"', '"reference" (dsigma_r, dq_r, dsigma) | "force" (deta, dtau): the second input'),
        "dw": ("[0.0, 0.0, 1.0]", "an external wrench variation for the response"),
        "du": ("[0.0, 0.0, 0.1]", "an object displacement for the response (wrench = \"u\")"),
        "dsigma_r": ("[1.0, 0.0]", "a synergy reference variation for the response"),
        "deta": ("[1.0]", "a synergy force variation for the response (actuation = \"force\")"),
        "dq_r": ("[0.1, 0.0]", "a joint reference variation (compliant joints alone)"),
        "dtau": ("[0.1, 0.0]", "a joint torque variation (compliant joints alone, actuation = \"force\")"),
        "dsigma": ("[1.0]", "a synergy variation (a chain ending on a hard synergy)"),
    },
    "conventions": {
        "jacobian": ('"material"', '"material" | "coincident": the hand Jacobian at material contact points or at '
                                   "the coincident points"),
        "wrench": ('"world"', '"world" | "object": the frame w and u are written in'),
        "contact": ('"material"', '"material" | "rolling": the paper\'s material points, or MuJoCo\'s contacts '
                                  "(validate --mode contacts)"),
    },
    "extraction": {
        "method": ('"analytic"', '"analytic" | "differences" (rolling contacts: differences only)'),
        "step": ("1e-3", "the central-difference step, in [1e-6, 0.05]"),
        "error_estimate": ("true", "step halving and Richardson extrapolation of the differences"),
    },
}
