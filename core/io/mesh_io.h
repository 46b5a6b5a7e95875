// Reading and writing triangle meshes and point clouds: PLY (ascii, binary little and big
// endian), OBJ and glTF (.glb binary, .gltf text). Readers never assume a topology or a
// vertex order; every malformed file raises facerig::Error naming the file and the problem.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace facerig {

enum class MeshFormat { Ply, Obj, Glb, Gltf };

// Format from the file extension (.ply, .obj, .glb, .gltf; case-insensitive).
MeshFormat mesh_format_from_path(const std::filesystem::path& path);

// Morph-target weights animated over time (glTF animation on the mesh node's weights).
struct MorphAnimation {
  std::vector<float> times;    // seconds, increasing
  std::vector<float> weights;  // times.size() x targets, row-major
};

struct MeshWriteOptions {
  bool binary = true;                                             // PLY: binary little endian (true) or ascii (false)
  bool double_precision = false;                                  // PLY: write positions as double instead of float
  bool write_normals = true;                                      // write normals (computed from faces when the mesh has none)
  std::string copyright;                                          // glTF asset.copyright ("" = none)
  std::string comment;                                            // PLY comment / OBJ # line (e.g. the units), one per line of it
  std::vector<std::pair<std::string, std::string>> asset_extras;  // glTF asset.extras (string values)
  const MorphAnimation* animation = nullptr;                      // glTF: animate the morph target weights
};

// Reads any supported format, chosen by extension. Positions in the file's own units.
Mesh read_mesh(const std::filesystem::path& path);
void write_mesh(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts = {});

Mesh read_ply(const std::filesystem::path& path);
void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts = {});
Mesh read_obj(const std::filesystem::path& path);
void write_obj(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts = {});
// glTF: all triangle and point primitives of the first mesh, concatenated; POSITION morph
// targets with names from mesh.extras.targetNames. The world transform of the first node
// that instantiates the mesh is applied (positions as the scene shows them), with a note.
Mesh read_gltf(const std::filesystem::path& path);
void write_glb(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts = {});

// Checks that indices are in range and coordinates finite; throws Error naming `path`.
void validate_mesh(const Mesh& mesh, const std::filesystem::path& path);

// Writes through a temporary file in the same folder and renames it into place, so that a
// crash never leaves a half-written file under the final name.
void write_file_atomically(const std::filesystem::path& path, const std::string& bytes);
// The temporary name a save of `path` writes first: `.NAME.facerig-tmp-HOST-PID` beside it
// (the host and process make it unique across the machines of a job array on one share).
std::filesystem::path temporary_path_for(const std::filesystem::path& path);
// Removes, in `dir`, the temporaries of saves that died: facerig's own names only, and
// only those of this host whose process is gone (another run may be writing the others).
// Returns how many it removed.
int remove_stale_temporaries(const std::filesystem::path& dir);
std::string read_file_bytes(const std::filesystem::path& path);
// The same into `into`, whose buffer is reused when large enough (many files in a row).
void read_file_bytes(const std::filesystem::path& path, std::string& into);
// A data folder shipped with the program: $ENV_VAR when set, else NAME beside the
// executable's folder, two up (a build tree), or in ../share/facerig (an install), the
// first that holds `probe`; else `fallback` (the source tree).
std::filesystem::path find_data_dir(const char* env_var, const std::string& name, const std::filesystem::path& probe,
                                    const std::filesystem::path& fallback);
// The bytes of a text file without a leading UTF-8 byte-order mark (Windows editors write one).
std::string read_text_file(const std::filesystem::path& path);

}  // namespace facerig
