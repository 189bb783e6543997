// The mlr container: writing (atomic) and validating reading.
#include "archive.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>

#include "crc32c.h"
#include "input_file.h"
#include "mlr/error.h"

namespace mlr {

IoError::IoError(const std::string& path, const std::string& action, int error_code)
    : std::runtime_error(path + ": cannot " + action + " (" + std::strerror(error_code) + ")"),
      path_(path),
      error_code_(error_code) {}

namespace detail {
namespace {

constexpr char kMagic[8] = {'\x89', 'M', 'L', 'R', '\r', '\n', '\x1a', '\n'};
constexpr char kEndMarker[4] = {'M', 'L', 'R', '.'};

template <typename T>
void put(std::string& out, size_t at, T value) {
  std::memcpy(out.data() + at, &value, sizeof(T));
}

template <typename T>
T get_le(const std::string& in, size_t at) {
  T value;
  std::memcpy(&value, in.data() + at, sizeof(T));
  return value;
}

uint64_t align64(uint64_t v) { return (v + 63) / 64 * 64; }

bool valid_name(const std::string& name) {
  if (name.empty() || name.size() >= kArchiveNameBytes) return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-')) return false;
  }
  return true;
}

}  // namespace

std::string printable(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (c >= 32 && c < 127) {
      out += static_cast<char>(c);
    } else {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

void write_all(int fd, const void* data, size_t n, const std::string& path) {
  const auto* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t written = ::write(fd, p, n);
    if (written < 0) {
      if (errno == EINTR) continue;
      throw IoError(path, "write", errno);
    }
    p += written;
    n -= static_cast<size_t>(written);
  }
}

void sync_folder(const std::string& folder) {
  const int fd = ::open(folder.empty() ? "." : folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::kU8: return 1;
    case DType::kI32: return 4;
    case DType::kI64: return 8;
    case DType::kF32: return 4;
    case DType::kF64: return 8;
    case DType::kText: return 1;
  }
  return 0;
}

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::kU8: return "uint8";
    case DType::kI32: return "int32";
    case DType::kI64: return "int64";
    case DType::kF32: return "float32";
    case DType::kF64: return "float64";
    case DType::kText: return "text";
  }
  return "unknown";
}

ArchiveWriter::ArchiveWriter(std::string kind) : kind_(std::move(kind)) {
  if (kind_.empty() || kind_.size() > 8) throw std::invalid_argument("archive kind must have 1 to 8 characters");
}

void ArchiveWriter::add(const std::string& name, DType dtype, std::vector<uint64_t> shape, const void* data) {
  if (!valid_name(name)) throw std::invalid_argument("archive: bad entry name '" + name + "'");
  if (shape.size() > kArchiveMaxDims) throw std::invalid_argument("archive: too many dimensions");
  for (const auto& e : entries_) {
    if (e.name == name) throw std::invalid_argument("archive: duplicate entry '" + name + "'");
  }
  entries_.push_back({name, dtype, std::move(shape), data, {}});
}

void ArchiveWriter::add_text(const std::string& name, const std::string& text) {
  add(name, DType::kText, {text.size()}, nullptr);
  entries_.back().text = text;
  entries_.back().data = nullptr;
}

std::string ArchiveWriter::bytes() const {
  const size_t n = entries_.size();
  uint64_t offset = align64(kArchiveHeaderBytes + n * kArchiveEntryBytes);
  std::vector<uint64_t> offsets, sizes;
  for (const auto& e : entries_) {
    uint64_t count = 1;
    for (uint64_t s : e.shape) count *= s;
    offsets.push_back(offset);
    sizes.push_back(count * dtype_size(e.dtype));
    offset = align64(offset + sizes.back());
  }
  const uint64_t file_size = offset + kArchiveTrailerBytes;
  std::string out(file_size, '\0');
  std::memcpy(out.data(), kMagic, 8);
  std::memcpy(out.data() + 8, kind_.data(), kind_.size());
  std::memset(out.data() + 8 + kind_.size(), ' ', 8 - kind_.size());
  put<uint32_t>(out, 16, kArchiveVersion);
  put<uint32_t>(out, 20, static_cast<uint32_t>(n));
  put<uint64_t>(out, 24, file_size);
  put<uint64_t>(out, 32, kArchiveHeaderBytes);
  put<uint32_t>(out, 60, crc32c(out.data(), 60));
  for (size_t i = 0; i < n; ++i) {
    const auto& e = entries_[i];
    const size_t at = kArchiveHeaderBytes + i * kArchiveEntryBytes;
    std::memcpy(out.data() + at, e.name.data(), e.name.size());
    out[at + 24] = static_cast<char>(e.dtype);
    out[at + 25] = static_cast<char>(e.shape.size());
    for (size_t k = 0; k < e.shape.size(); ++k) put<uint64_t>(out, at + 32 + 8 * k, e.shape[k]);
    put<uint64_t>(out, at + 56, offsets[i]);
    const void* src = e.dtype == DType::kText ? static_cast<const void*>(e.text.data()) : e.data;
    if (sizes[i] > 0) std::memcpy(out.data() + offsets[i], src, sizes[i]);
  }
  put<uint32_t>(out, file_size - 8, crc32c(out.data(), file_size - 8));
  std::memcpy(out.data() + file_size - 4, kEndMarker, 4);
  return out;
}

void ArchiveWriter::write(const std::string& path) const { write_bytes_atomically(path, bytes()); }

void write_bytes_atomically(const std::string& path, const std::string& data) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(path, "create", errno);
  try {
    write_all(fd, data.data(), data.size(), path);
    if (::fsync(fd) != 0) throw IoError(path, "flush", errno);
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw IoError(path, "close", err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw IoError(path, "rename into place", err);
  }
  sync_folder(std::filesystem::path(path).parent_path().string());  // the rename itself
}

void ArchiveReader::fail(const std::string& problem) const { throw FormatError(name_, problem); }

namespace {

// reads a file's header, checking its size, magic and checksum
std::string read_header(InputFile& file, const std::string& path) {
  const uint64_t size = file.size();
  if (size < kArchiveHeaderBytes + kArchiveTrailerBytes) {
    throw FormatError(path, "truncated: " + std::to_string(size) + " bytes, an mlr file has at least " +
                                std::to_string(kArchiveHeaderBytes + kArchiveTrailerBytes));
  }
  std::string header(kArchiveHeaderBytes, '\0');
  file.read(header.data(), header.size());
  if (std::memcmp(header.data(), kMagic, 8) != 0) {
    throw FormatError(path, "not an mlr file (it starts with \"" + printable(header.substr(0, 8)) + "\")");
  }
  if (get_le<uint32_t>(header, 60) != crc32c(header.data(), 60)) {
    throw FormatError(path, "corrupted: the header checksum does not match");
  }
  return header;
}

}  // namespace

std::string ArchiveReader::peek_kind(const std::string& path) {
  InputFile file(path);
  std::string kind = read_header(file, path).substr(8, 8);
  while (!kind.empty() && kind.back() == ' ') kind.pop_back();
  return kind;
}

ArchiveReader ArchiveReader::open(const std::string& path, const std::string& kind) {
  InputFile file(path);
  const uint64_t size = file.size();
  // read and check the header before trusting the file with an allocation of its size
  const std::string header = read_header(file, path);
  const uint64_t declared = get_le<uint64_t>(header, 24);
  if (declared != size) {
    throw FormatError(path, declared > size ? "truncated: the header says " + std::to_string(declared) +
                                                  " bytes, the file has " + std::to_string(size)
                                            : "has " + std::to_string(size - declared) +
                                                  " unexpected bytes after its end");
  }
  // one buffer of the file's size: the header, then the rest read in after it
  std::string bytes(size, '\0');
  std::memcpy(bytes.data(), header.data(), header.size());
  file.read(bytes.data() + header.size(), size - header.size());
  return ArchiveReader(std::move(bytes), path, kind);
}

ArchiveReader::ArchiveReader(std::string bytes, std::string name, const std::string& kind)
    : bytes_(std::move(bytes)), name_(std::move(name)) {
  const uint64_t size = bytes_.size();
  if (size < kArchiveHeaderBytes + kArchiveTrailerBytes) {
    fail("truncated: " + std::to_string(size) + " bytes, an mlr file has at least " +
         std::to_string(kArchiveHeaderBytes + kArchiveTrailerBytes));
  }
  if (std::memcmp(bytes_.data(), kMagic, 8) != 0) {
    fail("not an mlr file (it starts with \"" + printable(bytes_.substr(0, 8)) + "\")");
  }
  if (get_le<uint32_t>(bytes_, 60) != crc32c(bytes_.data(), 60)) fail("corrupted: the header checksum does not match");
  const uint64_t declared = get_le<uint64_t>(bytes_, 24);
  if (declared != size) {
    fail(declared > size ? "truncated: the header says " + std::to_string(declared) + " bytes, got " +
                               std::to_string(size)
                         : "has " + std::to_string(size - declared) + " unexpected bytes after its end");
  }
  if (std::memcmp(bytes_.data() + size - 4, kEndMarker, 4) != 0) fail("corrupted: the end marker is missing");
  if (get_le<uint32_t>(bytes_, size - 8) != crc32c(bytes_.data(), size - 8)) {
    fail("corrupted: the checksum does not match the contents");
  }
  std::string file_kind = bytes_.substr(8, 8);
  while (!file_kind.empty() && file_kind.back() == ' ') file_kind.pop_back();
  if (file_kind != kind) fail("holds '" + printable(file_kind) + "', expected '" + kind + "'");
  version_ = get_le<uint32_t>(bytes_, 16);
  if (version_ == 0 || version_ > kArchiveVersion) {
    fail("format version " + std::to_string(version_) + " is not supported (this mlr reads version " +
         std::to_string(kArchiveVersion) + ")");
  }
  const uint64_t n = get_le<uint32_t>(bytes_, 20);
  const uint64_t dir = get_le<uint64_t>(bytes_, 32);
  const uint64_t data_end = size - kArchiveTrailerBytes;
  if (dir != kArchiveHeaderBytes || n > (data_end - dir) / kArchiveEntryBytes) {
    fail("corrupted: the directory does not fit the file");
  }
  const uint64_t first_data = dir + n * kArchiveEntryBytes;
  for (uint64_t i = 0; i < n; ++i) {
    const size_t at = dir + i * kArchiveEntryBytes;
    const char* raw = bytes_.data() + at;
    const size_t len = strnlen(raw, kArchiveNameBytes);
    ArchiveEntry e;
    e.name.assign(raw, len);
    if (len == kArchiveNameBytes || !valid_name(e.name)) fail("corrupted: entry " + std::to_string(i) + " has a bad name");
    for (const auto& other : entries_) {
      if (other.name == e.name) fail("corrupted: entry '" + e.name + "' appears twice");
    }
    e.dtype = static_cast<DType>(static_cast<uint8_t>(bytes_[at + 24]));
    const size_t item = dtype_size(e.dtype);
    if (item == 0) fail("corrupted: entry '" + e.name + "' has an unknown type");
    const int ndim = static_cast<uint8_t>(bytes_[at + 25]);
    if (ndim > kArchiveMaxDims) fail("corrupted: entry '" + e.name + "' has " + std::to_string(ndim) + " dimensions");
    uint64_t count = 1;
    for (int k = 0; k < ndim; ++k) {
      const uint64_t s = get_le<uint64_t>(bytes_, at + 32 + 8 * k);
      if (s != 0 && count > data_end / s) fail("corrupted: entry '" + e.name + "' is larger than the file");
      count *= s;
      e.shape.push_back(s);
    }
    if (count > data_end / item) fail("corrupted: entry '" + e.name + "' is larger than the file");
    e.nbytes = count * item;
    const uint64_t offset = get_le<uint64_t>(bytes_, at + 56);
    if (offset % 64 != 0 || offset < first_data || offset > data_end || e.nbytes > data_end - offset) {
      fail("corrupted: entry '" + e.name + "' lies outside the file");
    }
    e.data = reinterpret_cast<const uint8_t*>(bytes_.data()) + offset;
    entries_.push_back(std::move(e));
  }
}

bool ArchiveReader::has(const std::string& name) const {
  for (const auto& e : entries_) {
    if (e.name == name) return true;
  }
  return false;
}

const ArchiveEntry& ArchiveReader::get(const std::string& name, DType dtype, int ndim) const {
  for (const auto& e : entries_) {
    if (e.name != name) continue;
    if (e.dtype != dtype || static_cast<int>(e.shape.size()) != ndim) {
      fail("entry '" + name + "' is " + dtype_name(e.dtype) + " with " + std::to_string(e.shape.size()) +
           " dimensions, expected " + dtype_name(dtype) + " with " + std::to_string(ndim));
    }
    return e;
  }
  fail("entry '" + name + "' is missing");
}

std::string ArchiveReader::text(const std::string& name) const {
  const ArchiveEntry& e = get(name, DType::kText, 1);
  return std::string(reinterpret_cast<const char*>(e.data), e.nbytes);
}

}  // namespace detail
}  // namespace mlr
