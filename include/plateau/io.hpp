// Readers and writers of mesh files (PLY, OBJ with a label file) to and from MeshData.
//
// Every problem with the content of an input file is reported as an InputError whose message
// starts with the place: `<file>:<line>: ` for text (ASCII PLY, OBJ, label files) or
// `<file>: <element> <n> (byte offset <k>): ` for binary PLY data, followed by what was found and
// what was expected. Elements (vertices, faces) are numbered from 0 in messages; OBJ vertex indices
// are quoted as written in the file.
#pragma once

#include <filesystem>

#include "plateau/mesh_data.hpp"

namespace plateau {

/// Largest accepted absolute value of a vertex coordinate; larger values are rejected on input.
inline constexpr double kMaxAbsCoordinate = 1e6;

enum class PlyFormat { Ascii, BinaryLittleEndian };

/// Reads a PLY file (ascii, binary_little_endian or binary_big_endian, version 1.0).
///
/// Vertex element: properties x y z (any scalar type) are required; an integer `constrained`
/// (0 or 1) and the triple vx vy vz (velocities) are optional; every other scalar vertex property
/// is stored in `vertex_scalars` under its name; list properties are skipped. Face element:
/// the list `vertex_indices` (any integer count and index types, exactly 3 entries) and integer
/// properties `front` and `back` (non-negative labels) are required; other properties are
/// skipped. Other elements are skipped. Coordinates must be finite with magnitude at most
/// kMaxAbsCoordinate; indices must name existing vertices and be distinct within a face.
/// The text of every header `comment` line is kept in `comments`, in order.
/// For ASCII input `face_lines` holds each face's 1-based line; `source` is set to `file`.
/// Throws InputError for a missing or unreadable file and for any malformed content (see the
/// file comment for the message format); never reads out of bounds.
MeshData read_ply(const std::filesystem::path& file);

/// Writes `mesh` as PLY: one header `comment` line per entry of `comments`, then double x y z,
/// `uchar constrained` (if `constrained` is non-empty), double vx vy vz (if `velocities` is
/// non-empty), one double property per `vertex_scalars` entry, then faces as `list uchar int
/// vertex_indices` with `int front` and `int back`. ASCII output prints the shortest decimal form
/// that reads back to the same double. The file is written to a temporary beside `file` and renamed
/// into place, so on failure `file` is left as it was and no partial file remains. Throws
/// std::invalid_argument if the arrays of `mesh` are inconsistent (sizes differ from the vertex or
/// face count, an index is out of range, a scalar name is empty, contains whitespace or repeats a
/// built-in property, a comment contains a line break); throws IoError if the file cannot be
/// written.
void write_ply(const std::filesystem::path& file, const MeshData& mesh,
               PlyFormat format = PlyFormat::BinaryLittleEndian);

/// Reads a Wavefront OBJ file and its label file.
///
/// From the OBJ only `v x y z` (optionally followed by w or by r g b) and `f` statements are used;
/// face corners may be written `i`, `i/t`, `i//n` or `i/t/n` with negative (relative) indices
/// allowed; faces must be triangles. Other statements and `#` comments are ignored. The label
/// file holds one line `front back` per face, in face order (blank lines and `#` comments are
/// ignored). `face_lines` holds each face's line in the OBJ; `source` is set to `obj`.
/// Throws InputError for a missing file, a non-numeric token, a polygon that is not a triangle,
/// an index out of range or repeated within a face, a non-finite or too large coordinate, a
/// negative label, or a label count that differs from the face count.
MeshData read_obj(const std::filesystem::path& obj, const std::filesystem::path& labels);

/// Reads a mesh by the extension of `file` (case-insensitive): `.ply` with read_ply, `.obj` with
/// read_obj and the label file `labels`, or `<stem>.labels` beside `file` if `labels` is empty.
/// Throws InputError for any other extension, for a label file given with a PLY, and whatever
/// the chosen reader throws.
MeshData read_mesh(const std::filesystem::path& file, const std::filesystem::path& labels = {});

}  // namespace plateau
