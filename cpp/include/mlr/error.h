// Error types of mlr. Bad arguments are std::invalid_argument, bad indices
// std::out_of_range; files that cannot be trusted raise FormatError.
#pragma once

#include <stdexcept>
#include <string>

namespace mlr {

/// A file that is not a valid mlr (or OpenCV) file: truncated, corrupted, foreign,
/// or of an unsupported version. what() names the file and the problem.
class FormatError : public std::runtime_error {
 public:
  FormatError(const std::string& path, const std::string& problem)
      : std::runtime_error(path + ": " + problem), path_(path), problem_(problem) {}
  const std::string& path() const noexcept { return path_; }
  const std::string& problem() const noexcept { return problem_; }

 private:
  std::string path_;
  std::string problem_;
};

/// An operating-system failure reading or writing a file (missing file, no
/// permission, disk full). error_code() is the errno value.
class IoError : public std::runtime_error {
 public:
  IoError(const std::string& path, const std::string& action, int error_code);
  const std::string& path() const noexcept { return path_; }
  int error_code() const noexcept { return error_code_; }

 private:
  std::string path_;
  int error_code_;
};

}  // namespace mlr
