// Internal: the checksummed container all mlr files share (models now, memory
// indexes later). Layout in docs/file-format.md: a 64-byte header with its own
// CRC, a directory of typed arrays, the arrays 64-byte aligned, and a trailer
// holding the CRC-32C of everything before it. Readers check the length and both
// checksums before they look at anything else.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mlr::detail {

enum class DType : uint8_t { kU8 = 1, kI32 = 2, kI64 = 3, kF32 = 4, kF64 = 5, kText = 6 };

/// Bytes per element; 0 for an unknown code.
size_t dtype_size(DType dtype);
const char* dtype_name(DType dtype);

inline constexpr uint32_t kArchiveVersion = 1;
inline constexpr size_t kArchiveHeaderBytes = 64;
inline constexpr size_t kArchiveEntryBytes = 64;
inline constexpr size_t kArchiveTrailerBytes = 8;
inline constexpr size_t kArchiveNameBytes = 24;
inline constexpr int kArchiveMaxDims = 3;

/// Writes bytes to `path` atomically: a temporary file beside it, flushed to disk,
/// renamed into place, and the folder flushed. Throws IoError.
void write_bytes_atomically(const std::string& path, const std::string& bytes);
/// Writes all n bytes to fd (retrying short writes and EINTR); throws IoError naming path.
void write_all(int fd, const void* data, size_t n, const std::string& path);
/// Flushes a folder's entries (new and renamed files) to disk; best effort.
void sync_folder(const std::string& folder);
/// Text with every byte that is not printable ASCII escaped as \xNN: file bytes quoted
/// in an error message stay valid text.
std::string printable(const std::string& text);

class ArchiveWriter {
 public:
  /// kind: up to 8 ASCII characters naming what the file holds, e.g. "EIGSPACE".
  explicit ArchiveWriter(std::string kind);
  /// Adds an array; `data` must stay valid until bytes() or write(). Names are up to
  /// 23 ASCII characters, unique.
  void add(const std::string& name, DType dtype, std::vector<uint64_t> shape, const void* data);
  void add_text(const std::string& name, const std::string& text);
  std::string bytes() const;
  /// Writes atomically: a temporary file beside `path`, flushed to disk, then renamed.
  void write(const std::string& path) const;

 private:
  struct Pending {
    std::string name;
    DType dtype;
    std::vector<uint64_t> shape;
    const void* data;
    std::string text;  // owned data for add_text
  };
  std::string kind_;
  std::vector<Pending> entries_;
};

struct ArchiveEntry {
  std::string name;
  DType dtype;
  std::vector<uint64_t> shape;
  const uint8_t* data;
  uint64_t nbytes;
};

class ArchiveReader {
 public:
  /// Validates `bytes` as an archive of `kind`; `name` (a path) goes into errors.
  /// Throws FormatError.
  ArchiveReader(std::string bytes, std::string name, const std::string& kind);
  /// Reads and validates a file: the header is checked before the rest is read.
  /// Throws IoError or FormatError.
  static ArchiveReader open(const std::string& path, const std::string& kind);
  /// The kind a file holds, from its header alone (magic and header checksum
  /// checked). Throws IoError or FormatError.
  static std::string peek_kind(const std::string& path);

  uint32_t version() const noexcept { return version_; }
  bool has(const std::string& name) const;
  /// The entry, which must have this dtype and number of dimensions; throws FormatError.
  const ArchiveEntry& get(const std::string& name, DType dtype, int ndim) const;
  std::string text(const std::string& name) const;
  const std::string& name() const noexcept { return name_; }
  /// The archive's size in bytes: what its loaders' allocations are bounded by.
  uint64_t size() const noexcept { return bytes_.size(); }
  [[noreturn]] void fail(const std::string& problem) const;

 private:
  std::string bytes_;
  std::string name_;
  uint32_t version_ = 0;
  std::vector<ArchiveEntry> entries_;
};

}  // namespace mlr::detail
