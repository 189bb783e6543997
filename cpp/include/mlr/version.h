// The library's version, as the build defines it.
#pragma once

namespace mlr {

/// The version of the mlr library this program is linked against, e.g. "0.1.0".
const char* version() noexcept;

}  // namespace mlr
