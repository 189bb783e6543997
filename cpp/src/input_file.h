// Internal: reading files whose contents are not trusted. Opening checks that the
// path is a regular file; reads are exact, so a file that shrinks is reported.
#pragma once

#include <cstdint>
#include <string>

namespace mlr::detail {

class InputFile {
 public:
  /// Opens `path`; throws IoError if it cannot, FormatError if it is not a regular file.
  explicit InputFile(const std::string& path);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  uint64_t size() const noexcept { return size_; }
  /// Reads exactly n bytes at the current position; throws FormatError if the file
  /// ends first, IoError on a read error.
  void read(char* out, size_t n);
  /// Reads exactly n bytes from `offset` (the position is not used or moved), likewise.
  void read_at(uint64_t offset, char* out, size_t n) const;
  /// Tells the kernel the file will be read from start to end (read-ahead).
  void advise_sequential() const noexcept;
  /// The rest of the file, after checking it is at most max_bytes (FormatError).
  std::string read_rest(uint64_t max_bytes);

 private:
  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
  uint64_t position_ = 0;
};

/// The whole file, if it is at most max_bytes long.
std::string read_file(const std::string& path, uint64_t max_bytes);

}  // namespace mlr::detail
