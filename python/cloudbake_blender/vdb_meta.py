"""Read grid names, types and metadata from an OpenVDB file.

Two readers with one answer:

* ``pyopenvdb`` (python3-openvdb) when it imports — Debian's Blender runs on the
  system Python 3.11, so it usually does;
* otherwise a small pure-Python reader of the file header, which needs nothing but
  the standard library. It reads the header, the grid descriptors and each grid's
  metadata block, and skips the trees (the descriptors hold their end offsets).

The layout read here is OpenVDB's ``io::Archive`` format, versions 222–224
(OpenVDB 6–11), all little-endian:

    int64  magic 0x56444220 ("VDB ")
    uint32 file version; uint32 library major, minor
    char   has grid offsets (1 from io::File; 0 from io::Stream, see below)
    char[36] UUID
    MetaMap  file metadata
    int32  grid count
    per grid: GridDescriptor (name, type, instance parent, grid/block/end offsets),
              then at the grid offset: uint32 compression flags, MetaMap, transform, tree.

    MetaMap: int32 count; per entry: string name, string type name, int32 byte size,
             then the value (strings are their raw bytes).
    string:  int32 length, bytes.
"""
import os
import struct

VDB_MAGIC = 0x56444220
# Archive versions this reader understands: 222 added per-grid compression flags
# at the grid offset; 224 is the current one (OpenVDB 8-11).
MIN_VERSION, MAX_VERSION = 222, 224

_SCALARS = {
    "bool": "<?", "int32": "<i", "int64": "<q", "float": "<f", "double": "<d",
    "vec3i": "<3i", "vec3s": "<3f", "vec3d": "<3d",
}


class VDBFormatError(ValueError):
    """The file is not an OpenVDB file this reader understands."""


class _Reader:
    def __init__(self, f, path):
        self.f, self.path = f, path

    def bytes(self, n):
        b = self.f.read(n)
        if len(b) != n:
            raise VDBFormatError("%s: truncated VDB file (wanted %d bytes at offset %d)"
                                 % (self.path, n, self.f.tell() - len(b)))
        return b

    def unpack(self, fmt):
        return struct.unpack(fmt, self.bytes(struct.calcsize(fmt)))

    def string(self, limit=1 << 26):
        (n,) = self.unpack("<i")
        if n < 0 or n > limit:
            raise VDBFormatError("%s: implausible string length %d at offset %d"
                                 % (self.path, n, self.f.tell() - 4))
        return self.bytes(n).decode("utf-8", "replace")

    def metamap(self):
        (count,) = self.unpack("<i")
        if count < 0 or count > 100000:
            raise VDBFormatError("%s: implausible metadata count %d" % (self.path, count))
        meta = {}
        for _ in range(count):
            name = self.string()
            type_name = self.string()
            (size,) = self.unpack("<i")
            if size < 0 or size > 1 << 30:
                raise VDBFormatError("%s: implausible metadata size %d for %r"
                                     % (self.path, size, name))
            raw = self.bytes(size)
            if type_name == "string":
                meta[name] = raw.decode("utf-8", "replace")
            elif type_name in _SCALARS and struct.calcsize(_SCALARS[type_name]) == size:
                v = struct.unpack(_SCALARS[type_name], raw)
                meta[name] = v[0] if len(v) == 1 else tuple(v)
            else:
                meta[name] = raw  # unknown type: keep the bytes
        return meta


def read_header_pure(path):
    """Pure-Python reader: [{'name', 'type', 'metadata'}] for every grid in the file
    (only the first grid for files without grid offsets)."""
    with open(path, "rb") as f:
        r = _Reader(f, path)
        (magic,) = r.unpack("<q")
        if magic != VDB_MAGIC:
            raise VDBFormatError("%s: not an OpenVDB file (bad magic number)" % path)
        (version, _major, _minor) = r.unpack("<3I")
        if not MIN_VERSION <= version <= MAX_VERSION:
            raise VDBFormatError("%s: VDB file version %d is not supported (%d-%d)"
                                 % (path, version, MIN_VERSION, MAX_VERSION))
        # Files written through io::Stream (to a memory buffer, as cloudbake does for
        # its atomic write) carry no grid offsets: the grids follow one another, and
        # the end of a grid is only found by parsing its tree. Then only the first
        # grid's metadata is read (cloudbake writes one grid).
        (has_offsets,) = r.unpack("<b")
        r.bytes(36)  # UUID
        r.metamap()  # file-level metadata
        (grid_count,) = r.unpack("<i")
        if grid_count < 0 or grid_count > 100000:
            raise VDBFormatError("%s: implausible grid count %d" % (path, grid_count))
        grids = []
        for _ in range(grid_count):
            # GridDescriptor: the unique name may carry a "\x1e<n>" suffix.
            name = r.string().split("\x1e")[0]
            type_name = r.string()
            r.string()  # instance parent
            if not has_offsets:
                r.unpack("<3q")  # stream positions, written as zeros
            else:
                grid_pos, _block_pos, end_pos = r.unpack("<3q")
                f.seek(grid_pos)
            r.unpack("<I")  # compression flags
            meta = r.metamap()
            grids.append({"name": name,
                          "type": type_name.replace("_HalfFloat", ""),
                          "metadata": meta})
            if not has_offsets:
                break
            f.seek(end_pos)
        return grids


def read_header_pyopenvdb(path):
    """Same answer as read_header_pure, from pyopenvdb."""
    import pyopenvdb
    grids = []
    for meta in pyopenvdb.readAllGridMetadata(path):
        grids.append({"name": meta.name,
                      "type": meta.valueTypeName,
                      "metadata": dict(meta.metadata)})
    return grids


def read_header(path):
    """(grids, reader) with reader 'pyopenvdb' or 'pure-python'.

    pyopenvdb reports the value type ("float") where the pure reader reports the
    tree type ("Tree_float_5_4_3"); callers use `is_float_grid`.
    """
    try:
        # CLOUDBAKE_PURE_VDB_READER=1 forces the fallback (tests use it).
        if os.environ.get("CLOUDBAKE_PURE_VDB_READER") == "1":
            raise ImportError("pure-Python reader requested")
        import pyopenvdb  # noqa: F401
    except Exception:  # ImportError, or an ABI mismatch with Blender's Python
        return read_header_pure(path), "pure-python"
    try:
        return read_header_pyopenvdb(path), "pyopenvdb"
    except Exception as e:
        raise VDBFormatError("%s: %s" % (path, e))


def is_float_grid(grid):
    t = grid["type"]
    return t == "float" or t.startswith("Tree_float_")


def cloudbake_metadata(grids, grid_name="density"):
    """The cloudbake_* metadata of the grid named grid_name, or {} for foreign grids."""
    for g in grids:
        if g["name"] == grid_name:
            return {k: v for k, v in g["metadata"].items() if k.startswith("cloudbake_")}
    return {}
