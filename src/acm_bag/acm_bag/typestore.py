"""Message definitions for bags: a rosbags typestore that knows the acm_msgs types.

A bag must be readable without this project, so the recorder stores the full
message definition of every topic in the MCAP schema (``ros2msg``, the text of
the ``.msg`` files with their nested types, as ``ros2 bag record`` does). The
types come from a rosbags :class:`~rosbags.typesys.store.Typestore` built from
the ROS 2 Jazzy types that rosbags ships and the ``.msg`` files the message
packages install under ``share/<package>/msg/`` (found through the ament index,
so the same code works in this workspace and on a ROS install).
:func:`message_definition` writes the schema text from those installed files,
comments and units included, in rosbag2's layout.

Readers go the other way: :func:`bag_typestore` builds a typestore from the
definitions stored in the bag itself, so an old bag still decodes after a
message changed, and :func:`decode_cdr` deserializes a message with it (the one
decode path of the bag reader and of ``bag-repair --salvage``).

Nothing here imports rclpy; :func:`message_class` imports the generated Python
message class (for publishers and subscriptions), which the rosidl packages
provide without rclpy.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import struct
from collections.abc import Iterable, Mapping
from pathlib import Path

from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.idl import get_types_from_idl
from rosbags.typesys.store import Typestore

from acm_bag.errors import UnknownTypeError

__all__ = [
    'HEADER_TYPE',
    'PROJECT_PACKAGES',
    'bag_typestore',
    'decode_cdr',
    'ensure_type',
    'has_header',
    'header_stamp_ns',
    'message_class',
    'message_definition',
    'package_msg_dir',
    'project_typestore',
    'register_definition',
    'register_package',
]

#: Message packages of this project whose types every typestore here knows.
PROJECT_PACKAGES = ('acm_msgs',)

#: The standard header type (first field of every acm_msgs message).
HEADER_TYPE = 'std_msgs/msg/Header'

#: The line before each nested type's definition in a ``ros2msg`` schema (then ``MSG: pkg/Type``).
DEFINITION_DELIMITER = '=' * 80

_STAMP = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')

# How rosbag2 finds the field types of a .msg text (the first word of a line, array
# brackets dropped): rosbag2_cpp's local_message_definition_source.cpp.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset(
    {'bool', 'byte', 'char', 'string', 'float32', 'float64'}
    | {f'{sign}int{bits}' for sign in ('', 'u') for bits in (8, 16, 32, 64)}
)
_MAX_DEPTH = 50


def package_msg_dir(package: str) -> Path:
    """The folder of a package's installed ``.msg`` files.

    Raises
    ------
    UnknownTypeError
        The package is not in the ament index (not built or not sourced).
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError, LookupError):
        raise UnknownTypeError(
            f'message package {package!r} is not installed (not in the ament index; '
            f'is the workspace sourced?)'
        ) from None
    return share / 'msg'


def register_package(store: Typestore, package: str) -> list[str]:
    """Register every ``.msg`` of ``package`` (from its install) in ``store``.

    Returns
    -------
    list of str
        The registered type names, e.g. ``['acm_msgs/msg/BlockDone', ...]``.

    Raises
    ------
    UnknownTypeError
        The package is not installed, or a definition does not parse or
        conflicts with one the store has already.
    """
    folder = package_msg_dir(package)
    files = sorted(folder.glob('*.msg'))
    if not files:
        raise UnknownTypeError(f'{folder}: no .msg files installed for package {package!r}')
    types: dict = {}
    for f in files:
        name = f'{package}/msg/{f.stem}'
        try:
            types.update(get_types_from_msg(f.read_text(encoding='utf-8'), name))
        except (OSError, TypesysError) as exc:
            raise UnknownTypeError(
                f'{f}: cannot read the message definition ({_first_line(exc)})'
            ) from None
    _register_new(store, types, strict=True, origin=str(folder))
    return sorted(types)


def project_typestore(packages: Iterable[str] = PROJECT_PACKAGES) -> Typestore:
    """ROS 2 Jazzy's standard types plus the installed types of ``packages``."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for package in packages:
        register_package(store, package)
    return store


def ensure_type(store: Typestore, msgtype: str) -> None:
    """Make sure ``store`` knows ``msgtype``, registering its installed package if needed.

    Raises
    ------
    UnknownTypeError
        Neither the store nor an installed package defines the type.
    """
    if msgtype in store.fielddefs:
        return
    package = msgtype.split('/', 1)[0]
    try:
        register_package(store, package)
    except UnknownTypeError as exc:
        raise UnknownTypeError(f'unknown message type {msgtype!r}: {exc}') from None
    if msgtype not in store.fielddefs:
        raise UnknownTypeError(
            f'unknown message type {msgtype!r}: package {package!r} installs no such message'
        )


def register_definition(
    store: Typestore, msgtype: str, text: str, *, encoding: str = 'ros2msg'
) -> None:
    """Register the types of one stored definition (a bag's MCAP schema) in ``store``.

    Types the store already has are kept as they are (the standard types of
    the distribution); new ones are added.

    Raises
    ------
    UnknownTypeError
        The definition does not parse.
    """
    try:
        if encoding in ('ros2idl', 'omgidl'):
            types = get_types_from_idl(text)
        else:
            types = get_types_from_msg(text, msgtype)
    except TypesysError as exc:
        raise UnknownTypeError(
            f'stored definition of {msgtype!r} does not parse ({_first_line(exc)})'
        ) from None
    _register_new(store, types, strict=False, origin=msgtype)


def bag_typestore(definitions: Mapping[str, tuple[str, str]]) -> Typestore:
    """A typestore for reading a bag: Jazzy's types, then the bag's own definitions.

    Parameters
    ----------
    definitions : mapping of str to (str, str)
        Message type name to ``(encoding, text)`` of the definition stored in
        the bag (``encoding`` is ``'ros2msg'`` or ``'ros2idl'``; empty text
        when the bag stores none).

    Notes
    -----
    A type the bag defines but the store cannot parse, or a type without a
    stored definition, is looked up in the installed packages; what is still
    unknown then stays unknown (:func:`ensure_type` raises for it when used).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype, (encoding, text) in definitions.items():
        if text and msgtype not in store.fielddefs:
            with contextlib.suppress(UnknownTypeError):  # then try the installed packages
                register_definition(store, msgtype, text, encoding=encoding)
    for msgtype in definitions:
        if msgtype not in store.fielddefs:
            with contextlib.suppress(UnknownTypeError):  # stays unknown; decode() says so
                ensure_type(store, msgtype)
    return store


def decode_cdr(
    store: Typestore,
    data: bytes | memoryview,
    msgtype: str,
    *,
    installed_matches: dict[str, bool] | None = None,
):
    """Deserialize the CDR bytes of one ``msgtype`` message with ``store``.

    rosbags (0.11) rejects some messages as Fast-CDR 2 (Jazzy) serializes them: a
    sequence that is empty, such as the edges of a PulseTrain in a CAS dropout
    window, is followed by padding rosbags does not expect. rclpy reads them; it
    is used only when the installed definition has the fields of the store's own.

    Parameters
    ----------
    store : Typestore
        Knows ``msgtype`` (a bag's typestore, :func:`bag_typestore`).
    data : bytes
        The serialized message, CDR encapsulation header first.
    msgtype : str
        ``'pkg/msg/Name'``.
    installed_matches : dict of str to bool, optional
        A cache the caller keeps across calls: whether the installed definition
        of a type is the store's (checked once per type).

    Raises
    ------
    Exception
        rosbags' error, when neither rosbags nor rclpy reads the bytes as the type.
    """
    try:
        return store.deserialize_cdr(data, msgtype)
    except Exception:  # wrong bytes for the type, or rosbags' CDR quirk above
        fallback = _decode_installed(
            store, data, msgtype, {} if installed_matches is None else installed_matches
        )
        if fallback is None:
            raise
        return fallback


def _decode_installed(
    store: Typestore, data: bytes | memoryview, msgtype: str, matches: dict[str, bool]
):
    """``data`` read by rclpy, if the installed type of ``msgtype`` is the store's; else None."""
    try:
        from rclpy.serialization import deserialize_message

        if msgtype not in matches:
            installed = project_typestore().fielddefs.get(msgtype)
            matches[msgtype] = installed is not None and installed == store.fielddefs.get(msgtype)
        if not matches[msgtype]:
            return None
        return deserialize_message(bytes(data), message_class(msgtype))
    except Exception:  # no rclpy here, or the bytes are wrong for it too
        return None


def message_definition(store: Typestore, msgtype: str) -> str:
    """The full ``ros2msg`` definition of ``msgtype`` for a bag's schema, comments included.

    The text is what ``ros2 bag record`` stores: the type's own installed
    ``.msg`` file as it is (comments and units included), then each nested
    type not yet given, depth first in sorted order, as an empty line, the
    80-character ``=`` delimiter, ``MSG: pkg/Type`` and that type's ``.msg``
    file.

    Parameters
    ----------
    store : rosbags Typestore
        Knows ``msgtype`` (see :func:`ensure_type`); the digest written beside
        the definition is the store's.
    msgtype : str
        The type name, ``'pkg/msg/Name'``.

    Returns
    -------
    str
        The definition text.

    Raises
    ------
    UnknownTypeError
        The store does not know ``msgtype``.

    Notes
    -----
    A type whose ``.msg`` file is not installed is given by the store's
    generated text of that type (fields and constants, no comments). If the
    installed files do not describe the types the store holds (a stale
    install), the whole definition is the store's generated text, so that
    text, fields and digest always agree.
    """
    if msgtype not in store.fielddefs:
        raise UnknownTypeError(f'unknown message type {msgtype!r}: not in the typestore')
    try:
        text = _installed_definition(store, msgtype)
        if _describes_store_types(store, msgtype, text):
            return text
    except (UnknownTypeError, TypesysError, KeyError):
        pass  # the store's generated text, below
    return store.generate_msgdef(msgtype, ros_version=2)[0]


def _installed_definition(store: Typestore, msgtype: str) -> str:
    """rosbag2's full text of ``msgtype`` from the installed ``.msg`` files."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownTypeError(f'{msgtype}: nested types deeper than {_MAX_DEPTH}')
        package, text = _own_text(store, name)
        out = text
        for dep in _msg_dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                out += f'\n{DEFINITION_DELIMITER}\nMSG: {dep}\n' + append(dep, depth - 1)
        return out

    return append(msgtype, _MAX_DEPTH)


def _own_text(store: Typestore, name: str) -> tuple[str, str]:
    """Package and definition text of one type (``pkg/Name`` or ``pkg/msg/Name``)."""
    parts = name.split('/')
    if len(parts) not in (2, 3) or not all(parts):
        raise UnknownTypeError(f'{name!r} is not a message type name')
    package, short = parts[0], parts[-1]
    try:
        return package, (package_msg_dir(package) / f'{short}.msg').read_text(encoding='utf-8')
    except (UnknownTypeError, OSError):
        pass  # not installed: the store's own text of this type, without comments
    full = f'{package}/msg/{short}'
    if full not in store.fielddefs:
        raise UnknownTypeError(f'{full}: neither installed nor in the typestore')
    generated = store.generate_msgdef(full, ros_version=2)[0]
    return package, generated.split(f'\n{DEFINITION_DELIMITER}\n', 1)[0].rstrip('\n') + '\n'


def _msg_dependencies(text: str, package: str) -> list[str]:
    """Nested types of a ``.msg`` text in sorted order, as rosbag2 finds them."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVE_TYPES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)


def _describes_store_types(store: Typestore, msgtype: str, text: str) -> bool:
    """True when ``text`` parses to exactly the store's definitions of the types it holds."""
    parsed = get_types_from_msg(text, msgtype)
    if msgtype not in parsed:
        return False
    for name, (consts, fields) in parsed.items():
        have = store.fielddefs.get(name)
        if have is None or _fields(have[1]) != _fields(fields):
            return False
        if sorted(have[0]) != sorted(consts):
            return False
    return True


def has_header(store: Typestore, msgtype: str) -> bool:
    """True when the first field of ``msgtype`` is a ``std_msgs/Header``."""
    fields = store.fielddefs.get(msgtype, (None, []))[1]
    if not fields:
        return False
    name, (kind, ref) = fields[0][0], fields[0][1]
    return name == 'header' and ref == HEADER_TYPE and int(getattr(kind, 'value', kind)) == 2


def header_stamp_ns(data: bytes | memoryview) -> int:
    """``header.stamp`` of a CDR-serialized message whose first field is a Header [ns].

    The stamp (int32 sec, uint32 nanosec) follows the 4-byte CDR encapsulation
    header; its byte order is given by the encapsulation.

    Raises
    ------
    ValueError
        The data is too short to hold a stamp.
    """
    if len(data) < 12:
        raise ValueError(f'{len(data)} bytes cannot hold a CDR header stamp')
    little = data[1] & 1
    sec, nsec = (_STAMP if little else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def message_class(msgtype: str) -> type:
    """The generated Python class of ``msgtype`` (``'pkg/msg/Name'``), for rclpy.

    Raises
    ------
    UnknownTypeError
        The type's Python package is not installed or has no such message.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(parts):
        raise UnknownTypeError(f'{msgtype!r} is not a message type name (pkg/msg/Name)')
    package, kind, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
        cls = getattr(module, name)
    except (ImportError, AttributeError):
        raise UnknownTypeError(
            f'unknown message type {msgtype!r}: its Python class '
            f'{package}.{kind}.{name} is not installed here'
        ) from None
    return cls


def _register_new(store: Typestore, types: dict, *, strict: bool, origin: str) -> None:
    """Register the types of ``types`` that ``store`` lacks; conflicts raise when strict."""
    new = {}
    for name, definition in types.items():
        have = store.fielddefs.get(name)
        if have is None:
            new[name] = definition
            continue
        if strict and _fields(have[1]) != _fields(definition[1]):
            raise UnknownTypeError(
                f'{origin}: {name} conflicts with the definition the typestore already holds'
            )
    if new:
        try:
            store.register(new)
        except TypesysError as exc:
            raise UnknownTypeError(
                f'{origin}: cannot register types ({_first_line(exc)})'
            ) from None


def _fields(fields: list) -> list:
    return [(f[0].lower(), f[1]) for f in fields]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
