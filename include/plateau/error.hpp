// The typed exceptions of Plateau. A caller's mistake (bad file, bad scene key, bad option) is an
// InputError; a violated mesh invariant is a TopologyError; PLATEAU_ASSERT reports our own bugs.
#pragma once

#include <stdexcept>
#include <string>

namespace plateau {

/// Bad input from the user: the message names the file and line, the key or the element, and
/// what was expected. The command line maps it to exit status 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A mesh that breaks an invariant of FoamMesh::validate(); the message names the element.
class TopologyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  /// The offending element when there is one (-1 otherwise), so a caller that read the mesh
  /// from a file can name the line.
  TopologyError(const std::string& msg, int face, int vertex)
      : std::runtime_error(msg), face_(face), vertex_(vertex) {}
  [[nodiscard]] int face() const { return face_; }
  [[nodiscard]] int vertex() const { return vertex_; }

 private:
  int face_ = -1;
  int vertex_ = -1;
};

/// A file that could not be read or written for reasons other than its content.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The simulation could not go on (for example every safe step was refused); exit status 1.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

[[noreturn]] void assertion_failed(const char* expr, const char* file, int line, const std::string& msg);

}  // namespace plateau

/// Internal consistency check, active in every build type: a failure is a bug in Plateau.
#define PLATEAU_ASSERT(cond, msg)                                        \
  do {                                                                   \
    if (!(cond)) ::plateau::assertion_failed(#cond, __FILE__, __LINE__, (msg)); \
  } while (false)
