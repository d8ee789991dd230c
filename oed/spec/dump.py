"""A spec back to the YAML mapping it could have been read from (written into result.json)."""

from __future__ import annotations

from oed.spec.shapes import Shape
from oed.spec.types import Spec


def spec_to_dict(spec: Spec) -> dict:
    """The spec as the YAML mapping it could have been read from: ``parse_spec(spec_to_dict(s))``
    gives ``s`` back (every value explicit, so a run is reproducible from its own result.json)."""
    ex = spec.excitation
    if ex.kind == "segments":
        excitation = {"kind": ex.kind, "segments": ex.segments, "omega_max": ex.omega_max,
                      "rest_to_rest": ex.rest_to_rest, "initial_orientation": list(ex.initial_orientation)}
    else:
        count = {"harmonics": ex.harmonics} if ex.kind == "fourier" else {"control_points": ex.control_points}
        excitation = {"kind": ex.kind, **count, "center": ex.center, "center_range": ex.center_range}
    limits = spec.limits
    data = {
        "name": spec.name, "phase": spec.phase.value, "criterion": spec.criterion.value,
        "duration": spec.duration, "excitation": excitation,
        "object": {"mass": spec.object.mass, "com": list(spec.object.com),
                   "inertia": [list(row) for row in spec.object.inertia],
                   **({"size": spec.object.size} if spec.object.size is not None else {}),
                   **({"shape": _shape_dict(spec.object.shape)} if spec.object.shape is not None else {})},
        "limits": {"margin": limits.margin, "position": limits.position, "velocity": limits.velocity,
                   "acceleration": limits.acceleration, "jerk": limits.jerk, "torque": limits.torque,
                   **({} if spec.robot is None else
                      {"torque_rate": limits.torque_rate if limits.torque_rate is not None else False}),
                   **({"table_height": limits.table_height} if limits.table_height is not None else {}),
                   "grid": limits.grid, "refinements": limits.refinements},
        "noise": {"force": spec.noise.force, "torque": spec.noise.torque},
        "quadrature": {"rule": spec.quadrature.rule.value, "nodes": spec.quadrature.nodes,
                       "order": spec.quadrature.order},
        "solver": {"max_iter": spec.solver.max_iter, "tol": spec.solver.tol, "hessian": spec.solver.hessian,
                   "max_cpu_time": spec.solver.max_cpu_time, "barrier": spec.solver.barrier,
                   "mu_init": spec.solver.mu_init},
        "multistart": {"starts": spec.multistart.starts, "seed": spec.multistart.seed},
        "output_rate": spec.output_rate, "retime": spec.retime.value, "gravity": list(spec.gravity),
        "nuisance": list(spec.nuisance),
    }
    if spec.robot is not None:
        data["robot"] = {"model": spec.robot.model, "sensor_frame": spec.robot.sensor_frame,
                         "locked_joints": list(spec.robot.locked_joints),
                         **({"home": list(spec.robot.home)} if spec.robot.home is not None else {}),
                         **({"approach_from": list(spec.robot.approach_from)}
                            if spec.robot.approach_from is not None else {})}
    if spec.parameter_scales is not None:
        data["parameter_scales"] = list(spec.parameter_scales)
    if spec.robot is not None:
        data["collision"] = {"check": spec.collision.check, "constrain": spec.collision.constrain,
                             "margin": spec.collision.margin, "capsules": spec.collision.capsules,
                             "obstacles": [_shape_dict(o) for o in spec.collision.obstacles]}
    return data


def _shape_dict(shape: Shape) -> dict:
    """A shape as the spec spells it (a plane by its height)."""
    if shape.kind == "plane":
        return {"kind": "plane", "height": shape.height}
    return {"kind": shape.kind, "size": list(shape.size), "position": list(shape.position),
            "rpy": list(shape.rpy)}
