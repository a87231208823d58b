"""The packaged YAML files of config/: where they are and how they are layered.

Every settings file is read the same way: the packaged defaults first, then an optional
user file whose mappings override the defaults key by key.
"""

import copy
import functools
import os
from pathlib import Path
import sys
from typing import Any

import yaml

from .errors import ParameterError

PACKAGE_NAME = 'manip_design'


def packaged_config_path(file_name: str) -> Path:
    """Return the path of config/`file_name`.

    Looks in the source tree first (a development checkout), then in the share directory of
    the install prefixes: the virtual environment's, the one holding this package, and those
    of AMENT_PREFIX_PATH.

    Raises
    ------
    FileNotFoundError
        If neither holds the file.
    """
    package_dir = Path(__file__).resolve().parent
    # A colcon install puts the package in <prefix>/lib/pythonX.Y/site-packages and its
    # config in <prefix>/share; ament lists the install prefixes in AMENT_PREFIX_PATH.
    prefixes = [sys.prefix] + list(package_dir.parents[3:4])
    prefixes += [entry for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                 if entry]
    candidates = [package_dir.parent / 'config' / file_name]
    candidates += [Path(prefix) / 'share' / PACKAGE_NAME / 'config' / file_name
                   for prefix in prefixes]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f'{file_name} not found in ' + ', '.join(map(str, candidates)))


def read_yaml_mapping(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return the mapping a YAML file holds ({} for an empty file).

    Raises
    ------
    ParameterError
        If the file cannot be read, is not UTF-8 text, is not YAML, or does not hold a
        mapping with text keys.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise ParameterError(f'cannot read {path}: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise ParameterError(f'{path} is not UTF-8 text (byte {error.start})') from None
    except yaml.YAMLError as error:
        raise ParameterError(f'{path} is not valid YAML: {error}') from None
    except RecursionError:
        raise ParameterError(f'{path} is nested too deeply') from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ParameterError(f'{path} must hold a mapping at the top level')
    _require_text_keys(path, data)
    return data


def _require_text_keys(path: str | os.PathLike[str], mapping: dict[Any, Any]) -> None:
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ParameterError(f'{path}: keys must be names, got {key!r:.40}')
        if isinstance(value, dict):
            _require_text_keys(path, value)


@functools.lru_cache(maxsize=None)
def _packaged_mapping(file_name: str) -> dict[str, Any]:
    return read_yaml_mapping(packaged_config_path(file_name))


def packaged_defaults(file_name: str) -> dict[str, Any]:
    """Return the mapping of the packaged config/`file_name`: the defaults of the code.

    The packaged files are the one source of every default; the dataclasses of the core
    take their field defaults from here. Read once; each call returns a fresh copy.
    """
    return copy.deepcopy(_packaged_mapping(file_name))


def load_layered(file_name: str,
                 path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Return the packaged config/`file_name` with the mapping of `path` merged over it."""
    data = packaged_defaults(file_name)
    if path is not None:
        data = merge_mappings(data, read_yaml_mapping(path))
    return data


def merge_mappings(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Return `base` updated by `override`, nested mappings merged key by key."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_mappings(merged[key], value)
        else:
            merged[key] = value
    return merged
