# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The `yaw-predictor` command line: thin layer over the library.

Exit status: 0 success, 2 bad input (one line on stderr naming the problem), 1 other
failures.
"""

import argparse
import math
from pathlib import Path
import sys

from .physics.errors import InputError

EXIT_BAD_INPUT = 2


def _fmt_alt(h):
    return 'none' if h is None else f'{h / 1000.0:.1f} km'


def cmd_predict(args):
    from .case import default_case_path, load_case
    from .predict import predict, write_csv

    case_path = Path(args.case) if args.case else default_case_path()
    case = load_case(case_path)
    out = Path(args.output)
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    cols, summary = predict(case, method=args.method)
    write_csv(out, cols)
    if args.plot:
        from .plots import plot_prediction
        plot_prediction(cols, summary, args.plot,
                        title=f'{case.name}: {case.vehicle.name}, {args.method}')
    if not args.quiet:
        print(f'yaw-predictor predict: {case.name} ({case.vehicle.name}), '
              f'atmosphere {case.atmosphere.name}, method {args.method}')
        print(f'{"alt km":>8} {"t s":>7} {"Mach":>5} {"lower deg":>10} {"upper deg":>10} '
              f'{"nut Hz":>7} {"prec Hz":>8} {"delta_max":>9}  regime')
        n = len(cols['s_m'])
        for i in list(range(0, n, max(1, n // 12))) + [n - 1]:
            print(f'{cols["altitude_m"][i] / 1000:8.2f} {cols["time_s"][i]:7.2f} '
                  f'{cols["mach"][i]:5.2f} {math.degrees(cols["yaw_lower_rad"][i]):10.4f} '
                  f'{math.degrees(cols["yaw_upper_rad"][i]):10.4f} '
                  f'{cols["nutation_rate_rad_s"][i] / (2 * math.pi):7.3f} '
                  f'{cols["precession_rate_rad_s"][i] / (2 * math.pi):8.3f} '
                  f'{cols["wkb_delta_max"][i]:9.2e}  {cols["regime"][i]}')
        print(f'critical altitude {_fmt_alt(summary["critical_altitude_m"])}; peak upper '
              f'bound {math.degrees(summary["peak_upper_rad"]):.3f} deg at '
              f'{_fmt_alt(summary["peak_upper_altitude_m"])}; path ends at '
              f'{summary["end_reason"]}; wkb_delta_max {summary["wkb_delta_max"]:.2e}'
              + (' (above 0.1: approximation not trusted at the end)'
                 if summary['wkb_delta_max'] > 0.1 else ''))
        print(f'wrote {len(cols["s_m"])} rows to {out}'
              + (f' and the plot to {args.plot}' if args.plot else ''))
    return 0


def build_parser():
    p = argparse.ArgumentParser(
        prog='yaw-predictor',
        description='Yaw (coning) motion of a spinning rocket ascending through the '
                    'atmosphere: the linear theory of G. W. Stone, its references and '
                    'tools.')
    sub = p.add_subparsers(dest='command', required=True)
    pr = sub.add_parser('predict', help='predict the yaw motion of a case (CSV)')
    pr.add_argument('case', nargs='?', help='case YAML (default: the embedded '
                    'representative 9-inch sounding rocket)')
    pr.add_argument('-o', '--output', default='out/prediction.csv', help='CSV to write '
                    '(default: %(default)s)')
    pr.add_argument('--method', choices=('wkb', 'exact'), default='wkb',
                    help='wkb: closed form (default); exact: numerical solution of Eq. 3')
    pr.add_argument('--plot', metavar='PNG', help='also write a PNG of bounds, frequencies '
                    'and WKB error over altitude')
    pr.add_argument('-q', '--quiet', action='store_true', help='no table on stdout')
    pr.set_defaults(func=cmd_predict)
    return p


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as e:
        print(f'yaw-predictor: error: {e}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
