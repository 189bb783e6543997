// Internal: an uninitialised, 64-byte aligned buffer of trivially copyable T; large
// ones are 2 MiB aligned and asked for transparent huge pages, which saves a TLB
// miss every 4 KiB when a scan streams through them.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>

namespace mlr::detail {

template <typename T>
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  explicit AlignedBuffer(size_t count) : size_(count) {
    constexpr size_t kHuge = size_t{2} << 20;
    const size_t wanted = count * sizeof(T);
    const size_t align = wanted >= 4 * kHuge ? kHuge : 64;
    const size_t bytes = ((wanted + align - 1) / align) * align;
    data_.reset(static_cast<T*>(std::aligned_alloc(align, bytes > 0 ? bytes : align)));
    if (!data_) throw std::bad_alloc();
    if (align == kHuge) madvise(data_.get(), bytes, MADV_HUGEPAGE);  // a hint: failure is harmless
  }
  T* data() noexcept { return data_.get(); }
  const T* data() const noexcept { return data_.get(); }
  size_t size() const noexcept { return size_; }
  T& operator[](size_t i) noexcept { return data_.get()[i]; }
  const T& operator[](size_t i) const noexcept { return data_.get()[i]; }

 private:
  struct Free {
    void operator()(T* p) const noexcept { std::free(p); }
  };
  std::unique_ptr<T, Free> data_;
  size_t size_ = 0;
};

}  // namespace mlr::detail
