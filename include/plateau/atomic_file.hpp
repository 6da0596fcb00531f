// Writing files so that readers only ever see the old content or the complete new content.
#pragma once

#include <filesystem>
#include <memory>
#include <ostream>
#include <string_view>

namespace plateau {

/// A file written through a temporary in the same directory as its target.
///
/// The constructor creates the temporary (a hidden file named after the target); the bytes go to
/// stream(); commit() flushes them to disk and renames the temporary over the target. If the
/// object is destroyed without a successful commit() (for example while an exception unwinds),
/// the temporary is removed and the target is left untouched.
class AtomicFile {
 public:
  /// Creates the temporary beside `target`. Throws IoError if it cannot be created (for example
  /// when the directory does not exist or is not writable).
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// The stream writing into the temporary (binary: no newline translation).
  std::ostream& stream();
  /// Flushes, syncs and closes the temporary and renames it to the target, replacing any
  /// existing file. Throws IoError if any write failed or the rename fails; the temporary is then
  /// removed. Must be called at most once.
  void commit();

  [[nodiscard]] const std::filesystem::path& target() const { return target_; }
  [[nodiscard]] const std::filesystem::path& temp_path() const { return temp_; }

 private:
  class Buffer;
  void discard() noexcept;

  std::filesystem::path target_;
  std::filesystem::path temp_;
  std::unique_ptr<Buffer> buffer_;
  std::unique_ptr<std::ostream> stream_;
  bool done_ = false;
};

/// Replaces the content of `file` with `bytes` atomically (see AtomicFile). Throws IoError.
void write_file_atomic(const std::filesystem::path& file, std::string_view bytes);

}  // namespace plateau
