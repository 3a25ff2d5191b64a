"""``uavloc localize`` (one flight) and ``uavloc evaluate`` (every flight under a folder) with a PiLoT ONNX model."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import numpy as np

from uavloc.localization.flight import FlightConfig


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", required=True, help="PiLoT feature extractor exported with `python -m export`")
    p.add_argument(
        "--map", default=None, help="GeoMap folder or dsm.tif,ortho.tif (default: the sequence's map)"
    )
    p.add_argument(
        "--width", type=int, default=None, help="working image width in px (default: the camera's)"
    )
    p.add_argument(
        "--init-noise-m", type=float, default=5.0, help="1-sigma noise of the initial position prior"
    )
    p.add_argument(
        "--init-noise-deg", type=float, default=2.0, help="1-sigma noise of the initial attitude prior"
    )
    p.add_argument("--max-cost", type=float, default=None, help="accept a frame up to this final cost")
    p.add_argument(
        "--lag", type=int, default=2, help="frames between the pose a reference is rendered at and its query"
    )
    p.add_argument(
        "--reference-every", type=int, default=FlightConfig.reference_every,
        help="a reference render serves up to this many frames (1 = render every frame)",
    )  # fmt: skip
    p.add_argument(
        "--render-device",
        type=int,
        default=None,
        help="EGL device index for the renderer (a GPU; default: any)",
    )
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None, help="onnxruntime intra-op threads")
    p.add_argument("--no-plots", action="store_true")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("localize", help="track a flight against a map and geolocate its targets")
    _common(p)
    p.add_argument("--sequence", required=True, help="sequence folder (poses.txt, images/, manifest.json)")
    p.add_argument(
        "--targets", default=None, help="'name target_id u v' lines (default: the sequence's targets.txt)"
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--overlay", default=None, help="also write an AR overlay video here (.mp4 or .avi)")
    p.set_defaults(func=_localize)

    p = sub.add_parser("evaluate", help="localise every sequence under a folder and print the table")
    _common(p)
    p.add_argument("--root", required=True, help="folder holding sequences (e.g. a SynthCity-like preset)")
    p.add_argument("--out", required=True, help="output folder: one subfolder per sequence + summary")
    p.add_argument("--match", default=None, help="only sequences whose name contains this")
    p.set_defaults(func=_evaluate)

    p = sub.add_parser(
        "calibrate-cost",
        help="choose a PiLoT model's acceptance threshold (max_cost) from evaluated held-out flights",
    )
    p.add_argument("--model", required=True, help="PiLoT feature extractor the flights were run with")
    p.add_argument(
        "--runs", nargs="+", required=True, help="`uavloc evaluate --out` folders of held-out flights"
    )
    rule = p.add_mutually_exclusive_group()
    rule.add_argument(
        "--false-accept", type=float, default=None,
        help="share of the wrong frames that may be accepted (instead of --precision)",
    )  # fmt: skip
    rule.add_argument(
        "--precision", type=float, default=None,
        help="share of the accepted frames that must be right (the default rule, 0.95)",
    )  # fmt: skip
    p.add_argument("--good-m", type=float, default=5.0, help="a frame is right within this translation error")
    p.add_argument("--good-deg", type=float, default=5.0, help="... and this rotation error")
    p.add_argument(
        "--min-agreement", default="auto",
        help="the agreement rule (a higher cost for answers this many kept hypotheses reach): auto "
        "(the precision rule picks 2-4, or none), a number, or off; --false-accept uses off",
    )  # fmt: skip
    p.add_argument("--out", default=None, help="write the model with this max_cost here (may be --model)")
    p.set_defaults(func=_calibrate_cost)


def _settings(args: argparse.Namespace) -> dict:
    localizer = {} if args.max_cost is None else {"max_cost": args.max_cost}
    return dict(
        map_path=args.map,
        width=args.width,
        init_noise_m=args.init_noise_m,
        init_noise_deg=args.init_noise_deg,
        seed=args.seed,
        max_frames=args.max_frames,
        localizer=localizer,
        flight=FlightConfig(lag=args.lag, reference_every=args.reference_every),
        plots=not args.no_plots,
        render_device=args.render_device,
    )


def _localize(args: argparse.Namespace) -> int:
    from uavloc.localization.extractor import FeatureExtractor
    from uavloc.localization.pipeline import localize_sequence
    from uavloc.localization.report import flight_table

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    settings = _settings(args)  # checked before the model loads
    extractor = FeatureExtractor(args.model, intra_op_threads=args.threads)
    result = localize_sequence(
        extractor, args.sequence, targets=args.targets, out=args.out, overlay=args.overlay, **settings
    )
    print(flight_table([result]))
    print(f"wrote {result.out}" + (f" and {args.overlay}" if args.overlay else ""))
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from uavloc.localization.report import evaluate_folder

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    table = evaluate_folder(
        args.model, Path(args.root), Path(args.out), match=args.match, threads=args.threads, **_settings(args)
    )
    print(table)
    return 0


def _calibrate_cost(args: argparse.Namespace) -> int:
    from uavloc.errors import InputError
    from uavloc.localization.cost_calibration import (
        Acceptance,
        agreement_table,
        calibrate_acceptance,
        false_accept_threshold,
        read_flight_costs,
        threshold_table,
        write_max_cost,
    )
    from uavloc.localization.localizer import LocalizerConfig
    from uavloc.model import read_metadata

    current = LocalizerConfig.from_model(read_metadata(args.model).preprocessing).max_cost
    samples = read_flight_costs(args.runs, args.good_m, args.good_deg)
    choice = str(args.min_agreement)
    if choice == "auto":
        agreements: tuple[int, ...] = (2, 3, 4)
    elif choice == "off":
        agreements = ()
    elif choice.isdigit() and int(choice) >= 2:
        agreements = (int(choice),)
    else:
        raise InputError(f"--min-agreement {choice!r}: pass auto, off or a whole number >= 2")
    if args.false_accept is not None:
        rule = {"false_accept": args.false_accept}
        found = Acceptance(
            false_accept_threshold(samples.cost, samples.good, args.false_accept), 0.0, 2, 0, 0
        )
    else:
        rule = {"precision": 0.95 if args.precision is None else args.precision}
        found = calibrate_acceptance(samples, rule["precision"], agreements)
    chosen = found.max_cost
    grid = sorted({round(float(q), 3) for q in np.quantile(samples.cost, np.linspace(0.1, 1.0, 10))}
                  | {round(current, 3), round(chosen, 3)})  # fmt: skip
    print(threshold_table(samples, grid))
    if samples.agreement is not None:
        print(agreement_table(samples))
    agreement = (
        f"; with {found.min_agreement}+ agreeing hypotheses up to {found.agreed_max_cost:.4f} "
        f"({found.right_accepted} right of {found.accepted} accepted)"
        if found.agreed_max_cost > found.max_cost
        else "; no agreement rule"
        + ("" if samples.agreement is not None else " (the runs record no agreement)")
    )
    print(
        f"{len(samples.cost)} solved frames of {samples.sequences} flights, {samples.good.mean():.1%} right "
        f"(within {args.good_m:g} m / {args.good_deg:g} deg); for {rule}: max_cost {chosen:.4f}{agreement} "
        f"(the model's now: max_cost {current:g})"
    )
    if args.out:
        info = {**rule, "good_m": args.good_m, "good_deg": args.good_deg,
                "frames": int(len(samples.cost)), "flights": samples.sequences,
                "runs": [str(r) for r in args.runs]}  # fmt: skip
        print(
            f"wrote {write_max_cost(args.model, args.out, chosen, info, found.agreed_max_cost, found.min_agreement)}"
        )
    return 0
