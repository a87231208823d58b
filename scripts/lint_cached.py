"""Run a per-file linter (flake8, pydocstyle) on the files changed since they last passed it.

    .venv/bin/python scripts/lint_cached.py flake8|pydocstyle PATH...

Neither linter keeps a cache, and each checks a file on its own: a file that passed with the
same settings (setup.cfg) and the same linter and plugins (requirements-dev.txt) passes
again. The hashes of the files that passed are kept in build/lint/<linter>.json (ignored by
git); a run with nothing changed starts no linter. The exit code is the linter's.
"""

import hashlib
import json
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
LINTERS = ('flake8', 'pydocstyle')
# What a linter's verdict on a file depends on, beside the file.
SETTINGS_FILES = ('setup.cfg', 'requirements-dev.txt')
CACHE_FOLDER = ROOT / 'build' / 'lint'


def python_files(paths):
    """Return the .py files of `paths` (files or folders), relative to ROOT, sorted."""
    found = set()
    for path in (ROOT / name for name in paths):
        found.update([path] if path.is_file() else path.rglob('*.py'))
    return sorted(str(path.relative_to(ROOT)) for path in found)


def digest(data):
    return hashlib.sha256(data).hexdigest()


def settings_digest(linter):
    parts = [linter.encode(), sys.version.encode()]
    parts += [(ROOT / name).read_bytes() for name in SETTINGS_FILES]
    return digest(b'\0'.join(parts))


def main(argv):
    if len(argv) < 2 or argv[0] not in LINTERS:
        print(f'usage: lint_cached.py {"|".join(LINTERS)} PATH...', file=sys.stderr)
        return 2
    linter, paths = argv[0], argv[1:]
    cache_file = CACHE_FOLDER / f'{linter}.json'
    settings = settings_digest(linter)
    try:
        cache = json.loads(cache_file.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        cache = {}
    passed = cache.get('passed', {}) if cache.get('settings') == settings else {}
    files = {name: digest((ROOT / name).read_bytes()) for name in python_files(paths)}
    changed = [name for name, file_digest in files.items() if passed.get(name) != file_digest]
    status = 0
    if changed:
        status = subprocess.run([sys.executable, '-m', linter, *changed], cwd=ROOT).returncode
    if status == 0:
        passed.update(files)
    CACHE_FOLDER.mkdir(parents=True, exist_ok=True)
    cache_file.write_text(json.dumps({'settings': settings, 'passed': passed}, indent=0),
                          encoding='utf-8')
    return status


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
