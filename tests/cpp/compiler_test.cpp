// Code that a compiler once got wrong here. g++ 12.2 at -O3 with the SLP vectorizer
// skipped the last two elements of this copy (the top-level CMakeLists.txt turns the
// vectorizer off for GCC < 13); should the flag go, this test says so.
#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace {

TEST(Compiler, FloatToDoubleCopyAfterAStringTestCopiesEveryElement) {
  for (const std::string dtype : {"float32", "float64"}) {
    std::vector<double> v(14, -3.2769490602856921);
    std::vector<float> f(v.begin(), v.end());
    if (dtype == "float32") {
      for (size_t k = 0; k < v.size(); ++k) v[k] = f[k];
    }
    for (size_t k = 0; k < v.size(); ++k) {
      EXPECT_EQ(v[k] == static_cast<double>(f[k]), dtype == "float32") << dtype << ", element " << k;
    }
  }
}

}  // namespace
