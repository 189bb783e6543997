// Internal: a strict reader for the XML that cv::FileStorage writes. It builds a
// small tree with limits on size and depth, and reads "opencv-matrix" nodes with
// their element count checked before anything is allocated.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace mlr::detail {

struct XmlNode {
  std::string name;
  std::map<std::string, std::string> attributes;
  std::string text;  // entity-decoded, for leaves
  std::vector<std::unique_ptr<XmlNode>> children;

  const XmlNode* child(std::string_view key) const;
};

struct XmlMatrix {
  int64_t rows = 0, cols = 0;
  std::vector<double> data;  // row-major
};

/// Parses a whole FileStorage XML document; returns its <opencv_storage> root.
/// Throws FormatError(name, ...).
std::unique_ptr<XmlNode> parse_opencv_xml(std::string_view text, const std::string& name);

/// Reads an opencv-matrix node (single channel). Throws FormatError(name, ...).
XmlMatrix read_opencv_matrix(const XmlNode& node, const std::string& name);

/// A leaf's text with surrounding whitespace and OpenCV's optional quotes removed.
std::string opencv_string(const XmlNode& node);

}  // namespace mlr::detail
