#include "plateau/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <random>
#include <streambuf>
#include <string>
#include <vector>

#include "plateau/error.hpp"

namespace plateau {

namespace {

std::string errno_text(int err) {
  return std::strerror(err);
}

/// A name for the temporary that is unlikely to be used by any other writer of the same target.
std::filesystem::path temp_name(const std::filesystem::path& target, int attempt) {
  static const std::uint64_t process_token = [] {
    std::random_device rd;
    const auto now = std::chrono::steady_clock::now().time_since_epoch().count();
    return (static_cast<std::uint64_t>(rd()) << 32) ^ static_cast<std::uint64_t>(rd()) ^
           static_cast<std::uint64_t>(now);
  }();
  static std::atomic<std::uint64_t> counter{0};
  const std::uint64_t n = counter.fetch_add(1);
  std::string name(1, '.');
  name.append(target.filename().string());
  name.append(".tmp.");
  name.append(std::to_string(::getpid()));
  name.push_back('.');
  name.append(std::to_string(process_token + n));
  name.push_back('.');
  name.append(std::to_string(attempt));
  return target.parent_path() / name;
}

}  // namespace

/// Output buffer writing to a POSIX file descriptor; remembers the first write error.
class AtomicFile::Buffer : public std::streambuf {
 public:
  explicit Buffer(int fd) : fd_(fd), data_(1 << 16) {
    setp(data_.data(), data_.data() + data_.size());
  }
  ~Buffer() override { close_fd(); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  /// Writes out the buffer, syncs the file to disk and closes it; returns 0 or an errno value.
  int finish() {
    if (!drain()) return error_;
    if (::fsync(fd_) != 0 && error_ == 0) error_ = errno;
    if (fd_ >= 0 && ::close(fd_) != 0 && error_ == 0) error_ = errno;
    fd_ = -1;
    return error_;
  }
  void close_fd() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 protected:
  int_type overflow(int_type ch) override {
    if (!drain()) return traits_type::eof();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  int sync() override { return drain() ? 0 : -1; }

 private:
  bool drain() {
    if (error_ != 0 || fd_ < 0) return error_ == 0 && fd_ >= 0;
    const char* p = pbase();
    std::size_t left = static_cast<std::size_t>(pptr() - pbase());
    while (left > 0) {
      const ssize_t n = ::write(fd_, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        return false;
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    setp(data_.data(), data_.data() + data_.size());
    return true;
  }

  int fd_;
  int error_ = 0;
  std::vector<char> data_;
};

AtomicFile::AtomicFile(std::filesystem::path target) : target_(std::move(target)) {
  if (target_.filename().empty()) {
    throw IoError("cannot write " + target_.string() + ": not a file name");
  }
  int fd = -1;
  int err = 0;
  for (int attempt = 0; attempt < 16 && fd < 0; ++attempt) {
    temp_ = temp_name(target_, attempt);
    fd = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    err = errno;
    if (fd < 0 && err != EEXIST) break;
  }
  if (fd < 0) {
    throw IoError("cannot write " + target_.string() + ": cannot create a temporary file in '" +
                  target_.parent_path().string() + "': " + errno_text(err));
  }
  buffer_ = std::make_unique<Buffer>(fd);
  stream_ = std::make_unique<std::ostream>(buffer_.get());
}

AtomicFile::~AtomicFile() {
  if (!done_) discard();
}

std::ostream& AtomicFile::stream() {
  PLATEAU_ASSERT(!done_, "AtomicFile used after commit");
  return *stream_;
}

void AtomicFile::discard() noexcept {
  done_ = true;
  if (buffer_) buffer_->close_fd();
  std::error_code ec;
  std::filesystem::remove(temp_, ec);
}

void AtomicFile::commit() {
  PLATEAU_ASSERT(!done_, "AtomicFile committed twice");
  stream_->flush();
  const bool stream_ok = stream_->good();
  const int err = buffer_->finish();
  if (!stream_ok || err != 0) {
    discard();
    throw IoError("cannot write " + target_.string() + ": " +
                  (err != 0 ? errno_text(err) : std::string("write failed")));
  }
  std::error_code ec;
  std::filesystem::rename(temp_, target_, ec);
  if (ec) {
    discard();
    throw IoError("cannot write " + target_.string() +
                  ": rename from temporary failed: " + ec.message());
  }
  done_ = true;
}

void write_file_atomic(const std::filesystem::path& file, std::string_view bytes) {
  AtomicFile out(file);
  out.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.commit();
}

}  // namespace plateau
