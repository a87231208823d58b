"""Message definitions in the ROS 2 bag format (ros2msg), from the installed interface files.

A ROS 2 bag stores, with each topic's type, the full text of its definition: the type's
own .msg text, then every message type it uses, each once, after a separator line and
`MSG: package/Name`. rosbag2's recorder reads the .msg files installed under
<prefix>/share/<package>/msg; this module does the same, over the prefixes of
AMENT_PREFIX_PATH and this interpreter's. The inner messages of a service or action
(`pkg/srv/Name_Request`, `pkg/action/Name_Result`) are the parts of its .srv or .action
file.
"""

import os
from pathlib import Path
import re
import sys

from ..errors import InputError

SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# The parts of a .srv and an .action file, in order, and the suffixes that name them.
PART_SUFFIXES = {
    'srv': ('_Request', '_Response'),
    'action': ('_Goal', '_Result', '_Feedback'),
}
PART_SEPARATOR = re.compile(r'^---\s*$', re.MULTILINE)


def interface_prefixes():
    """Return the install prefixes searched for interface files, in order."""
    entries = [entry for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
               if entry]
    return list(dict.fromkeys(entries + [sys.prefix]))


def _parse_type_name(type_name):
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts):
        raise InputError(f'not an interface type: {type_name!r} (package/kind/Name)')
    return parts


def own_text(type_name):
    """Return the definition text of one type ('sensor_msgs/msg/JointState') alone.

    Raises
    ------
    InputError
        If no installed interface file defines the type.
    """
    package, kind, name = _parse_type_name(type_name)
    file_name, part = name, None
    for suffix_index, suffix in enumerate(PART_SUFFIXES.get(kind, ())):
        if name.endswith(suffix):
            file_name, part = name[:-len(suffix)], suffix_index
            break
    for prefix in interface_prefixes():
        path = Path(prefix) / 'share' / package / kind / f'{file_name}.{kind}'
        if path.is_file():
            text = path.read_text(encoding='utf-8')
            if part is None:
                return text
            parts = PART_SEPARATOR.split(text)
            if len(parts) != len(PART_SUFFIXES[kind]):
                raise InputError(f'{path} does not have the {len(PART_SUFFIXES[kind])} parts '
                                 f'of a .{kind} file')
            return parts[part].strip('\n') + '\n'
    raise InputError(f'no definition of {type_name} in '
                     + ', '.join(str(Path(prefix) / 'share') for prefix in interface_prefixes()))


def used_types(text, package):
    """Return the message types that a definition's fields use, in order, each once.

    Parameters
    ----------
    text : str
        A .msg text (or a part of a .srv or .action file).
    package : str
        Its package: a field type without a package is one of its messages.

    Returns
    -------
    list of str
        Type names 'package/msg/Name'.
    """
    found = []
    for line in text.splitlines():
        fields = line.split('#', 1)[0].split()
        if len(fields) < 2 or '=' in fields[1]:
            continue  # a blank line, a comment, or a constant (always a primitive)
        base = re.sub(r'\[[^\]]*\]$', '', fields[0]).split('<=')[0]
        if base in PRIMITIVE_TYPES:
            continue
        owner, _, name = base.rpartition('/')
        found.append(f'{owner or package}/msg/{name}')
    return list(dict.fromkeys(found))


def message_definition(type_name):
    """Return the full ros2msg definition of a type: its text, then every type it uses.

    Parameters
    ----------
    type_name : str
        'package/msg/Name', or an inner message of a service or action.

    Returns
    -------
    str
        What a ROS 2 bag stores as the topic's schema.

    Raises
    ------
    InputError
        If the type, or a type it uses, has no installed definition.
    """
    package = _parse_type_name(type_name)[0]
    top = own_text(type_name)
    sections, seen = [top.rstrip('\n')], {type_name}
    pending = used_types(top, package)
    while pending:
        dependency = pending.pop(0)
        if dependency in seen:
            continue
        seen.add(dependency)
        text = own_text(dependency)
        owner, _, name = dependency.split('/')
        sections.append(f'{SEPARATOR}\nMSG: {owner}/{name}\n{text.rstrip(chr(10))}')
        pending += [used for used in used_types(text, owner) if used not in seen]
    return '\n'.join(sections) + '\n'
