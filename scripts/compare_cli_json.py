"""Run the README's command-line examples with --json; record their outputs or compare them.

    python scripts/compare_cli_json.py --record before.json
    ... change the code ...
    python scripts/compare_cli_json.py --compare before.json

A refactoring must leave every answer identical, bit for bit: the comparison is exact, except
for wall-clock times (every `seconds` field) and the file paths of `report`, which name the
run's own output folder. Exit code 0 when every output is identical, 1 otherwise.
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
# The examples of the README's command-line section, and the variants it names.
EXAMPLES = (
    ('summary',),
    ('dgm', '0.5', '1.2'),
    ('dgm', '-0.5', '1.2'),
    ('igm', '-0.5', '0.4', '--branch', 'both'),
    ('igm', '-0.5', '0.4'),
    ('idm', '--q', '0.5', '1.2', '--qd', '0.1', '0', '--qdd', '0', '1'),
    ('idm', '--q', '0.5', '1.2', '--qd', '0.1', '0', '--qdd', '0', '1', '--method',
     'pinocchio'),
    ('idm', '--q', '0.5', '1.2', '--xd', '0.1', '0', '--xdd', '0', '1'),
    ('idm', '--q', '0.5', '1.2', '--force', '0', '-200'),
    ('criterion',),
    ('criterion', '--inertia', 'physical'),
    ('optimise', '--method', 'brute'),
    ('optimise', '--method', 'culling'),
    ('optimise', '--method', 'nelder-mead'),
    ('optimise', '--method', 'epigraph'),
    ('optimise',),
    ('table',),
    ('table', '--inertia', 'physical'),
    ('trajectory',),
    ('trajectory', '--force', '0', '-200'),
    ('simulate', '--q', '1.0', '1.2', '--force', '0', '-200', '--duration', '1', '--samples',
     '6'),
    ('report', '--out', '{out}'),
)
CLI_MAIN = 'import sys; from manip_design.cli import main; sys.exit(main())'
# Fields whose value is the run's wall-clock time.
TIME_FIELDS = ('seconds',)


def run_examples():
    """Return {command line: parsed --json output} for every example."""
    outputs = {}
    with tempfile.TemporaryDirectory() as folder:
        for example in EXAMPLES:
            argv = [arg.format(out=str(Path(folder) / 'report')) for arg in example]
            completed = subprocess.run(
                [sys.executable, '-c', CLI_MAIN, *argv, '--json'], cwd=ROOT,
                capture_output=True, text=True, check=False)
            key = ' '.join(example)
            if completed.returncode != 0:
                outputs[key] = {'exit_code': completed.returncode,
                                'stderr': completed.stderr.strip()}
            else:
                outputs[key] = normalised(json.loads(completed.stdout), folder)
            print(f'[cli-json] {key}: exit {completed.returncode}', file=sys.stderr)
    return outputs


def normalised(value, folder):
    """Return `value` with times blanked and the output folder replaced by a placeholder."""
    if isinstance(value, dict):
        return {key: (None if key in TIME_FIELDS else normalised(item, folder))
                for key, item in value.items()}
    if isinstance(value, list):
        return [normalised(item, folder) for item in value]
    if isinstance(value, str):
        return value.replace(folder, '{out}')
    return value


def differences(before, after, path=''):
    """Yield a line for every place where two JSON values differ (keys and order count)."""
    if isinstance(before, dict) and isinstance(after, dict):
        if list(before) != list(after):
            yield f'{path}: keys {list(before)} != {list(after)}'
            return
        for key in before:
            yield from differences(before[key], after[key], f'{path}.{key}')
    elif isinstance(before, list) and isinstance(after, list):
        if len(before) != len(after):
            yield f'{path}: length {len(before)} != {len(after)}'
            return
        for index, (one, other) in enumerate(zip(before, after)):
            yield from differences(one, other, f'{path}[{index}]')
    elif type(before) is not type(after) or before != after:
        yield f'{path}: {before!r} != {after!r}'


def main(argv=None):
    """Record or compare; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument('--record', metavar='FILE.json', help='write the outputs to FILE')
    action.add_argument('--compare', metavar='FILE.json',
                        help='compare the outputs with those recorded in FILE')
    args = parser.parse_args(argv)
    outputs = run_examples()
    if args.record:
        Path(args.record).write_text(json.dumps(outputs, indent=1) + '\n', encoding='utf-8')
        print(f'recorded {len(outputs)} outputs in {args.record}')
        return 0
    recorded = json.loads(Path(args.compare).read_text(encoding='utf-8'))
    lines = list(differences(recorded, outputs))
    for line in lines[:50]:
        print(line)
    identical = sum(recorded.get(key) == value for key, value in outputs.items())
    print(f'{identical} of {len(outputs)} outputs identical'
          + ('' if not lines else f'; {len(lines)} differences'))
    return 0 if not lines else 1


if __name__ == '__main__':
    sys.exit(main())
