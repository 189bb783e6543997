// InputFile: open, fstat and exact reads with errors that name the file.
#include "input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>

#include "mlr/error.h"

namespace mlr::detail {

InputFile::InputFile(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw IoError(path, "open", errno);
  struct stat st;
  if (::fstat(fd_, &st) != 0) {
    const int err = errno;
    ::close(fd_);
    throw IoError(path, "stat", err);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd_);
    throw FormatError(path, "not a regular file");
  }
  size_ = static_cast<uint64_t>(st.st_size);
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

void InputFile::read(char* out, size_t n) {
  read_at(position_, out, n);
  position_ += n;
}

void InputFile::read_at(uint64_t offset, char* out, size_t n) const {
  while (n > 0) {
    const ssize_t got = ::pread(fd_, out, n, static_cast<off_t>(offset));
    if (got < 0) {
      if (errno == EINTR) continue;
      throw IoError(path_, "read", errno);
    }
    if (got == 0) throw FormatError(path_, "the file shrank while it was being read");
    out += got;
    n -= static_cast<size_t>(got);
    offset += static_cast<uint64_t>(got);
  }
}

void InputFile::advise_sequential() const noexcept { ::posix_fadvise(fd_, 0, 0, POSIX_FADV_SEQUENTIAL); }

std::string InputFile::read_rest(uint64_t max_bytes) {
  const uint64_t left = size_ > position_ ? size_ - position_ : 0;
  if (left > max_bytes) {
    throw FormatError(path_, std::to_string(size_) + " bytes, more than the " + std::to_string(max_bytes) +
                                 " this reader accepts");
  }
  std::string bytes(left, '\0');
  read(bytes.data(), bytes.size());
  return bytes;
}

std::string read_file(const std::string& path, uint64_t max_bytes) {
  InputFile file(path);
  return file.read_rest(max_bytes);
}

}  // namespace mlr::detail
