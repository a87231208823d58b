"""The README's table of the criterion family, computed by the command line's --json output.

For every criterion, with F = 0, with F = [0, -200] N and with the payload set [0, 50, 80] kg,
it runs the culling search of the report's grid (the grid optimum) and the epigraph method
from that optimum, unbounded (as Table 3's last row), and prints one markdown table:

    python scripts/criteria_table.py             # print the table
    python scripts/criteria_table.py --readme    # also replace it in README.md

Every number comes from a run of `manip-design optimise --json`; nothing is typed in.
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
CLI_MAIN = 'import sys; from manip_design.cli import main; sys.exit(main())'
CRITERIA = ('torque-bound', 'worst-case', 'static', 'effort', 'path-peak', 'path-rms')
CASES = (
    ('F = 0', ()),
    ('F = [0, -200] N', ('--force', '0', '-200')),
    ('M in {0, 50, 80} kg', ('--payload', '0', '50', '80')),
)
START_MARK = '<!-- criteria-table: start (scripts/criteria_table.py --readme) -->'
END_MARK = '<!-- criteria-table: end -->'


def optimise_json(*options):
    """Return the JSON object of `manip-design optimise ... --json`."""
    completed = subprocess.run([sys.executable, '-c', CLI_MAIN, 'optimise', *options, '--json'],
                               cwd=ROOT, capture_output=True, text=True, check=False)
    if completed.returncode != 0:
        raise SystemExit(f'manip-design optimise {" ".join(options)} failed: '
                         f'{completed.stderr.strip()}')
    return json.loads(completed.stdout)


def rows():
    """Yield one table row per criterion and case."""
    for criterion in CRITERIA:
        for label, options in CASES:
            common = ('--criterion', criterion, *options)
            grid = optimise_json('--method', 'culling', *common)
            local = optimise_json('--method', 'epigraph', '--bounds', 'none', '--xi',
                                  *map(repr, grid['xi_full']), *common)
            print(f'  {criterion}, {label}', file=sys.stderr)
            yield (criterion, label, grid['criterion']['unit'], _vector(grid['xi']),
                   f'{grid["tau_max"]:.2f}', str(grid['evaluations']), _vector(local['xi']),
                   f'{local["tau_max"]:.2f}', 'yes' if local['feasible'] else 'no')


def table():
    """Return the markdown table."""
    header = ('criterion', 'case', 'unit', 'grid optimum [L1 L2 L3 alpha]', 'tau_max',
              'evaluations', 'epigraph optimum [L1 L2 L3 alpha]', 'tau_max', 'feasible')
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows()]
    return '\n'.join(lines)


def _vector(values):
    return '`[' + ' '.join(f'{value:.4g}' for value in values) + ']`'


def replace_in_readme(text):
    """Put `text` between the markers of README.md."""
    readme = ROOT / 'README.md'
    content = readme.read_text(encoding='utf-8')
    start, end = content.index(START_MARK), content.index(END_MARK)
    readme.write_text(content[:start + len(START_MARK)] + '\n' + text + '\n' + content[end:],
                      encoding='utf-8')


def main(argv=None):
    """Print the table; with --readme also write it into README.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--readme', action='store_true',
                        help='replace the table between the markers of README.md')
    args = parser.parse_args(argv)
    text = table()
    print(text)
    if args.readme:
        replace_in_readme(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
