"""``oed diagnose``: a measured log to the object, the effects its model lacks, and the error
before and after."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from oed.cli.options import OUT_HELP, check_out, common, numbers, positive_float, wrote

DIAGNOSE_HELP = """\
Estimate the held object from a measured log, find what the model lacks, add it, and
report the error before and after.

Reads LOG.csv and LOG.yaml (the measured-log format: kinematics joints or pose).
The last --holdout fraction of the log is held out: it never chooses an effect or
fits a parameter, it only scores the models. On the rest:

  1. the rigid body is fitted (weighted least squares over m, m c, I);
  2. every candidate effect is tested by blocked cross-validation: the fitting part
     is cut into contiguous blocks, and the model with and without the effect,
     fitted to the other blocks, predicts each block; an effect counts when its
     held-out improvement is significant (one-sided t-test, p < 0.01 / candidates);
  3. the best effect that counts is added and everything is refitted jointly;
  4. effects added earlier are tested again without each; one that no longer
     counts is taken out;
  5. repeat until no candidate counts. If the residual still fails the whiteness
     test, the report says something remains unexplained.
Before step 1, each kinematic signal's source (a − g: accelerometer at several
cutoffs, differentiated position, or neglected; ω: gyro or pose; ω̇: logged or
differentiated) is chosen by the same blocked cross-validation, starting from the
gravity-only rigid body + bias. The reported object is refitted on every usable
sample with the effects found.

A log of static poses (--static, or rows far apart in orientation) gives mass, COM
and bias, with leave-one-pose-out evidence for bias, misalignment and scale; it
needs at least 3 distinct orientations.

Candidate effects (what each stands for physically; parameters [units], sensor frame):
@EFFECTS@

Writes into DIR:
  report.json        effects found, before/after estimates, residual RMS in-sample
                     and on the hold-out, identifiable, unexplained (docs/outputs.md)
  report.md          the same for a person, with the evidence round by round
  residual.png       residual wrench over time, before and after
  spectrum.png       residual spectrum, before and after
  autocorrelation.png  residual autocorrelation, before and after
  franka_load.json   when mass and COM are identified and the flange is known (the robot
                     model of a joints log: the Panda's flange is panda_link8; or
                     --flange-transform): mass, F_x_Cload (COM in the flange frame, m) and
                     load_inertia (about the COM, flange axes, 9 numbers column-major; null
                     when the inertia is not identified), as libfranka's Robot::setLoad and
                     the SetLoad services of franka_ros and franka_ros2 take them
  object.urdf        when mass, COM and inertia are identified (a URDF <inertial> needs
                     all three): a <link> with the object's <inertial> in the sensor frame,
                     to attach with a fixed joint
  (report.json's robot_files says which were written, in which frame, or why not)

example:
  oed diagnose run1.csv --out out/run1
  oed diagnose run1.csv --out out/run1 --effects bias,delay --mass 1.2
  oed diagnose run1.csv --out out/plain --effects none
  oed diagnose mocap.csv --out out/mocap --flange-transform 0,0,0.1034,0,0,-0.785398
"""


def add_parser(commands) -> None:
    from oed.model.effects import EFFECTS, help_table

    diagnose = commands.add_parser("diagnose", parents=[common()],
                                   help="estimate the object from a measured log and find "
                                   "the effects the model lacks",
                                   description=DIAGNOSE_HELP.replace("@EFFECTS@", help_table()),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    diagnose.add_argument("log", metavar="LOG", help="measured log: LOG.csv with LOG.yaml beside it")
    diagnose.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    diagnose.add_argument("--force", action="store_true",
                          help="replace an existing --out folder whole, even one not written by oed")
    diagnose.add_argument("--holdout", type=holdout_fraction, default=0.2, metavar="F",
                          help="fraction of the duration at the end held out for scoring (default 0.2)")
    diagnose.add_argument("--effects", type=effect_list, default=tuple(EFFECTS), metavar="LIST",
                          help="candidate effects, comma separated (default: all of "
                          f"{','.join(EFFECTS)}); 'none' for the plain rigid-body estimate")
    diagnose.add_argument("--mass", type=positive_float, metavar="KG",
                          help="the object's mass when known (held fixed; makes a common gain identifiable)")
    diagnose.add_argument("--flange-transform", type=numbers(6), metavar="X,Y,Z,ROLL,PITCH,YAW",
                          help="the sensor frame in the robot's flange frame (m, rad about the fixed axes), "
                               "for franka_load.json (default: from the robot model a joints log names)")
    static = diagnose.add_mutually_exclusive_group()
    static.add_argument("--static", dest="static", action="store_true", default=None,
                        help="read the log as independent static poses (mass, COM, bias; "
                        "leave-one-pose-out evidence); default: told from the rows")
    static.add_argument("--motion", dest="static", action="store_false",
                        help="read the log as a motion even if its rows look like static holds")
    prior = diagnose.add_mutually_exclusive_group()
    prior.add_argument("--shape", metavar="SHAPE",
                       help="a shape prior, the spec's object.shape in flow syntax (sensor frame), e.g. "
                            "\"{kind: box, size: [0.32, 0.09, 0.04], position: [0.07, 0, 0], "
                            "rpy: [0, 0, 0]}\": "
                            "the estimate is kept to bodies whose mass lies inside it")
    prior.add_argument("--prior", metavar="RESULT.json",
                       help="a shape prior from a design's result.json (its object.shape)")
    diagnose.add_argument("--no-plots", action="store_true", help="write no figures")
    diagnose.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    diagnose.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import time

    from oed.identify.diagnose import DiagnoseOptions, diagnose
    from oed.identify.logs import read_log
    from oed.reports.diagnosis_report import write_diagnosis
    from oed.reports.robot_files import robot_files_for

    start = time.perf_counter()
    replacing = check_out(args, "diagnose")
    log = read_log(args.log)
    options = DiagnoseOptions(holdout=args.holdout, candidates=args.effects, mass=args.mass,
                              static=args.static, shape=shape_prior(args.shape, args.prior))

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - start:6.1f} s] {message}", file=sys.stderr)

    progress(f"read {log.source}: {len(log.t)} rows, kinematics {log.metadata.kinematics}")
    diagnosis = diagnose(log, options, progress=progress)
    progress("writing the report")
    payload = write_diagnosis(Path(args.out), diagnosis, plots=not args.no_plots,
                              log_name=Path(log.source).name,
                              robot_files=robot_files_for(log, args.flange_transform))
    found = ", ".join(e["name"] for e in payload["effects"]) or "none"
    before, after = payload["before"], payload["after"]
    print(f"effects found: {found}" + ("; something remains unexplained" if payload["unexplained"] else ""))
    print(f"mass {_mass(before)} → {_mass(after)}; residual RMS held out: force "
          f"{before['residual_rms_holdout']['force']:.3g} → {after['residual_rms_holdout']['force']:.3g} N, "
          f"torque {before['residual_rms_holdout']['torque']:.3g} → "
          f"{after['residual_rms_holdout']['torque']:.3g} N·m")
    for name, entry in payload.get("robot_files", {}).items():
        if not entry.get("written"):
            print(f"{name} not written: {entry['why']}")
    wrote(args, replacing)
    return 0


def _mass(estimate: dict) -> str:
    """An estimate's mass for the console: kg, or "not determined" where the data do not determine it."""
    if not estimate.get("determined", {}).get("mass", True):
        return "not determined"
    return f"{estimate['mass']:.4g} kg"


def shape_prior(text: str | None, result_path: str | None):
    """The shape prior of ``--shape`` (flow YAML) or ``--prior`` (a result.json's object.shape), or None.

    Parsed by the spec's own shape parser, so its errors name the key path.
    """
    import json

    import yaml

    from oed.errors import SpecError
    from oed.spec.parse import parse_shape

    if text is not None:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise SpecError("--shape", "shape", f"not YAML flow syntax: {error}") from None
        return parse_shape(data, "--shape")
    if result_path is not None:
        try:
            with open(result_path, encoding="utf-8") as f:
                result = json.load(f)
        except OSError as error:
            raise SpecError(result_path, "", f"cannot read the --prior file ({error.strerror or error}); "
                            "expected the result.json of an oed design") from None
        except ValueError as error:  # json.JSONDecodeError, or bytes that are not UTF-8
            raise SpecError(result_path, "", f"not JSON ({error}); expected the result.json of an oed "
                            "design") from None
        if not isinstance(result, dict):
            raise SpecError(result_path, "", f"expected a JSON object (an oed design's result.json), got a "
                            f"{type(result).__name__}")
        if "effects" in result and "after" in result:
            raise SpecError(result_path, "", "this is an oed diagnose report.json; diagnose --prior takes "
                            "an oed design's result.json (its object.shape); a diagnosis feeds the next "
                            "design with oed design --prior")
        for holder in (result, result.get("spec") or {}):
            shape = (holder.get("object") or {}).get("shape")
            if shape is not None:
                return parse_shape(shape, result_path, "object.shape")
        raise SpecError(result_path, "object.shape", "missing: the design's result.json names no object "
                        "shape; give the solid with --shape")
    return None


def holdout_fraction(text: str) -> float:
    from oed.identify.diagnose import MAX_HOLDOUT

    expected = f"expected a fraction in (0, {MAX_HOLDOUT:g}) (the part held out), got {text!r}"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected) from None
    if not 0.0 < value < MAX_HOLDOUT:
        raise argparse.ArgumentTypeError(expected)
    return value


def effect_list(text: str) -> tuple[str, ...]:
    from oed.model.effects import parse_effect_names

    try:
        return parse_effect_names(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
