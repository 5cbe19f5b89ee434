"""The ``drake-occl`` command line.

Exit status: 0 on success, 2 on bad input (one line on stderr naming the file
and the field, no traceback).
"""

import argparse
import json
import sys

from drake_occl.errors import InputError


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _parser():
    parser = argparse.ArgumentParser(
        prog="drake-occl",
        description="Occlusion-aware camera placement and occlusion detection for robot cells.")
    commands = parser.add_subparsers(dest="command", required=True)
    detect = commands.add_parser(
        "detect", help="coverage of a camera layout on every pose of every scenario")
    detect.add_argument("scenario", help="scenario file (YAML)")
    detect.add_argument("--layout", required=True, help="layout file (YAML)")
    detect.add_argument("--voxel-size", type=_positive_float,
                        help="voxel edge [m], overrides the scenario's workspace.voxel_size")
    detect.add_argument("--json", action="store_true", help="print one JSON object")
    detect.add_argument("--map", metavar="PNG",
                        help="also save top-down maps of the worst pose of each scenario")
    detect.set_defaults(run=_detect)
    return parser


def _detect(args):
    from drake_occl.evaluation import LayoutEvaluator
    from drake_occl.layout import load_layout
    from drake_occl.reports import detection_json, detection_table
    from drake_occl.scenario import load_scenario

    scenario = load_scenario(args.scenario, voxel_size=args.voxel_size)
    layout = load_layout(args.layout)
    evaluator = LayoutEvaluator(scenario, len(layout.cameras))
    results = evaluator.evaluate_layout(layout, keep_labels=bool(args.map))
    if args.map:
        from drake_occl.coverage_map import save_coverage_maps
        panels = [(f"{r.name}: {r.worst_pose.pose}, {r.worst_pose.stats.uncovered_pct:.2f} % "
                   "uncovered", r.worst_pose.labels) for r in results]
        save_coverage_maps(args.map, evaluator.grid, panels, layout.cameras,
                           scenario.critical_regions)
    if args.json:
        print(json.dumps(detection_json(evaluator.grid, results)))
    else:
        print(detection_table(evaluator.grid, results))
    return 0


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as error:
        print(f"drake-occl {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
