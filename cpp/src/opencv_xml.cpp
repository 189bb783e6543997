// A strict, bounded parser for cv::FileStorage XML: elements, attributes, text,
// comments and the five standard entities; nothing else is accepted.
#include "opencv_xml.h"

#include <charconv>
#include <cmath>
#include <cstring>

#include "mlr/error.h"

namespace mlr::detail {
namespace {

constexpr int kMaxDepth = 16;
// elements and attributes, together: a cv::PCA file has about 25, a seed sample about
// 20; matrices' values are text, not elements, so this bounds the tree, not the sizes
constexpr size_t kMaxNodes = 4096;

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.' || c == ':';
}

class Parser {
 public:
  Parser(std::string_view text, const std::string& name) : s_(text), name_(name) {}

  std::unique_ptr<XmlNode> document() {
    if (s_.size() >= 3 && s_.substr(0, 3) == "\xEF\xBB\xBF") pos_ = 3;
    skip_space();
    if (!starts("<?xml")) fail("not an OpenCV XML file (no <?xml declaration at the start)");
    const size_t end = s_.find("?>", pos_);
    if (end == std::string_view::npos) fail("the <?xml declaration is not closed");
    pos_ = end + 2;
    skip_misc();
    auto root = element(0);
    skip_misc();
    if (pos_ != s_.size()) fail("unexpected content after </" + root->name + "> at byte " + std::to_string(pos_));
    if (root->name != "opencv_storage") fail("the root element is <" + root->name + ">, expected <opencv_storage>");
    return root;
  }

  [[noreturn]] void fail(const std::string& problem) const { throw FormatError(name_, problem); }

 private:
  bool starts(std::string_view p) const { return s_.substr(pos_, p.size()) == p; }
  void skip_space() {
    while (pos_ < s_.size() && is_space(s_[pos_])) ++pos_;
  }
  // whitespace and comments
  void skip_misc() {
    for (;;) {
      skip_space();
      if (!starts("<!--")) return;
      const size_t end = s_.find("-->", pos_ + 4);
      if (end == std::string_view::npos) fail("a comment is not closed");
      pos_ = end + 3;
    }
  }
  std::string name_token() {
    const size_t start = pos_;
    while (pos_ < s_.size() && is_name_char(s_[pos_])) ++pos_;
    if (pos_ == start) fail("expected an element name at byte " + std::to_string(start));
    return std::string(s_.substr(start, pos_ - start));
  }
  void expect(char c) {
    if (pos_ >= s_.size() || s_[pos_] != c) {
      fail(std::string("expected '") + c + "' at byte " + std::to_string(pos_) +
           (pos_ >= s_.size() ? " (the file ends early: truncated?)" : ""));
    }
    ++pos_;
  }
  std::string decode(std::string_view raw) {
    std::string out;
    out.reserve(raw.size());
    for (size_t i = 0; i < raw.size(); ++i) {
      if (raw[i] != '&') {
        out += raw[i];
        continue;
      }
      const size_t semi = raw.find(';', i);
      if (semi == std::string_view::npos || semi - i > 8) fail("a bad character entity in text");
      const std::string_view ent = raw.substr(i + 1, semi - i - 1);
      if (ent == "lt") out += '<';
      else if (ent == "gt") out += '>';
      else if (ent == "amp") out += '&';
      else if (ent == "quot") out += '"';
      else if (ent == "apos") out += '\'';
      else if (ent.size() >= 2 && ent[0] == '#') {
        int code = 0;
        const bool hex = ent[1] == 'x';
        const auto digits = ent.substr(hex ? 2 : 1);
        const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
        if (r.ec != std::errc() || r.ptr != digits.data() + digits.size() || code <= 0 || code > 127) {
          fail("an unsupported character entity in text");
        }
        out += static_cast<char>(code);
      } else {
        fail("an unknown character entity &" + std::string(ent) + ";");
      }
      i = semi;
    }
    return out;
  }

  std::unique_ptr<XmlNode> element(int depth) {
    if (depth > kMaxDepth) fail("elements nest deeper than " + std::to_string(kMaxDepth));
    count_node();
    auto node = std::make_unique<XmlNode>();
    expect('<');
    node->name = name_token();
    for (;;) {
      skip_space();
      if (pos_ >= s_.size()) fail("the file ends inside <" + node->name + "> (truncated?)");
      if (s_[pos_] == '/') {
        ++pos_;
        expect('>');
        return node;
      }
      if (s_[pos_] == '>') {
        ++pos_;
        break;
      }
      const std::string key = name_token();
      count_node();
      skip_space();
      expect('=');
      skip_space();
      if (pos_ >= s_.size() || (s_[pos_] != '"' && s_[pos_] != '\'')) fail("expected a quoted attribute value");
      const char quote = s_[pos_++];
      const size_t end = s_.find(quote, pos_);
      if (end == std::string_view::npos) fail("an attribute value is not closed (truncated?)");
      node->attributes[key] = decode(s_.substr(pos_, end - pos_));
      pos_ = end + 1;
    }
    // content: text, or child elements (with whitespace and comments between)
    const size_t text_start = pos_;
    for (;;) {
      const size_t lt = s_.find('<', pos_);
      if (lt == std::string_view::npos) fail("the file ends inside <" + node->name + "> (truncated?)");
      pos_ = lt;
      if (starts("<!--")) {
        skip_misc();
        continue;
      }
      if (starts("</")) {
        if (node->children.empty()) node->text = decode(s_.substr(text_start, lt - text_start));
        pos_ += 2;
        const std::string closing = name_token();
        if (closing != node->name) fail("<" + node->name + "> is closed by </" + closing + ">");
        skip_space();
        expect('>');
        return node;
      }
      node->children.push_back(element(depth + 1));
    }
  }

  void count_node() {
    if (++nodes_ > kMaxNodes) fail("more than " + std::to_string(kMaxNodes) + " elements and attributes");
  }

  std::string_view s_;
  const std::string& name_;
  size_t pos_ = 0;
  size_t nodes_ = 0;
};

}  // namespace

const XmlNode* XmlNode::child(std::string_view key) const {
  for (const auto& c : children) {
    if (c->name == key) return c.get();
  }
  return nullptr;
}

std::unique_ptr<XmlNode> parse_opencv_xml(std::string_view text, const std::string& name) {
  return Parser(text, name).document();
}

std::string opencv_string(const XmlNode& node) {
  std::string s = node.text;
  size_t a = 0, b = s.size();
  while (a < b && is_space(s[a])) ++a;
  while (b > a && is_space(s[b - 1])) --b;
  s = s.substr(a, b - a);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

XmlMatrix read_opencv_matrix(const XmlNode& node, const std::string& name) {
  auto fail = [&](const std::string& problem) -> void {
    throw FormatError(name, "<" + node.name + ">: " + problem);
  };
  const auto type = node.attributes.find("type_id");
  if (type == node.attributes.end() || type->second != "opencv-matrix") fail("is not an opencv-matrix");
  const XmlNode* rows = node.child("rows");
  const XmlNode* cols = node.child("cols");
  const XmlNode* dt = node.child("dt");
  const XmlNode* data = node.child("data");
  if (!rows || !cols || !dt || !data) fail("needs <rows>, <cols>, <dt> and <data>");
  XmlMatrix m;
  for (auto [field, out] : {std::pair{rows, &m.rows}, std::pair{cols, &m.cols}}) {
    const std::string v = opencv_string(*field);
    const auto r = std::from_chars(v.data(), v.data() + v.size(), *out);
    if (r.ec != std::errc() || r.ptr != v.data() + v.size() || *out < 1 || *out > (int64_t{1} << 31)) {
      fail("<" + field->name + "> must be a count in [1, 2^31], got '" + v.substr(0, 32) + "'");
    }
  }
  const std::string type_code = opencv_string(*dt);
  if (type_code.size() != 1 || std::strchr("ucwsifd", type_code[0]) == nullptr) {
    fail("<dt> must be one channel of u, c, w, s, i, f or d, got '" + type_code.substr(0, 16) + "'");
  }
  const std::string_view text = data->text;
  // every value takes at least two characters (digit and separator)
  if (m.rows * m.cols > static_cast<int64_t>(text.size() / 2 + 1)) {
    fail("declares " + std::to_string(m.rows) + " x " + std::to_string(m.cols) + " values, but <data> has only " +
         std::to_string(text.size()) + " characters");
  }
  m.data.reserve(m.rows * m.cols);
  size_t pos = 0;
  while (true) {
    while (pos < text.size() && is_space(text[pos])) ++pos;
    if (pos == text.size()) break;
    size_t end = pos;
    while (end < text.size() && !is_space(text[end])) ++end;
    const std::string_view token = text.substr(pos, end - pos);
    if (static_cast<int64_t>(m.data.size()) == m.rows * m.cols) fail("<data> has more values than rows x cols");
    double v = 0;
    const auto r = std::from_chars(token.data(), token.data() + token.size(), v);
    if (r.ec != std::errc() || r.ptr != token.data() + token.size() || !std::isfinite(v)) {
      fail("<data> holds '" + std::string(token.substr(0, 32)) + "', expected a finite number");
    }
    m.data.push_back(v);
    pos = end;
  }
  if (static_cast<int64_t>(m.data.size()) != m.rows * m.cols) {
    fail("<data> has " + std::to_string(m.data.size()) + " values, expected " + std::to_string(m.rows * m.cols));
  }
  return m;
}

}  // namespace mlr::detail
