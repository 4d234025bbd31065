"""cloudbake scene and template files, read by their JSON Schemas (schema/*.schema.json).

Pure Python, no bpy: the add-on, python/blender_render.py and the tests outside Blender
(/usr/bin/python3) all read files through this module, so on the Python side the schema
is the one place the format and its defaults are read from. It describes the same keys
and defaults as the programs' key table (format/src/keys.cpp, docs/FORMATS.md).

    load_schema(kind)           kind "scene" or "template" -> the schema (a dict)
    validate(doc, kind, path)   raises FormatError "{path}: {json pointer}: {message}"
    resolve(doc, kind)          a deep copy with the schema's defaults filled in
    load(path, kind="scene")    read, parse, validate, resolve

The schema is looked for beside this file (scripts/build-addon.sh copies it into the
add-on zip) and else in the repository's schema/ folder (python/../schema).
Validation needs the `jsonschema` package (Debian: python3-jsonschema, which Debian's
Blender sees too); resolve() does not.
"""
import copy
import json
import os

KINDS = ("scene", "template")

_HERE = os.path.dirname(os.path.abspath(__file__))
_SEARCH = (_HERE, os.path.normpath(os.path.join(_HERE, "..", "..", "schema")))
_cache = {}


class FormatError(ValueError):
    """A scene or template file that does not follow its schema (or is not JSON).

    `path` is the file, `pointer` the JSON pointer of the offending value ("" for the
    document itself, None for errors that are not about a value), `detail` the reason.
    """

    def __init__(self, message, path=None, pointer=None, detail=None):
        super().__init__(message)
        self.path, self.pointer, self.detail = path, pointer, detail


def schema_path(kind):
    """The file load_schema(kind) reads."""
    if kind not in KINDS:
        raise ValueError("kind: found %r, expected one of %s" % (kind, ", ".join(KINDS)))
    name = "%s.schema.json" % kind
    for folder in _SEARCH:
        p = os.path.join(folder, name)
        if os.path.isfile(p):
            return p
    raise FileNotFoundError("%s not found in %s" % (name, " or ".join(_SEARCH)))


def load_schema(kind):
    """The schema of `kind` ("scene" or "template") as a dict (cached; do not modify)."""
    p = schema_path(kind)
    if p not in _cache:
        with open(p, "r", encoding="utf-8") as f:
            _cache[p] = json.load(f)
    return _cache[p]


def _pointer(parts):
    """RFC 6901 pointer of a jsonschema error path: /camera/fov, /clouds/0/scale."""
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def _validator(kind):
    try:
        import jsonschema
    except ImportError:
        raise FormatError("cannot check %s files: the Python package jsonschema is "
                          "missing (Debian: apt-get install python3-jsonschema)" % kind)
    schema = load_schema(kind)
    return jsonschema, jsonschema.Draft202012Validator(schema)


def validate(doc, kind, path):
    """Check `doc` against the schema of `kind`. Raises FormatError for the most
    relevant error (jsonschema's best_match): "{path}: {pointer}: {message}", where the
    pointer is the offending value's (/camera/fov); for the document itself, which has
    the empty pointer, the message is "{path}: {message}" (as cloudbake's own parser)."""
    jsonschema, v = _validator(kind)
    err = jsonschema.exceptions.best_match(v.iter_errors(doc))
    if err is None:
        return
    pointer = _pointer(err.absolute_path)
    raise FormatError("%s: %s%s" % (path, pointer + ": " if pointer else "", err.message),
                      path=path, pointer=pointer, detail=err.message)


def _deref(schema, root):
    """`schema` with its local $ref ("#/$defs/...") followed; the referring schema's own
    keywords (a `default`, a `description`) win over the target's."""
    seen = 0
    while isinstance(schema, dict) and isinstance(schema.get("$ref"), str):
        ref = schema["$ref"]
        if not ref.startswith("#/"):
            break  # only local references occur in cloudbake's schemas
        target = root
        for part in ref[2:].split("/"):
            target = target[part.replace("~1", "/").replace("~0", "~")]
        merged = dict(target)
        merged.update((k, v) for k, v in schema.items() if k != "$ref")
        if "$ref" not in target:
            merged.pop("$ref", None)
        schema = merged
        seen += 1
        if seen > 64:
            raise ValueError("$ref cycle at %s" % ref)
    return schema


def _matches(value, cond):
    """Whether the object `value` satisfies an `if` of the kind the schemas use: `required`
    names, and `properties` with `const` or `enum`."""
    if not all(k in value for k in cond.get("required", [])):
        return False
    for k, sub in cond.get("properties", {}).items():
        if k in value and isinstance(sub, dict):
            if "const" in sub and value[k] != sub["const"]:
                return False
            if "enum" in sub and value[k] not in sub["enum"]:
                return False
    return True


def _forbidden(value, schema):
    """Properties an object schema's if/then/else refuses for `value` (a branch
    {"not": {"required": [name]}}): their defaults are not filled in, as cloudbake's
    printout leaves them out (noise.scale in world space, feature_size in ellipsoid space)."""
    out = set()
    for s in [schema] + [a for a in schema.get("allOf", []) if isinstance(a, dict)]:
        if not isinstance(s.get("if"), dict):
            continue
        branch = s.get("then") if _matches(value, s["if"]) else s.get("else")
        names = (branch or {}).get("not", {}).get("required", []) if isinstance(branch, dict) else []
        if len(names) == 1:
            out.add(names[0])
    return out


def _fill(value, schema, root):
    """Fill defaults into `value` (already a copy) in place; returns it."""
    schema = _deref(schema, root)
    if not isinstance(schema, dict):
        return value
    if isinstance(value, dict) and isinstance(schema.get("properties"), dict):
        forbidden = _forbidden(value, schema)
        for key, sub in schema["properties"].items():
            target = _deref(sub, root)
            if key in forbidden:
                continue
            if key in value:
                _fill(value[key], target, root)
            elif isinstance(target, dict) and "default" in target:
                value[key] = copy.deepcopy(target["default"])
            elif isinstance(target, dict) and isinstance(target.get("properties"), dict) \
                    and _is_object(target):
                value[key] = _fill({}, target, root)
    elif isinstance(value, list) and isinstance(schema.get("items"), dict):
        for item in value:
            _fill(item, schema["items"], root)
    return value


def _is_object(schema):
    t = schema.get("type", "object")
    return t == "object" or (isinstance(t, list) and "object" in t)


# The scene's sections whose absence means "none" rather than "all defaults".
_ABSENT_MEANS_NONE = ("ocean", "weather")


def resolve(doc, kind):
    """A deep copy of `doc` with the defaults of the schema of `kind` filled in.

    For every object schema with `properties`: an absent property with a `default`
    gets it; an absent property whose schema (after its $ref) is an object with
    `properties` and no default becomes {} and is filled the same way; arrays fill each
    item by their `items` schema. Absent properties without a default stay absent
    (camera.position, background.color, clouds[].seed, ...). Meant for valid documents:
    validate first.

    A scene's `ocean` stays absent when the document has none: absence means no sea; so
    does its `weather` (no weather map).

    Note that background's gradient colours have defaults, so a resolved background
    with a constant `color` also holds `zenith` and `horizon`; `color` wins (as in
    cloudrender).
    """
    root = load_schema(kind)
    out = _fill(copy.deepcopy(doc), root, root)
    if kind == "scene":
        for section in _ABSENT_MEANS_NONE:
            if section not in doc:
                out.pop(section, None)  # absent means no sea / no weather map, as in cloudbake
    return out


class _Duplicate(Exception):
    pass


def _no_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise _Duplicate(k)
        out[k] = v
    return out


def _no_constant(name):
    raise ValueError("found %s, expected a finite number" % name)


def parse(text, path):
    """JSON text -> document, strict as cloudbake's parser: no NaN/Infinity, no
    duplicate keys. Raises FormatError "{path}:{line}:{col}: {message}"."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates,
                          parse_constant=_no_constant)
    except json.JSONDecodeError as e:
        raise FormatError("%s:%d:%d: %s" % (path, e.lineno, e.colno, e.msg), path=path,
                          detail=e.msg)
    except _Duplicate as e:
        raise FormatError("%s: duplicate key \"%s\"" % (path, e.args[0]), path=path,
                          detail="duplicate key")
    except ValueError as e:  # NaN / Infinity
        raise FormatError("%s: %s" % (path, e), path=path, detail=str(e))


def load(path, kind="scene"):
    """Read `path` (UTF-8 JSON), validate it against the schema of `kind` and return
    the resolved document (defaults filled). Raises FormatError."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise FormatError("%s: cannot read: %s" % (path, e.strerror or e), path=path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FormatError("%s: not UTF-8 text (byte %d)" % (path, e.start), path=path)
    doc = parse(text, path)
    validate(doc, kind, path)
    return resolve(doc, kind)


def defaults(kind, *pointer):
    """The resolved defaults of the section at `pointer` of an empty document, e.g.
    defaults("scene", "sun") -> {"direction": [...], "color": [...], "strength": 4.0}."""
    d = _fill({}, load_schema(kind), load_schema(kind))
    if kind == "scene":
        for section in _ABSENT_MEANS_NONE:
            if pointer[:1] != (section,):
                d.pop(section, None)  # an empty scene has no sea (its defaults: defaults("scene", "ocean"))
    for part in pointer:
        d = d[part]
    return d
